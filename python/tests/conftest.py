"""Shared helpers of the Python package's tests: the `telerun` binary (built by `cargo test`,
named by TELERUN_BIN, as scripts/test sets it) and the repository's root."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def telerun_bin() -> str:
    path = os.environ.get("TELERUN_BIN")
    if not path:
        pytest.fail("TELERUN_BIN is not set: scripts/test names the telerun binary it built")
    return path


def run_json(*args: str) -> dict:
    """`telerun ARGS…`'s JSON output."""
    out = subprocess.run(
        [telerun_bin(), *args], capture_output=True, text=True, timeout=600, cwd=ROOT
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)
