"""StationAssist demonstrations D1..D4 and the sitting: joystick recordings, the study's Algorithm 1 labelling, label error.

``hrc-bench datasets build --task HRC/StationAssistSmall-v0`` (or ``HRC/StationAssist-v0``, at
the study's 800 x 300) records the task card's four demonstrations, each by one demonstrator
(:class:`~hrc_bench.station_assist.human.JoystickDemonstrator`) at ``sample_hz`` (2 Hz), with the
study's four time series: timestamped images, the moments the robot starts moving, the
moments it stops, and the stop poses. Each image is labelled by Algorithm 1 with the card's
``dt`` and compared with the simulator's ground truth (``info["behaviour"]``); the build prints
the label error and a sweep over ``dt``.

It also records the ``sitting`` budget's demonstration (:data:`SITTING`, ``--tier sitting``):
what one person records in about 30 minutes, the card's ``[humans] demonstrator`` assembling
``[protocol.budgets.sitting] demonstration_rounds`` vehicles in a row from the seeds of their own
demonstration (D1's) on, with the same recording, jitter and labelling, so that its first
``rounds`` vehicles are that demonstration. Its meta adds ``extends`` (that demonstration),
``round_images`` (images per vehicle) and ``duration_s`` (:func:`duration_s`).

And the sitting split between two people (:data:`SITTING2`, ``--tier sitting2``), the study's Table II
question at the sitting's human time: the same number of vehicles, the first half by the card's
demonstrator (the sitting's own first vehicles) and the second by ``[datasets] sitting2``'s
demonstrator from its own seeds, with the same recording, jitter and labelling. Its meta adds
``demonstrators`` and ``seeds`` per vehicle.

Storage (lossless, documented array format): one ``.npz`` per demonstration (numpy's zip of
arrays, deflate-compressed, written atomically) at
``$MINARI_DATASETS_PATH/hrc-bench/<task>/<name>-v2.npz`` (default root ``~/.minari/datasets``,
beside the Minari datasets of the other tasks), with arrays

- ``images`` (N, H, W, 3) uint8, ``times`` (N,) float64 seconds, ``truth`` (N,) int64 ground
  truth behaviour (0 hold, k move to station k), ``poses`` (N, 6) chassis pose per image;
- ``move_times`` (M,), ``stop_times`` (S,), ``stop_poses`` (S, 6): the study's time series;
- ``labels`` (N,) int64: Algorithm 1's labels at the card's ``dt``;
- ``meta``: a JSON string (task, name, demonstrator, seed, rounds, station_offsets, sample_hz, dt,
  label_error, format).

A demonstration is ``rounds`` vehicles assembled in a row (about 1,300 images at 2 Hz): about
14 MB at 128 x 48, and about 940 MB of raw images at the study's 800 x 300 (build those only
if you mean to train at full resolution). The sitting's 8 vehicles (3,605 images) take about 38 MB
at 128 x 48, and 1.4 GB at 800 x 300 (2.6 GB raw: about 5 minutes and 5 GB of memory to build).

Version history: v2 (protocol revision 3): the demonstrator's stations shift per vehicle by the
card's ``station_jitter`` (a person does not stop a joystick-driven robot at the same pose twice);
v1 (revision 2): the assemblers work 30 s per part (v0, revision 1: 10 s; about 600 images per
demonstration).
"""

from __future__ import annotations

import io
import json
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hrc_bench.cards import SITTING, load_card, slug
from hrc_bench.evaluation.seeding import JITTER_STREAM
from hrc_bench.io import atomic_write_bytes
from hrc_bench.station_assist.env import STATIONS, StationAssistEnv, route_clearance
from hrc_bench.station_assist.human import AssemblerProfile, JoystickDemonstrator, get_assembler_profile
from hrc_bench.training.arguments import UsageError
from hrc_bench.training.datasets import DatasetMissingError, datasets_root

