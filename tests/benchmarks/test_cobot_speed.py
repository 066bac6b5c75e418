"""CobotPickPlace's speed as the physics share of its step time (see :mod:`hrc_bench.evaluation.speed`).

For each env step the same number of raw ``mj_step`` calls (20 at the 0.005 s timestep, one
``mj_step(m, d, 20)`` call: what the env calls) is timed on a copy of the env's own state:
``share = raw physics time / env step time``, without a person and with the ``busy`` gesture
supervisor (the most intrusions: the hand moves most often); gymnasium-robotics'
FetchPickAndPlace-v4, measured the same way in the same run, is reported beside it.

The task's target is 0.85 with the gesture supervisor included. On the 2-core development
machine, with two training processes running beside it (load average 2.6 to 2.9), the best
of 5 measured 0.965 to 0.984 without a person and 0.958 to 0.967 with ``busy``, at 1,880 to
1,990 env steps/s of 0.1 s each; FetchPickAndPlace-v4 measured 0.60 to 0.62 in the same runs,
at 1,230 to 1,300 env steps/s of 0.04 s each (the env adds about 25 us to the 500 us of physics of a step). The assertions
guard against regressions with room for a shared CI machine; they are ratios, never absolute
times.
"""

from __future__ import annotations

import pytest

import hrc_bench  # noqa: F401

from .physics import best_share, compare_with_fetch

FLOOR = 0.80  # the share may not fall below this, even on a busy shared machine
MARGIN = 0.2  # and it stays this far above FetchPickAndPlace-v4's


@pytest.mark.parametrize("human", [None, "busy"])
def test_physics_share(benchmark, human):
    ours = benchmark.pedantic(
        best_share, args=("HRC/CobotPickPlace-v0",), kwargs={"human": human}, rounds=1, iterations=1
    )
    benchmark.extra_info.update(ours)
    line = (
        f"\nCobotPickPlace (human={human}): share {ours['share']:.3f}, "
        f"{ours['env_steps_per_s']:,.0f} env steps/s"
    )
    line = compare_with_fetch(benchmark, ours, line, MARGIN)
    print(line)
    assert ours["share"] >= FLOOR
