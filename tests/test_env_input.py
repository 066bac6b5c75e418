"""Every registered env refuses bad input in one line, the same way (issue 22).

A property-based fuzz (hypothesis, derandomized) feeds each id bad actions, constructor
arguments, reset options and human profile strings: each must either work or raise a
one-line ``ValueError`` or ``TypeError``, never another exception. Plain tests pin each rule.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hrc_bench  # noqa: F401
from hrc_bench.cobot_pick_place.human import GestureSupervisorProfile
from hrc_bench.cobot_pick_place.profiles import get_gesture_profile
from hrc_bench.letter_assembly.human import OracleAcceptorProfile
from hrc_bench.letter_assembly.profiles import get_profile
from hrc_bench.station_assist.human import AssemblerProfile
from hrc_bench.teleop_assist.human import TeleopPartnerProfile
from hrc_bench.teleop_assist.profiles import get_teleop_profile
from hrc_bench.warehouse_collect.human import JoystickHelperProfile
from hrc_bench.warehouse_collect.profiles import get_helper_profile

IDS = (
    "HRC/LetterAssembly-v0",
    "HRC/LetterAssemblyAmbiguous-v0",
    "HRC/CobotPickPlace-v0",
    "HRC/TeleopAssist-v0",
    "HRC/TeleopAssistPickPlace-v0",
    "HRC/StationAssist-v0",
    "HRC/StationAssistSmall-v0",
    "HRC/WarehouseCollect-v0",
)
FUZZ = settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

# -- what the fuzz feeds -------------------------------------------------------------------------

_numbers = st.one_of(
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, -1, 0.5, 1e308, -1e308, 2**63, float("nan"), float("inf")]),
)
_junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=8),
    st.complex_numbers(max_magnitude=10),
    st.just(object()),
    st.just({"a": 1}),
)
_scalars = st.one_of(_numbers, _junk)


@st.composite
def _arrays(draw: st.DrawFn) -> np.ndarray:
    shape = tuple(draw(st.lists(st.integers(0, 8), max_size=3)))
    kind = draw(st.sampled_from(["f8", "f4", "i8", "u1", "b", "U3", "O", "c16"]))
    size = math.prod(shape)
    if kind == "U3":
        return np.array(
            draw(st.lists(st.text(max_size=3), min_size=size, max_size=size)), dtype="U3"
        ).reshape(shape)
    if kind == "O":
        return np.array([*draw(st.lists(_scalars, min_size=size, max_size=size)), None], dtype=object)[
            :size
        ].reshape(shape)
    values = draw(
        st.lists(
            st.floats(-1e6, 1e6) | st.sampled_from([np.nan, np.inf, -np.inf, 0.0, 1.0]),
            min_size=size,
            max_size=size,
        )
    )
    with np.errstate(all="ignore"):
        return np.array(values, dtype=np.float64).reshape(shape).astype(kind)


_nested = st.recursive(
    _scalars, lambda inner: st.lists(inner, max_size=4) | st.tuples(inner, inner), max_leaves=10
)
ACTIONS = st.one_of(_arrays(), _nested, _scalars)

_profile_words = st.sampled_from(
    ["latency", "noisy", "slow", "laggy", "patience", "misread", "every", "dwell", "tremor", "skill",
     "mistake", "impatient", "prefers-robotics", "prefers-zebra", "oracle", "calm", "steady", "novice"]
)  # fmt: skip
_profile_numbers = st.one_of(
    st.integers(0, 10**12).map(str),
    st.floats(0, 1e9, allow_nan=False).map(lambda x: f"{x:.4f}"),
    st.sampled_from(["0", "1", "0.5", "1.0", "100000000", "1" * 40, "9" * 5000]),
)
PROFILES = st.one_of(
    st.builds(lambda w, n: f"{w}-{n}", _profile_words, _profile_numbers),
    _profile_words,
    st.text(max_size=20),
)


def one_line_or_clean(call) -> object:
    """``call()``'s result, or None when it raised a one-line ValueError or TypeError."""
    try:
        return call()
    except (ValueError, TypeError) as e:
        message = str(e)
        assert message and "\n" not in message, f"{type(e).__name__} over several lines: {message!r}"
        return None