FORMAT = "hrc-bench/station-demo/1"
DATASET_VERSION = 2  # the file name's -vN; bumped when a recording changes (see the version history)
SITTING2 = "sitting2"
"""The sitting's vehicles split between the card's demonstrator and ``[datasets] sitting2``'s."""
MAX_ROUNDS = 100  # round r of demonstration i has seed 100 * seeds[i] + r: more would reach the next one's
MIN_HOLD = 6.0
"""Seconds: a stop the robot then holds at least this long (the person works there) is a station stop;
shorter ones (the person stopped the robot on the way, a hand near) are not. This is how the
station set {P} is abstracted from the robot's speed feedback."""


@dataclass(frozen=True)
class DatasetsConfig:
    """The card's ``[datasets]`` table."""

    names: tuple[str, ...]
    demonstrators: tuple[str, ...]
    seeds: tuple[int, ...]
    rounds: int
    station_jitter: tuple[float, float]
    sample_hz: int
    dt: float
    dt_sweep: tuple[float, ...]
    sitting_rounds: int | None = None
    """Vehicles in the sitting demonstration (``[protocol.budgets.sitting] demonstration_rounds``); None: none."""
    sitting_extends: str | None = None
    """The demonstration whose vehicles the sitting one continues: the card's ``[humans] demonstrator``'s."""
    sitting2: tuple[str, int] | None = None
    """``[datasets] sitting2``: the second person of :data:`SITTING2` and the seed of their vehicles; None: none."""

    @property
    def all_names(self) -> tuple[str, ...]:
        """D1..D4, then the sitting demonstration if the card has one, and sitting2 if it has that too."""
        if not self.sitting_rounds:
            return self.names
        return (*self.names, SITTING, SITTING2) if self.sitting2 else (*self.names, SITTING)

    @property
    def sitting_names(self) -> tuple[str, ...]:
        """The sitting tier's recordings: :data:`SITTING`, and :data:`SITTING2` if the card has one."""
        return tuple(n for n in self.all_names if n not in self.names)

    def source(self, name: str) -> tuple[int, int]:
        """The index in ``names`` of the demonstration whose seeds and demonstrator ``name`` uses, and its vehicles."""
        if name in (SITTING, SITTING2) and self.sitting_rounds and self.sitting_extends:
            return self.names.index(self.sitting_extends), self.sitting_rounds
        return self.names.index(name), self.rounds


@dataclass
class Demonstration:
    """One recorded demonstration: images, the study's time series, labels and ground truth."""

    images: np.ndarray
    times: np.ndarray
    truth: np.ndarray
    poses: np.ndarray
    move_times: np.ndarray
    stop_times: np.ndarray
    stop_poses: np.ndarray
    labels: np.ndarray
    meta: dict[str, Any]

    ARRAYS = ("images", "times", "truth", "poses", "move_times", "stop_times", "stop_poses", "labels")


def config(task_id: str) -> DatasetsConfig:
    card = load_card(task_id)
    table = tomllib.loads(Path(card.path).read_text(encoding="utf-8")).get("datasets")
    if not isinstance(table, dict):
        raise ValueError(f"{card.path} has no [datasets] table; {task_id} has no demonstration datasets")
    names, demonstrators = tuple(table["names"]), tuple(table["demonstrators"])
    sitting = card.budget("sitting").values.get("demonstration_rounds")  # every card has the tier
    extends = None
    if sitting is not None:
        if not 1 <= sitting <= MAX_ROUNDS:
            raise ValueError(
                f"{card.path} [protocol.budgets.sitting]: demonstration_rounds must be 1 to {MAX_ROUNDS} "
                f"vehicles, got {sitting}"
            )
        if card.demonstrator not in demonstrators:
            raise ValueError(
                f"{card.path}: the sitting demonstration is [humans] demonstrator {card.demonstrator!r}'s, "
                f"who records none of [datasets] {', '.join(names)}; make it one of {', '.join(demonstrators)}"
            )
        extends = names[demonstrators.index(card.demonstrator)]
    return DatasetsConfig(
        names,
        demonstrators,
        tuple(int(s) for s in table["seeds"]),
        int(table.get("rounds", 1)),
        _jitter(table.get("station_jitter", [0.0, 0.0]), card.path),
        int(table["sample_hz"]),
        float(table["dt"]),
        tuple(float(d) for d in table["dt_sweep"]),
        sitting,
        extends,
        _sitting2(table.get("sitting2"), card.path, sitting, tuple(int(s) for s in table["seeds"])),
    )


