"""A non-editable install (a built wheel) carries the task cards and hyperparameters, and works."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHECK = """
import sys, gymnasium as gym
import hrc_bench
from hrc_bench.cards import cards_dir
from hrc_bench.training.hyperparams import hyperparams_dir, load_hyperparams
target = sys.argv[1]
assert hrc_bench.__file__.startswith(target), hrc_bench.__file__
assert str(cards_dir()).startswith(target), cards_dir()
assert str(hyperparams_dir()).startswith(target), hyperparams_dir()
env = gym.make("HRC/LetterAssembly-v0", human="mistake-0.1")
env.reset(seed=0)
env.step(env.action_space.sample())
load_hyperparams("dqfd", "HRC/LetterAssembly-v0")
env = gym.make("HRC/WarehouseCollect-v0", human="casual")  # its MuJoCo model ships in the wheel
env.reset(seed=0)
env.step(env.action_space.sample())
load_hyperparams("td3", "HRC/WarehouseCollect-v0")
for env_id in sorted(k for k in gym.registry if k.startswith("HRC/")):  # every task's modules ship
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(env.action_space.sample())
print("ok")
"""


def test_wheel_ships_cards_and_works(tmp_path):
    # Built from a copy: setuptools writes build/ and hrc_bench.egg-info/ into the tree it builds,
    # which in the checkout other test processes are importing from (and a stale build/ would ship).
    source = tmp_path / "source"
    shutil.copytree(
        ROOT,
        source,
        ignore=shutil.ignore_patterns(
            ".*", "build", "dist", "runs", "site", "leaderboards", "docs", "*.egg-info", "__pycache__"
        ),
    )
    build = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(source),
        ],
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stderr
    wheel = next(tmp_path.glob("hrc_bench-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "hrc_bench/tasks/letter_assembly.toml" in names
    assert "hrc_bench/hyperparams/dqfd.toml" in names
    assert "hrc_bench/warehouse_collect/warehouse_collect.xml" in names
    assert "hrc_bench/tasks/warehouse_collect.toml" in names
    # pyproject's package list is explicit: every module of the source tree must be in the wheel
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "hrc_bench").rglob("*.py")}
    assert modules - set(names) == set(), "modules missing from the wheel: add their package to pyproject"
    target = tmp_path / "site"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
        capture_output=True,
        text=True,
    )
    assert install.returncode == 0, install.stderr
    # run outside the checkout, with the installed copy first on the path
    env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}
    out = subprocess.run(
        [sys.executable, "-c", CHECK, str(target)], cwd=tmp_path, capture_output=True, text=True, env=env
    )
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
    fresh = subprocess.run(
        [
            sys.executable,
            "-c",
            "import gymnasium as gym; gym.make('hrc_bench:HRC/LetterAssembly-v0'); print('ok')",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=env,
    )
    assert fresh.stdout.strip() == "ok", fresh.stderr
