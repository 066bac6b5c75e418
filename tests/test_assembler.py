"""The scripted assembler does what its profile says, within sampling error; profiles resolve clearly."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.station_assist.human import (
    NAMED,
    OUT_OF_RANGE,
    SUBASSEMBLY_PARTS,
    TEST,
    TRAIN,
    AssemblerProfile,
    Scene,
    ScriptedAssembler,
    get_assembler_profile,
)
from hrc_bench.station_assist.render import REST, TRAY_SLOTS

DT = 0.1


def scene(at_station: int = 0, moving: bool = False) -> Scene:
    mounts = np.tile([[350.0, 140.0]], (6, 1))
    return Scene(REST, TRAY_SLOTS, mounts, np.array([350.0, 120.0]), at_station, moving)


def run_assembly(profile: AssemblerProfile, seed: int) -> tuple[list[dict], ScriptedAssembler]:
    """One assembly with the chassis always at the station the person needs (a perfect robot)."""
    person = ScriptedAssembler(profile)
    rng = np.random.default_rng(seed)
    person.reset(rng, scene())
    steps = []
    for _ in range(5000):
        steps.append(person.step(scene(at_station=person.needed_station), rng, DT))
        if person.phase == "done":
            break
    return steps, person


def test_named_profiles_resolve_and_split():
    assert set(TRAIN) | set(TEST) == set(NAMED) and not set(TRAIN) & set(TEST)
    card = load_card("HRC/StationAssist-v0")
    assert set(card.train_humans) == set(TRAIN) and set(card.test_humans) == set(TEST)
    for name in NAMED:
        assert get_assembler_profile(name).name == name
    custom = AssemblerProfile("mine", work_time=3.0)
    assert get_assembler_profile(custom) is custom


def test_revision_4_people_lie_outside_the_training_range_of_every_parameter():
    """Each of them: every parameter beyond all train profiles', the demonstrations' station jitter included."""
    from hrc_bench.station_assist import datasets

    jitter_m, jitter_deg = datasets.config("HRC/StationAssist-v0").station_jitter
    train = [NAMED[n] for n in TRAIN]
    assert set(OUT_OF_RANGE) <= set(TEST)

    def outside(value: float, values: list[float], band: float = 0.0) -> bool:
        return value < min(values) - band or value > max(values) + band

    scalars = ("work_time", "work_jitter", "switch_time", "switch_jitter", "fetch_time")
    scalars += ("approach_rate", "approach_time", "dwell_time")
    for name in OUT_OF_RANGE:
        p = NAMED[name]
        assert p.order not in {t.order for t in train}
        for key in scalars:
            assert outside(getattr(p, key), [getattr(t, key) for t in train]), (name, key)
        for axis in range(3):
            assert outside(p.station_offset[axis], [t.station_offset[axis] for t in train], 2 * jitter_m), (
                name,
                axis,
            )
        assert outside(p.station_yaw, [t.station_yaw for t in train], 2 * jitter_deg)
        for k in range(2):
            assert outside(p.comfort[k], [t.comfort[k] for t in train]), (name, "comfort")


def test_unknown_profile_one_line_error():
    with pytest.raises(
        ValueError, match=r"unknown assembler profile 'grumpy'; known profiles: steady, quick"
    ) as e:
        get_assembler_profile("grumpy")
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"order": (0, 1, 1, 3)}, r"order must be a permutation"),
        ({"work_time": 0.0}, r"work_time must be a number in \(0, 540\] \(seconds\), got 0.0"),
        ({"work_time": 1e9}, r"work_time must be a number in \(0, 540\]"),
        ({"work_time": float("nan")}, r"work_time must be a number in \(0, 540\]"),
        ({"approach_rate": -0.1}, r"approach_rate must be a number in \[0, 10\] \(per second\), got -0.1"),
        (
            {"station_offset": (0.0, 0.0, 5.0)},
            r"station_offset must be \(x, y, z\) in metres, each in \[-0.1, 0.1\]",
        ),
        ({"station_yaw": 90.0}, r"station_yaw must be a number in \[-45, 45\] \(degrees\)"),
        ({"comfort": (0.0, 25.0)}, r"comfort must be \(metres in \(0, 0.5\]"),
        ({"station_offset": (0.0, 0.0)}, r"station_offset must be \(x, y, z\)"),
    ],
)
def test_bad_profile_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AssemblerProfile("bad", **kwargs)


@pytest.mark.parametrize("name", ["steady", "bumpers-first"])
def test_follows_its_order_and_installs_every_part(name):
    profile = get_assembler_profile(name)
    steps, person = run_assembly(profile, seed=0)
    installed = [s["installed"] for s in steps if s["installed"] >= 0]
    assert installed == [p for sa in profile.order for p in SUBASSEMBLY_PARTS[sa]]
    assert person.installed.all() and not person.on_tray.any()


def test_work_and_switch_times_match_the_profile():
    """Mean installation time per part and mean switching time dt, over many assemblies."""
    profile = AssemblerProfile("probe", work_time=5.0, work_jitter=0.2, switch_time=1.4, switch_jitter=0.2)
    work, carry = [], []
    for seed in range(60):
        steps, _ = run_assembly(profile, seed)
        phases = [s["phase"] for s in steps]
        run = 1
        for prev, cur in itertools.pairwise(phases):
            if cur == prev:
                run += 1
                continue
            if prev == "carry":
                carry.append(run * DT)
            run = 1
        t_work = 0
        for s in steps:
            t_work += s["phase"] == "work"
            if s["installed"] >= 0:
                work.append(t_work * DT)
                t_work = 0
    work_mean = profile.work_time * np.exp(profile.work_jitter**2 / 2)  # log-normal mean
    assert abs(np.mean(work) - work_mean) < 4 * np.std(work) / np.sqrt(len(work)) + DT
    assert abs(np.mean(carry) - profile.switch_time) < 4 * profile.switch_jitter / np.sqrt(len(carry)) + DT
    assert 0.5 * profile.switch_jitter < np.std(carry) < 1.5 * profile.switch_jitter + DT


@pytest.mark.parametrize("rate", [0.1, 0.4])
def test_hands_approach_the_moving_chassis_at_the_profile_rate(rate):
    profile = AssemblerProfile("probe", approach_rate=rate)
    person = ScriptedAssembler(profile)
    rng = np.random.default_rng(1)
    person.reset(rng, scene())
    while person.phase != "wait":
        person.step(scene(), rng, DT)
    starts, idle = 0, 0
    for _ in range(40_000):
        idle += person.approach == ""
        before = person.approach
        person.step(scene(moving=True), rng, DT)
        starts += before == "" and person.approach == "reach"
    # starts happen only while idle: a Poisson rate over idle time
    expected = rate * idle * DT
    assert abs(starts - expected) < 4 * np.sqrt(expected)


def test_no_approach_while_the_chassis_is_still():
    person = ScriptedAssembler(AssemblerProfile("probe", approach_rate=5.0))
    rng = np.random.default_rng(0)
    person.reset(rng, scene())
    for _ in range(300):
        person.step(scene(moving=False), rng, DT)
        assert person.approach == ""


def test_the_person_waits_until_the_chassis_is_at_their_station():
    person = ScriptedAssembler(get_assembler_profile("steady"))
    rng = np.random.default_rng(0)
    person.reset(rng, scene())
    for _ in range(200):
        out = person.step(scene(at_station=2), rng, DT)  # the wrong station: they need 1 first
    assert out["phase"] == "wait" and out["waiting"] and not person.installed.any()
    assert out["held"] == [[], [0, 1]]  # the left wheels, in the right hand