def _sitting2(value: Any, path: Any, rounds: int | None, seeds: tuple[int, ...]) -> tuple[str, int] | None:
    """``[datasets] sitting2 = { demonstrator = NAME, seed = N }``, checked; None where absent."""
    if value is None:
        return None
    if rounds is None or rounds < 2:
        raise ValueError(f"{path}: [datasets] sitting2 splits the sitting's vehicles, which needs 2 or more")
    if not (isinstance(value, dict) and set(value) == {"demonstrator", "seed"}):
        raise ValueError(
            f"{path}: [datasets] sitting2 must be {{ demonstrator = NAME, seed = N }}, got {value!r}"
        )
    name, seed = value["demonstrator"], value["seed"]
    get_assembler_profile(name)  # a one-line error for an unknown profile
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed > 0) or seed in seeds:
        raise ValueError(
            f"{path}: [datasets] sitting2 seed must be a positive integer none of [datasets] seeds use, got {seed!r}"
        )
    return str(name), seed


def _jitter(value: Any, path: Any) -> tuple[float, float]:
    if not (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) and v >= 0 for v in value)
    ):
        raise ValueError(
            f"{path}: [datasets] station_jitter must be [metres, degrees], two non-negative numbers, got {value!r}"
        )
    return float(value[0]), float(value[1])


def _check_name(cfg: DatasetsConfig, task_id: str, name: str) -> None:
    if name not in cfg.all_names:
        raise ValueError(f"unknown demonstration {name!r} for {task_id}; known: {', '.join(cfg.all_names)}")


def dataset_path(task_id: str, name: str) -> Path:
    _check_name(config(task_id), task_id, name)
    return datasets_root() / "hrc-bench" / slug(task_id).replace("_", "-") / f"{name}-v{DATASET_VERSION}.npz"


# -- Algorithm 1 --------------------------------------------------------------------------------------------


def station_of(pose: np.ndarray, stations: np.ndarray | None = None) -> int:
    """The station (1..K) nearest a stop pose (metres and degrees, 10 degrees counted as 1 cm)."""
    stations = np.asarray(STATIONS if stations is None else stations, float)
    d = np.abs(stations - np.asarray(pose, float))
    return int(np.argmin(np.linalg.norm(d[:, :3], axis=1) + 0.001 * d[:, 3:].sum(axis=1))) + 1


def stop_stations(move_times: np.ndarray, stop_times: np.ndarray, stop_poses: np.ndarray) -> np.ndarray:
    """The station of each stop, or 0 for a stop held less than ``MIN_HOLD`` seconds."""
    moves = np.asarray(move_times, float)
    out = np.zeros(len(stop_times), np.int64)
    for i, (t, pose) in enumerate(zip(stop_times, stop_poses, strict=True)):
        later = moves[moves > t]
        hold = later[0] - t if len(later) else np.inf
        out[i] = station_of(pose) if hold >= MIN_HOLD else 0
    return out