# -- the fuzz ----------------------------------------------------------------------------------------

_envs: dict[str, gym.Env] = {}


def _env(env_id: str) -> gym.Env:
    if env_id not in _envs:
        env = gym.make(env_id).unwrapped  # the env's own checks, not gymnasium's checker
        env.reset(seed=0)
        _envs[env_id] = env
    return _envs[env_id]


@pytest.mark.parametrize("env_id", IDS)
@FUZZ
@given(action=ACTIONS)
def test_bad_actions_step_or_raise_one_line(env_id, action):
    env = _env(env_id)
    result = one_line_or_clean(lambda: env.step(action))
    if result is not None and (result[2] or result[3]):
        env.reset(seed=0)


_KWARGS = {
    "HRC/LetterAssembly-v0": ("products", "blocks", "human", "render_mode"),
    "HRC/CobotPickPlace-v0": ("phase", "human", "render_mode", "render_size"),
    "HRC/TeleopAssist-v0": ("task", "control", "human", "reward_type", "time_limit", "terminate_on_success", "render_mode", "render_size"),
    "HRC/StationAssistSmall-v0": ("resolution", "human", "robot_speed", "robot_turn_speed", "waiting_weight", "safety_penalty", "noise", "render_mode"),
    "HRC/WarehouseCollect-v0": ("start", "human", "render_mode", "render_size"),
}  # fmt: skip
_KWARGS["HRC/LetterAssemblyAmbiguous-v0"] = _KWARGS["HRC/LetterAssembly-v0"]
_KWARGS["HRC/TeleopAssistPickPlace-v0"] = _KWARGS["HRC/TeleopAssist-v0"]
_KWARGS["HRC/StationAssist-v0"] = _KWARGS["HRC/StationAssistSmall-v0"]
_VALUES = st.one_of(_scalars, PROFILES, st.lists(_scalars, max_size=3), st.integers(-3, 3))


@pytest.mark.parametrize("env_id", IDS)
@FUZZ
@given(data=st.data())
def test_bad_kwargs_make_or_raise_one_line(env_id, data):
    name = data.draw(st.sampled_from(_KWARGS[env_id]))
    value = data.draw(_VALUES)
    spec = gym.spec(env_id)
    # gym.make reads render_mode itself (before the env sees it): build the env's class directly
    make = gym.envs.registration.load_env_creator(spec.entry_point)
    env = one_line_or_clean(lambda: make(**{**spec.kwargs, name: value}))
    if env is not None:
        env.close()


_OPTIONS = st.one_of(
    st.dictionaries(st.sampled_from(["product", "start", "phase", "bogus", "seed"]), _VALUES, max_size=2),
    _scalars,
)


@pytest.mark.parametrize("env_id", IDS)
@FUZZ
@given(options=_OPTIONS)
def test_bad_reset_options_reset_or_raise_one_line(env_id, options):
    env = _env(env_id)
    one_line_or_clean(lambda: env.reset(seed=0, options=options))
    env.reset(seed=0)


@FUZZ
@given(name=PROFILES)
def test_profile_strings_parse_or_raise_one_line(name):
    for parse in (get_profile, get_helper_profile, get_gesture_profile, get_teleop_profile):
        one_line_or_clean(lambda parse=parse: parse(name))


@pytest.mark.parametrize(
    "env_id",
    ["HRC/CobotPickPlace-v0", "HRC/TeleopAssist-v0", "HRC/WarehouseCollect-v0", "HRC/LetterAssembly-v0"],
)
@settings(FUZZ, max_examples=10)
@given(name=PROFILES)
def test_profile_strings_make_and_reset_or_raise_one_line(env_id, name):
    env = one_line_or_clean(lambda: gym.make(env_id, human=name, disable_env_checker=True))
    if env is not None:
        env.reset(seed=0)
        env.close()


# -- the rules, one by one ---------------------------------------------------------------------


