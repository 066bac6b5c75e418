"""The WarehouseCollect baseline scripts run at the smoke budget, as a user runs them."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, cwd=ROOT, timeout=900, check=False
    )


@pytest.mark.expensive
def test_td3_and_td3_human_at_the_smoke_budget(tmp_path, monkeypatch):
    """As the main job runs them: each run's Setup I, then its Setup II, --train-only (Setup II of run 0
    needs only Setup I's run 0), then each script again without it, merging the runs into results files."""
    monkeypatch.setenv("HRC_BENCH_RAY_NODE_ID", "node-3")  # the subprocesses inherit it
    td3 = ("baselines/td3.py", "--budget", "smoke", "--seeds", "0", "--out", str(tmp_path), "--no-progress")
    td3_human = (
        "baselines/td3_human.py",
        *("--budget", "smoke", "--seeds", "0", "--all-runs", "--out", str(tmp_path), "--no-progress"),
    )
    base = tmp_path / "td3" / "warehouse_collect" / "smoke"
    for args, label in ((td3, "td3"), (td3_human, "td3 setup II")):
        trained = run(*args, "--train-only")
        assert trained.returncode == 0, trained.stderr
        assert trained.stdout.splitlines()[-1] == (
            f"{label}: trained seed(s) 0 into {base}; no results file (--train-only): "
            "run again without it, with every seed, to write it"
        )
        assert not (tmp_path / "submissions").exists()
    assert not (base / "run1").exists()  # the smoke budget's second run: neither setup needed it
    for setup in ("setup_i", "setup_iia", "setup_iib"):
        assert (base / "run0" / setup / "summary.json").exists()
        config = json.loads((base / "run0" / setup / "config.json").read_text())
        assert config["seed"] == 0 and config["node"] == {
            "host": socket.gethostname(),
            "ray_node_id": "node-3",
        }
    assert json.loads((base / "run0" / "setup_iia" / "config.json").read_text())["helper"] == "casual"

    first = run(*td3)
    assert first.returncode == 0, first.stderr
    assert "td3 run 0 setup I: finished earlier, reusing its results" in first.stderr
    assert "final test mean total_success" in first.stdout
    results = json.loads((tmp_path / "submissions" / "td3_warehouse_collect_smoke.json").read_text())
    assert results["meta"]["budget"] == "smoke" and len(results["records"]) == 21
    assert len(results["training"]["runs"]["0"]["stages"]) == 3  # 3,000 steps in stages of 1,000
    assert results["training"]["time"]["seeds"]["0"]["status"] == "reused"

    second = run(*td3_human)
    assert second.returncode == 0, second.stderr
    assert "td3 run 0 setup II-a: finished earlier, reusing its results" in second.stderr
    assert "total_success with - without help" in second.stdout
    for name in ("td3_help", "td3_no_help"):
        data = json.loads((tmp_path / "submissions" / f"{name}_warehouse_collect_smoke.json").read_text())
        assert len(data["records"]) == 21 and data["training"]["comparison"]["runs"] == [0]


def test_scripts_report_bad_input_in_one_line(tmp_path):
    bad = run("baselines/td3_human.py", "--helpers", "sleepy", "--out", str(tmp_path))
    assert (
        bad.returncode == 2 and "unknown human profile 'sleepy'" in bad.stderr and bad.stderr.count("\n") == 1
    )
    missing = run("baselines/td3_human.py", "--out", str(tmp_path))
    assert missing.returncode == 2 and "run Setup I first" in missing.stderr
    unknown = run("baselines/td3.py", "--task", "HRC/Nope-v0", "--out", str(tmp_path))
    assert unknown.returncode == 2 and "unknown task 'HRC/Nope-v0'" in unknown.stderr