def label_images(
    times: np.ndarray,
    move_times: np.ndarray,
    stop_times: np.ndarray,
    stop_stations: np.ndarray,
    dt: float,
) -> np.ndarray:
    """The study's Algorithm 1: label each image "moving to P" (the station k) or "stop" (0).

    An image after a move time minus ``dt`` and before the stop that ends that move is
    "moving to P", P the pose of that stop; an image after the stop and before the next move
    time minus ``dt`` is "stop at current position". (The algorithm's "nearest" stop and move
    are read as the stop ending, and the move starting, the motion the image falls in, which
    is what its Fig. 4 shows for any durations.) A stop that is at no station (the person
    stopped the robot on the way) takes the station of the next stop that is one.
    """
    times, moves, stops = (np.asarray(a, float) for a in (times, move_times, stop_times))
    stations = np.asarray(stop_stations, int)
    # a stop at no station: labelled as moving on to the next station stop
    target = stations.copy()
    for i in range(len(target) - 2, -1, -1):
        if target[i] == 0:
            target[i] = target[i + 1]
    labels = np.zeros(len(times), np.int64)
    for i, t in enumerate(times):
        j = int(np.searchsorted(moves - dt, t, side="right")) - 1
        if j < 0:
            continue  # before the first move: stop
        s = int(np.searchsorted(stops, moves[j], side="right"))
        if s < len(stops) and t < stops[s]:
            labels[i] = target[s] if stations[s] == 0 else stations[s]
    return labels


def hazard_images(demo: Demonstration) -> np.ndarray:
    """Which images were taken during a hazard stop: labelled "stop" while held at no station.

    Read from the study's time series alone (a stop held less than ``MIN_HOLD``, the next move
    time, the labels), not from the simulator's ground truth.
    """
    times, moves = np.asarray(demo.times, float), np.asarray(demo.move_times, float)
    stations = stop_stations(demo.move_times, demo.stop_times, demo.stop_poses)
    mask = np.zeros(len(times), bool)
    for t, station in zip(np.asarray(demo.stop_times, float), stations, strict=True):
        if station == 0:
            later = moves[moves > t]
            mask |= (times > t) & (times < (later[0] if len(later) else np.inf))
    return mask & (np.asarray(demo.labels) == 0)


def label_error(labels: np.ndarray, truth: np.ndarray) -> float:
    """Fraction of images whose label differs from the ground truth."""
    return float(np.mean(np.asarray(labels) != np.asarray(truth))) if len(truth) else 0.0


def relabel(demo: Demonstration, dt: float) -> np.ndarray:
    stations = stop_stations(demo.move_times, demo.stop_times, demo.stop_poses)
    return label_images(demo.times, demo.move_times, demo.stop_times, stations, dt)


# -- recording ----------------------------------------------------------------------------------------------


def _record_round(env: gym.Env, seed: int, sample_hz: int) -> dict[str, list[Any]]:
    """One vehicle assembled by the joystick demonstrator: images at ``sample_hz`` and the time series."""
    u: Any = env.unwrapped
    every = round(1.0 / (sample_hz * u.dt))
    demonstrator = JoystickDemonstrator()
    demonstrator.reset(seed)
    obs, info = env.reset(seed=seed)
    out: dict[str, list[Any]] = {
        "images": [obs],
        "times": [0.0],
        "truth": [info["behaviour"]],
        "poses": [info["pose"]],
        "move_times": [],
        "stop_times": [],
        "stop_poses": [],
    }
    step = 0
    while True:
        obs, _, terminated, truncated, info = env.step(demonstrator(obs, env=u))
        step += 1
        start = round(info["time_s"] - u.dt, 6)  # the step began then
        if info["robot_started"]:
            out["move_times"].append(start)
        if info["robot_stopped"]:
            out["stop_times"].append(start)
            out["stop_poses"].append(info["pose"])
        if step % every == 0:
            out["images"].append(obs)
            out["times"].append(info["time_s"])
            out["truth"].append(info["behaviour"])
            out["poses"].append(info["pose"])
        if terminated or truncated:
            out["completed"] = [bool(terminated)]
            return out


def round_profile(cfg: DatasetsConfig, i: int, r: int) -> AssemblerProfile:
    """Demonstration ``i``'s demonstrator for its vehicle ``r``, stations jittered (:func:`jittered`)."""
    return jittered(cfg, cfg.demonstrators[i], cfg.seeds[i], r)


