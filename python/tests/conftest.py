"""Shared helpers of the Python package's tests: the `telerun` binary (built by `cargo test`,
named by TELERUN_BIN, as scripts/test sets it) and the repository's root."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def telerun_bin() -> str:
    path = os.environ.get("TELERUN_BIN")
    if not path:
        pytest.fail("TELERUN_BIN is not set: scripts/test names the telerun binary it built")
    return path


def run(command: list, *, timeout: float, check: bool = False, **kwargs) -> subprocess.CompletedProcess:
    """`subprocess.run(command, capture_output=True, …)` whose every process goes when it ends:
    the child leads a session of its own, which is killed (SIGKILL) once the child has exited,
    timed out or been interrupted, so that what it started (the Optuna example's workers, the
    viewer behind rerun's launcher) cannot outlive it. `subprocess.run`'s own timeout kills
    the child alone."""
    process = subprocess.Popen(
        command, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kwargs
    )
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    finally:
        # The session's id is the child's pid; once the child is reaped it stays taken while
        # anything of the session lives, which is what this is for.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    if check and process.returncode != 0:
        raise subprocess.CalledProcessError(process.returncode, command, stdout, stderr)
    return subprocess.CompletedProcess(command, process.returncode, stdout, stderr)


def run_json(*args: str) -> dict:
    """`telerun ARGS…`'s JSON output."""
    out = run([telerun_bin(), *args], text=True, timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)
