"""examples/optuna_study.py: two worker processes, ten trials each, into one study (a journal
file, and an RDB: SQLite)."""

from __future__ import annotations

import json
import sys

import optuna
import pytest

from conftest import ROOT, run, run_json


@pytest.mark.parametrize("kind", ["journal", "sqlite"])
def test_two_workers_share_one_study(tmp_path, kind):
    if kind == "journal":
        text = str(tmp_path / "study.log")
        storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(text))
    else:
        text = storage = f"sqlite:///{tmp_path / 'study.db'}"
    out = run(
        [
            sys.executable, str(ROOT / "examples" / "optuna_study.py"),
            "--storage", text, "--workers", "2", "--trials", "10",
            "--transient", "2", "--periods", "6",
        ],
        text=True, timeout=900, cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    printed = json.loads(out.stdout)
    study = optuna.load_study(study_name="thesis", storage=storage)
    trials = study.trials
    assert len(trials) == 20
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in trials)
    assert sorted(t.number for t in trials) == list(range(20))
    # Both workers wrote: their samplers' seeds differ, so do their first trials.
    assert len({json.dumps(t.params, sort_keys=True) for t in trials}) == 20
    # The best value is its Θ re-scored by the command, to the last bit.
    theta = printed["best_theta"]
    report = run_json(
        "replay", "thesis", "--transient", "2", "--periods", "6",
        "--theta", ",".join(f"{k}={v!r}" for k, v in theta.items()),
    )
    assert report["cot_v0"] == study.best_value