def jittered(cfg: DatasetsConfig, demonstrator: str, seed: int, r: int) -> AssemblerProfile:
    """``demonstrator`` for their vehicle ``r`` (seed ``100 * seed + r``), stations jittered.

    A person does not stop a joystick-driven robot at the same pose twice: for each vehicle
    their stations shift by a normal draw of ``station_jitter`` (metres on each of x, y, z;
    degrees of yaw) from a stream of the round's seed, redrawn while a route would come
    within the warn distance (plus the hands' tremor) of their resting hands.
    """
    profile = get_assembler_profile(demonstrator)
    metres, degrees = cfg.station_jitter
    if metres == 0 and degrees == 0:
        return profile
    rng = np.random.default_rng([seed * 100 + r, JITTER_STREAM])
    for _ in range(100):
        x, y, z = (
            round(float(a + b), 4)
            for a, b in zip(profile.station_offset, rng.normal(0.0, metres, 3), strict=True)
        )
        candidate = replace(
            profile,
            station_offset=(x, y, z),
            station_yaw=round(profile.station_yaw + float(rng.normal(0.0, degrees)), 2),
        )
        if route_clearance(candidate) > StationAssistEnv.warn_distance + 3.0:
            return candidate
    raise ValueError(f"station_jitter {cfg.station_jitter} leaves no route clear of the resting hands")


def record(task_id: str, name: str, rounds: int | None = None) -> Demonstration:
    """Record demonstration ``name``: its vehicles in a row, one time series (deterministic).

    ``rounds``: how many vehicles (default: the card's, ``rounds`` for D1..D4 and
    ``demonstration_rounds`` for :data:`SITTING`); vehicle r of any count is the same.
    """
    cfg = config(task_id)
    _check_name(cfg, task_id, name)
    i, card_rounds = cfg.source(name)
    rounds = card_rounds if rounds is None else rounds
    if not 1 <= rounds <= MAX_ROUNDS:
        raise ValueError(f"a demonstration is 1 to {MAX_ROUNDS} vehicles, got rounds={rounds}")
    parts: dict[str, list[Any]] = {}
    offset = 0.0
    vehicles = [(cfg.demonstrators[i], cfg.seeds[i], r) for r in range(rounds)]
    if (
        name == SITTING2 and cfg.sitting2
    ):  # the first half the card's demonstrator's, then the second person's
        half = rounds // 2
        vehicles = vehicles[:half] + [(*cfg.sitting2, r) for r in range(rounds - half)]
    profiles = [jittered(cfg, *v) for v in vehicles]
    round_images = []
    for (_, seed, r), profile in zip(vehicles, profiles, strict=True):
        env = gym.make(task_id, human=profile)
        one = _record_round(env, seed * 100 + r, cfg.sample_hz)
        env.close()
        for key in ("times", "move_times", "stop_times"):
            one[key] = [t + offset for t in one[key]]
        offset = one["times"][-1] + 1.0 / cfg.sample_hz  # the next vehicle is in place by the next image
        round_images.append(len(one["times"]))
        for key, values in one.items():
            parts.setdefault(key, []).extend(values)
    demo = Demonstration(
        images=np.stack(parts["images"]),
        times=np.round(np.array(parts["times"], float), 6),
        truth=np.array(parts["truth"], np.int64),
        poses=np.array(parts["poses"]),
        move_times=np.round(np.array(parts["move_times"], float), 6),
        stop_times=np.round(np.array(parts["stop_times"], float), 6),
        stop_poses=np.array(parts["stop_poses"]).reshape(-1, 6),
        labels=np.zeros(len(parts["times"]), np.int64),
        meta={
            "format": FORMAT,
            "task": task_id,
            "name": name,
            "demonstrator": cfg.demonstrators[i],
            "seed": cfg.seeds[i],
            "rounds": rounds,
            "station_offsets": [[*p.station_offset, p.station_yaw] for p in profiles],
            "sample_hz": cfg.sample_hz,
            "dt": cfg.dt,
            "completed": all(parts["completed"]),
        },
    )
    demo.labels = relabel(demo, cfg.dt)
    demo.meta["label_error"] = label_error(demo.labels, demo.truth)
    if name in (SITTING, SITTING2):  # D1..D4's meta stays as it was
        demo.meta.update(extends=cfg.names[i], round_images=round_images, duration_s=duration_s(demo))
    if name == SITTING2:
        demo.meta.update(
            demonstrator=" and ".join(dict.fromkeys(v[0] for v in vehicles)),
            demonstrators=[v[0] for v in vehicles],
            seeds=[v[1] * 100 + v[2] for v in vehicles],
        )
    return demo


