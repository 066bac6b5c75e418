"""WarehouseCollect's speed as the physics share of its step time (see :mod:`hrc_bench.evaluation.speed`).

For each env step the same number of raw ``mj_step`` calls is timed on a copy of the env's own
state: ``share = raw physics time / env step time``, with the camera features and (for
``casual``) a joystick helper included; gymnasium-robotics' FetchPickAndPlace-v4, measured the
same way in the same run, is reported beside it. Two readings of "raw calls": one
``mj_step(m, d, 20)`` call (what the env calls: the strict one) and 20 separate calls.

The task's target is 0.90, not reached: on the 2-core development machine the strict share
measured 0.85 to 0.89 and the separate-calls one 0.84 to 0.95 (FetchPickAndPlace-v4: 0.55 to 0.61).
What the env adds is 100 to 140 us per step on 700 to 1,200 us of physics (the machine's speed
varies by half from hour to hour): 35 to 60 us in ``mj_multiRay`` for the 40 camera rays (cast
against the boxes and the walls' faces only, not the floor, since 2026-12-17: 10 to 25 us less,
the same features bit for bit), the rest Python (observation, reward terms, info, the helper,
gymnasium's wrappers). The assertion guards against regressions with room for a shared
CI machine; it is a ratio, never an absolute time.
"""

from __future__ import annotations

import pytest

import hrc_bench  # noqa: F401

from .physics import best_share, compare_with_fetch

FLOOR = 0.75  # the strict share may not fall below this, even on a busy shared machine


@pytest.mark.parametrize("human", [None, "casual"])
def test_physics_share(benchmark, human):
    ours = benchmark.pedantic(
        best_share, args=("HRC/WarehouseCollect-v0",), kwargs={"human": human}, rounds=1, iterations=1
    )
    loop = best_share("HRC/WarehouseCollect-v0", repeats=3, loop=True, human=human)
    benchmark.extra_info.update(ours, share_separate_calls=loop["share"])
    line = (
        f"\nWarehouseCollect (human={human}): share {ours['share']:.3f} (separate calls {loop['share']:.3f}), "
        f"{ours['env_steps_per_s']:,.0f} env steps/s"
    )
    line = compare_with_fetch(benchmark, ours, line, 0.15)
    print(line)
    assert ours["share"] >= FLOOR