def _finish(env: gym.Env) -> tuple[bool, bool]:
    """Step ``env`` (unwrapped) with a scripted policy until the env itself ends the episode."""
    u = env
    for _ in range(10_000):
        if hasattr(u, "needed_letter"):
            action = u.free_blocks(u.needed_letter)[0]
        elif hasattr(u, "person"):
            from hrc_bench.station_assist.expert import StationOracle

            action = StationOracle()(None, env=u)
        else:
            action = u.action_space.sample()
        _, _, terminated, truncated, _ = u.step(action)
        if terminated or truncated:
            return terminated, truncated
    raise AssertionError("the episode never ended")


# WarehouseCollect ends only when all 7 boxes are collected: test_warehouse_step_after_termination.
@pytest.mark.parametrize("env_id", [i for i in IDS if i != "HRC/WarehouseCollect-v0"])
def test_step_before_reset_and_after_the_end_is_one_clear_error(env_id):
    kwargs = (
        {"robot_speed": 10.0, "human": AssemblerProfile("brisk", work_time=0.5)}
        if "Station" in env_id
        else {}
    )
    env = gym.make(env_id, **kwargs).unwrapped
    env.action_space.seed(0)
    with pytest.raises(RuntimeError, match=r"^step\(\) called before reset\(\); call reset\(\)"):
        env.step(env.action_space.sample())
    env.reset(seed=0)
    terminated, _ = _finish(env)
    state = "terminated" if terminated else "truncated"
    with pytest.raises(
        RuntimeError, match=rf"^step\(\) called after the episode ended \({state}\); call reset\(\)"
    ):
        env.step(env.action_space.sample())
    env.reset(seed=1)
    env.step(env.action_space.sample())  # a new episode steps again


def test_warehouse_step_after_termination():
    env = gym.make("HRC/WarehouseCollect-v0").unwrapped
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        env.step(np.array([0.5, 0.5], np.float32))
    env.reset(seed=0)
    env._remaining = []  # every box collected: the next step ends the episode
    _, _, terminated, _, info = env.step(np.array([0.5, 0.5], np.float32))
    assert terminated and info["is_success"]
    with pytest.raises(RuntimeError, match=r"after the episode ended \(terminated\); call reset\(\)"):
        env.step(np.array([0.5, 0.5], np.float32))


def test_cobot_no_reward_after_a_successful_termination():
    """Before: the step after a successful place returned 4.99; now it refuses."""
    env = gym.make("HRC/CobotPickPlace-v0", phase="pick").unwrapped
    env.reset(seed=0)
    env._picked = True  # the pick is done: the next step terminates with success
    _, _, terminated, _, info = env.step(np.zeros(7, np.float32))
    assert terminated and info["is_success"]
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(7, np.float32))


def test_the_time_limit_wrapper_is_outside_the_env():
    env = gym.make("HRC/WarehouseCollect-v0", max_episode_steps=2)
    env.reset(seed=0)
    for _ in range(2):
        *_, truncated, _ = env.step(np.array([0.5, 0.5], np.float32))
    assert truncated
    env.step(np.array([0.5, 0.5], np.float32))  # the env itself did not end the episode


_TAKES = {
    "HRC/LetterAssembly-v0": "'product'",
    "HRC/LetterAssemblyAmbiguous-v0": "'product'",
    "HRC/CobotPickPlace-v0": "'phase', 'ranges'",
    "HRC/TeleopAssist-v0": "'ball'",
    "HRC/TeleopAssistPickPlace-v0": "none",
    "HRC/StationAssist-v0": "'start'",
    "HRC/StationAssistSmall-v0": "'start'",
    "HRC/WarehouseCollect-v0": "'start', 'scene'",
}


@pytest.mark.parametrize("env_id", IDS)
def test_unknown_reset_options_are_one_clear_error(env_id):
    env = _env(env_id)
    with pytest.raises(
        ValueError, match=rf"^unknown reset options \['bogus'\]; the env takes {_TAKES[env_id]}$"
    ):
        env.reset(seed=0, options={"bogus": 1})
    with pytest.raises(TypeError, match=r"^options must be a dict or None, got 5 of type int$"):
        env.reset(seed=0, options=5)
    env.reset(seed=0, options={})