def duration_s(demo: Demonstration) -> float:
    """Simulated seconds a demonstration spans: from its first image until the next would be taken.

    Each image stands for ``1 / sample_hz`` seconds (and the next vehicle is in place by the next
    image), so this is the number of images over ``sample_hz``.
    """
    return float(demo.times[-1]) + 1.0 / demo.meta["sample_hz"] if len(demo.times) else 0.0


def save(demo: Demonstration, path: Path) -> Path:
    buffer = io.BytesIO()
    arrays = {k: getattr(demo, k) for k in Demonstration.ARRAYS}
    np.savez_compressed(buffer, meta=np.array(json.dumps(demo.meta)), **arrays)  # type: ignore[arg-type]
    return atomic_write_bytes(path, buffer.getvalue())


def load(task_id: str, name: str) -> Demonstration:
    """A stored demonstration; a missing one raises :class:`DatasetMissingError` naming the build command."""
    path = dataset_path(task_id, name)
    tier = f" --tier {name}" if name in (SITTING, SITTING2) else ""
    if not path.exists():
        raise DatasetMissingError(
            f"demonstration {name} of {task_id} is not built under {datasets_root()}; build it with "
            f"`hrc-bench datasets build --task {task_id}{tier}`"
        )
    with np.load(path) as data:
        arrays = {k: data[k] for k in Demonstration.ARRAYS}
        meta = json.loads(str(data["meta"]))
    if (
        name in (SITTING, SITTING2) and meta["rounds"] != config(task_id).sitting_rounds
    ):  # the card's budget changed
        raise ValueError(
            f"demonstration {name} at {path} has {meta['rounds']} vehicles, the task card's sitting budget "
            f"{config(task_id).sitting_rounds}; rebuild it with "
            f"`hrc-bench datasets build --task {task_id}{tier} --overwrite`"
        )
    return Demonstration(**arrays, meta=meta)


def build(task_id: str, names: list[str] | None = None, overwrite: bool = False) -> list[Path]:
    """Record and store demonstrations (all of the card's by default); refuses to overwrite unless asked."""
    cfg = config(task_id)
    paths = []
    for name in names or list(cfg.all_names):
        path = dataset_path(task_id, name)
        if path.exists() and not overwrite:
            raise FileExistsError(
                f"demonstration {name} already exists at {path}; pass --overwrite to rebuild it"
            )
        paths.append(save(record(task_id, name), path))
    return paths


def verify(task_id: str, name: str) -> int:
    """Check a stored demonstration equals a fresh recording; return its number of images."""
    stored, fresh = load(task_id, name), record(task_id, name)
    for key in Demonstration.ARRAYS:
        if not np.array_equal(getattr(stored, key), getattr(fresh, key)):
            raise ValueError(
                f"demonstration {name} of {task_id} differs from a fresh recording in {key!r}; rebuild it "
                f"with `hrc-bench datasets build --task {task_id} --overwrite`"
            )
    return len(stored.times)


def dt_sweep(demos: list[Demonstration], dts: tuple[float, ...]) -> dict[float, float]:
    """Label error over all images of ``demos`` for each ``dt``."""
    out = {}
    for dt in dts:
        wrong = sum(int(np.sum(relabel(d, dt) != d.truth)) for d in demos)
        out[dt] = wrong / sum(len(d.truth) for d in demos)
    return out


