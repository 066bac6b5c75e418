"""The WarehouseCollect baseline scripts run at the smoke budget, as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, cwd=ROOT, timeout=900, check=False
    )


def test_td3_and_td3_human_at_the_smoke_budget(tmp_path):
    first = run(
        "baselines/td3.py", "--budget", "smoke", "--seeds", "0", "--out", str(tmp_path), "--no-progress"
    )
    assert first.returncode == 0, first.stderr
    assert "final test mean total_success" in first.stdout
    results = json.loads((tmp_path / "submissions" / "td3_warehouse_collect_smoke.json").read_text())
    assert results["meta"]["budget"] == "smoke" and len(results["records"]) == 21
    assert len(results["training"]["runs"]["0"]["stages"]) == 3  # 3,000 steps in stages of 1,000

    second = run(
        "baselines/td3_human.py",
        "--budget",
        "smoke",
        "--seeds",
        "0",
        "--all-runs",
        "--out",
        str(tmp_path),
        "--no-progress",
    )
    assert second.returncode == 0, second.stderr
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