@pytest.mark.parametrize(
    ("env_id", "kwargs", "error", "match"),
    [
        ("HRC/StationAssistSmall-v0", {"noise": -5}, ValueError, r"noise must be an integer in \[0, 255\] \(intensity levels\), got -5"),
        ("HRC/StationAssistSmall-v0", {"noise": 2.5}, ValueError, r"noise must be an integer in \[0, 255\]"),
        ("HRC/StationAssistSmall-v0", {"waiting_weight": float("nan")}, ValueError, r"waiting_weight must be a number >= 0 \(reward per second\), got nan"),
        ("HRC/StationAssistSmall-v0", {"safety_penalty": float("inf")}, ValueError, r"safety_penalty must be a number >= 0"),
        ("HRC/StationAssistSmall-v0", {"robot_turn_speed": -1}, ValueError, r"robot_turn_speed must be a number > 0 \(degrees/s\)"),
        ("HRC/StationAssistSmall-v0", {"resolution": [100000, 100000]}, ValueError, r"at most \[1600, 600\]"),
        ("HRC/CobotPickPlace-v0", {"render_size": -5}, ValueError, r"render_size must be an integer in \[16, 480\] \(pixels\), got -5"),
        ("HRC/WarehouseCollect-v0", {"render_size": "big"}, ValueError, r"render_size must be an integer in \[16, 480\]"),
        ("HRC/TeleopAssist-v0", {"render_size": 10**6}, ValueError, r"render_size must be an integer in \[16, 480\]"),
        ("HRC/TeleopAssist-v0", {"time_limit": float("inf")}, ValueError, r"time_limit must be a number in \(0, 3600\]"),
        ("HRC/TeleopAssist-v0", {"terminate_on_success": "yes"}, TypeError, r"terminate_on_success must be True or False"),
        ("HRC/TeleopAssist-v0", {"control": "human", "human": 5}, TypeError, r"human must be a teleop partner profile name"),
        ("HRC/LetterAssembly-v0", {"products": None}, ValueError, r"products must be a non-empty list of words, got None"),
    ],
)  # fmt: skip
def test_bad_constructor_arguments_are_one_clear_error(env_id, kwargs, error, match):
    with pytest.raises(error, match=match) as e:
        gym.make(env_id, **kwargs)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: get_gesture_profile("latency-100000000"), r"'latency-100000000': latency must be an integer in \[0, 80\] \(steps\), got 100000000"),
        (lambda: get_teleop_profile("latency-100000000"), r"latency must be an integer in \[0, 300\] \(steps\)"),
        (lambda: get_teleop_profile("noisy-5"), r"noise must be a number in \[0, 0.3\] \(m\), got 5.0"),
        (lambda: get_teleop_profile("tremor-1"), r"tremor must be a number in \[0, 0.3\] \(m\)"),
        (lambda: get_helper_profile("noisy-1000000"), r"stick_noise must be a number in \[0, 1\], got 1000000.0"),
        (lambda: get_helper_profile("slow-100000000"), r"reaction_delay must be an integer in \[0, 200\] \(steps\)"),
        (lambda: get_helper_profile("slow-" + "9" * 5000), r"the number is too long"),
        (lambda: get_profile("impatient-1000"), r"impatience must be an integer in \[1, 50\] \(rejections\)"),
        (lambda: get_gesture_profile("misread-0.7"), r"misclassification must be a probability in \[0, 0.5\)"),
        (lambda: get_gesture_profile("every-1000"), r"first_entry must be a \(min, max\) pair of integers, 0 <= min <= max <= 80"),
        (lambda: TeleopPartnerProfile(tremor_hz=50.0), r"tremor_hz must be a number in \(0, 5\] \(Hz\)"),
        (lambda: TeleopPartnerProfile(reaction_time=(1e4, 0.0)), r"reaction_time must be a \(mean, sd\) pair of seconds in \[0, 30\]"),
        (lambda: TeleopPartnerProfile(peak_speed=float("nan")), r"peak_speed must be a number in \(0, 3\] \(m/s\)"),
        (lambda: JoystickHelperProfile(progress_eps=-1.0), r"progress_eps must be a number in \[0, 2\] \(m\)"),
        (lambda: JoystickHelperProfile(backoff_steps=1000), r"backoff_steps must be an integer in \[0, 200\]"),
        (lambda: GestureSupervisorProfile(clearance=(0.1, 5.0)), r"clearance must be a \(min, max\) pair of distances, 0 < min <= max <= 0.5"),
        (lambda: OracleAcceptorProfile("x", preference=float("nan")), r"preference must be a number in \[0, 1\], got nan"),
        (lambda: AssemblerProfile("x", approach_rate=100.0), r"approach_rate must be a number in \[0, 10\]"),
    ],
)  # fmt: skip
def test_profile_parameters_out_of_range_state_the_range(make, match):
    with pytest.raises(ValueError, match=match) as e:
        make()
    assert "\n" not in str(e.value)