def report(task_id: str, demos: list[Demonstration]) -> str:
    """The label-error report: per demonstration at the card's dt, the sitting's size, and the dt sweep.

    The sweep is over D1..D4 of ``demos`` (the sitting's first vehicles are D1's; alone, over it).
    """
    cfg = config(task_id)
    lines = [
        f"{'demo':<7} {'demonstrator':<13} {'images':>6} {'moves':>5} {'hazard stops':>12} "
        f"{'label error @ dt=' + str(cfg.dt):>20}"
    ]
    for d in demos:
        err = label_error(relabel(d, cfg.dt), d.truth)
        hazards = int(np.sum(stop_stations(d.move_times, d.stop_times, d.stop_poses) == 0))
        lines.append(
            f"{d.meta['name']:<7} {d.meta['demonstrator']:<13} {len(d.times):>6} {len(d.move_times):>5} "
            f"{hazards:>12} {100 * err:>19.2f}%"
        )
    for d in demos:
        if d.meta["name"] in (SITTING, SITTING2):
            lines.append(sitting_summary(d, cfg.rounds))
    swept = [d for d in demos if d.meta["name"] not in (SITTING, SITTING2)] or demos
    sweep = dt_sweep(swept, cfg.dt_sweep)
    lines.append(
        f"dt sweep ({', '.join(d.meta['name'] for d in swept)}): "
        + ", ".join(f"{dt:g}s {100 * e:.2f}%" for dt, e in sweep.items())
    )
    return "\n".join(lines)


def sitting_summary(demo: Demonstration, rounds: int) -> str:
    """One line: whose the sitting demonstration is, its vehicles, images and simulated duration."""
    m = demo.meta
    if m["name"] == SITTING2:
        return f"{m['name']}: {pair_summary(demo)}"
    return (
        f"{m['name']}: {m['demonstrator']}'s {m['rounds']} vehicles from {m['extends']}'s seeds on (the first "
        f"{min(rounds, m['rounds'])} are {m['extends']}'s), {len(demo.times)} images, "
        f"{duration_s(demo):g} s of simulated time"
    )


def pair_summary(demo: Demonstration) -> str:
    """:data:`SITTING2`'s two people, their vehicles, its images and simulated duration."""
    m = demo.meta
    first = m["demonstrators"].count(m["demonstrators"][0])
    return (
        f"{m['demonstrators'][0]}'s first {first} vehicles of the sitting, then "
        f"{m['demonstrators'][-1]}'s {m['rounds'] - first} from their own seeds, {len(demo.times)} images, "
        f"{duration_s(demo):g} s of simulated time"
    )


def cli(action: str, task_id: str, which: str, overwrite: bool, budget: str = "full") -> None:
    """``hrc-bench datasets build|verify --task HRC/StationAssist...`` (``--tier``: D1..D4, sitting or all;
    ``--budget sitting``: the sitting's demonstration)."""
    cfg = config(task_id)
    if budget == SITTING and which not in ("all", *cfg.sitting_names):
        raise UsageError(
            f"StationAssist's sitting demonstrations are --tier {' or '.join(cfg.sitting_names)} (or all)"
        )
    names = list(cfg.all_names) if which == "all" else [which]
    if budget == SITTING and which == "all":
        names = list(cfg.sitting_names)
    for name in names:
        dataset_path(task_id, name)  # validates the name
    if action == "verify":
        for name in names:
            print(f"{task_id} {name}: {verify(task_id, name)} images, identical to a fresh recording")
        return
    demos = []
    for name in names:
        path = dataset_path(task_id, name)
        if path.exists() and not overwrite:
            print(f"{task_id} {name}: already built at {path} (--overwrite rebuilds it)")
        else:
            save(record(task_id, name), path)
            print(f"built {task_id} {name} at {path}")
        demos.append(load(task_id, name))
    print(report(task_id, demos))