def test_named_profiles_are_all_in_range():
    """Every kind the cards register resolves each of its named profiles (each number in its range)."""
    from hrc_bench.humans import profiles

    kinds = profiles.kinds()
    assert set(kinds) == {
        "oracle_acceptor",
        "joystick_helper",
        "assembler",
        "gesture_supervisor",
        "teleop_partner",
    }
    for kind in kinds:
        names = profiles.profile_names(kind)
        assert names and all(profiles.get_profile(name, kind).name == name for name in names)
    with pytest.raises(
        ValueError, match="unknown human kind 'sleepy'; known kinds: assembler, gesture_supervisor"
    ):
        profiles.profile_names("sleepy")


@pytest.mark.parametrize(
    ("env_id", "n"),
    [("HRC/CobotPickPlace-v0", 7), ("HRC/TeleopAssist-v0", 4), ("HRC/WarehouseCollect-v0", 2)],
)
@pytest.mark.parametrize(
    ("action", "error", "match"),
    [
        (lambda n: np.array(["a"] * n), TypeError, r"of dtype <U1$"),
        (lambda n: np.zeros(n, dtype=object), TypeError, r"of dtype object$"),
        (lambda n: np.zeros(n, dtype=complex), TypeError, r"of dtype complex128$"),
        (lambda n: np.ones(n, dtype=bool), TypeError, r"of dtype bool$"),
        (lambda n: ["0.5"] * n, TypeError, r"of type list$"),
        (lambda n: None, TypeError, r"got None of type NoneType$"),
        (lambda n: [[0.5], [0.5, 0.5]], ValueError, r"be an array of shape"),
        (lambda n: np.zeros((n, n)), ValueError, r"got shape \(\d, \d\)$"),
        (lambda n: np.full(n, np.nan), ValueError, r"be finite"),
    ],
)  # fmt: skip
def test_box_actions_are_checked_the_same_way(env_id, n, action, error, match):
    env = _env(env_id)
    with pytest.raises(error, match=rf"^action must .*{match}") as e:
        env.step(action(n))
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    ("env_id", "n"),
    [("HRC/CobotPickPlace-v0", 7), ("HRC/TeleopAssist-v0", 4), ("HRC/WarehouseCollect-v0", 2)],
)
def test_integer_and_huge_actions_are_clipped_like_floats(env_id, n):
    a, b = gym.make(env_id).unwrapped, gym.make(env_id).unwrapped
    a.reset(seed=3)
    b.reset(seed=3)
    high = float(a.action_space.high[0])
    oa = a.step(np.full(n, 10**6, dtype=np.int64))[0]
    ob = b.step(np.full(n, 1e300))[0]
    assert oa.keys() == ob.keys() if isinstance(oa, dict) else np.array_equal(oa, ob)
    c = gym.make(env_id).unwrapped
    c.reset(seed=3)
    oc = c.step(np.full(n, high, dtype=np.float32))[0]
    if isinstance(oa, dict):
        assert all(np.array_equal(oa[k], oc[k]) for k in oa)
    else:
        assert np.array_equal(oa, oc)
