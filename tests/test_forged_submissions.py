"""Forged and careless submissions: `validate`, `verify` and `leaderboard build` each refuse them in one line.

Each case starts from a published results file and edits it the way a hostile submitter (or a careless
script) would. Every refusal names the file, and where a record is at fault, the record.
"""

from __future__ import annotations

import copy
import json
import math
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hrc_bench.cards import load_card
from hrc_bench.cli import main
from hrc_bench.io import atomic_write_json
from hrc_bench.leaderboard.tables import build_leaderboard
from hrc_bench.results.schema import MAX_NAME, ResultsError
from hrc_bench.results.submissions import SubmissionsError, validate
from hrc_bench.results.verify import verify_results, write_stamp

# the protocol's episodes of one LetterAssembly policy: eval seeds x test humans x products x episodes
_LETTER = load_card("HRC/LetterAssembly-v0")
LETTER_EPISODES = len(_LETTER.eval_seeds) * len(_LETTER.test_humans) * 3 * _LETTER.episodes_per_product

PUBLISHED = Path(__file__).resolve().parent.parent / "leaderboards" / "submissions"
RANDOM = PUBLISHED / "random_letter_assembly.json"
TELEOP = PUBLISHED / "human_teleop_assist_full.json"


def load(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text(encoding="utf-8"))


def forged_short_episodes(data: dict[str, Any]) -> None:
    """The issue's forgery: every record cut to its first action, the episode limit set to 1 by a kwarg."""
    for r in data["records"]:
        r["actions"] = r["actions"][:1]
        r["length"] = 1
        r["return"] = 1.0
        r["env_kwargs"] = {"max_episode_steps": 1}


def drop_one_episode(data: dict[str, Any]) -> None:
    data["records"].pop()


def add_one_episode(data: dict[str, Any]) -> None:
    extra = copy.deepcopy(data["records"][-1])
    extra["episode"] += 1
    data["records"].append(extra)


def other_gymnasium(data: dict[str, Any]) -> None:
    data["meta"]["packages"]["gymnasium"] = "0.29.1"


def kwarg_human(data: dict[str, Any]) -> None:
    data["records"][3]["env_kwargs"] = {"human": "oracle"}


def float_actions_on_a_discrete_task(data: dict[str, Any]) -> None:
    data["records"][3]["action_dtype"] = "float32"
    data["records"][3]["actions"] = [[float(a)] for a in data["records"][3]["actions"]]


def action_out_of_range(data: dict[str, Any]) -> None:
    data["records"][3]["actions"][0] = 99


def longer_than_the_limit(data: dict[str, Any]) -> None:
    r = data["records"][3]
    r["actions"] = r["actions"] + [0] * 500
    r["length"] = len(r["actions"])


def length_not_its_action_log(data: dict[str, Any]) -> None:
    data["records"][3]["length"] += 1


def huge_method_name(data: dict[str, Any]) -> None:
    data["meta"]["method"] = "x" * 100_000


def nan_in_training(data: dict[str, Any]) -> None:
    data["training"] = {"elapsed_s": math.nan}


def infinity_in_hyperparameters(data: dict[str, Any]) -> None:
    data["meta"]["hyperparameters"] = {"lr": math.inf}


def huge_command(data: dict[str, Any]) -> None:
    data["meta"]["command"] = "python x.py " + "--flag " * 1000


def long_policy_id(data: dict[str, Any]) -> None:
    for r in data["records"]:
        r["policy"] = "p" * (MAX_NAME + 1)


# (edit, what the one-line refusal says, whether it names a record)
LETTER_CASES: dict[str, tuple[Callable[[dict[str, Any]], None], str, bool]] = {
    "forged short episodes": (forged_short_episodes, r"env_kwargs has 'max_episode_steps'; the protocol allows none", True),
    "a missing episode": (drop_one_episode, rf"lacks 1 of the protocol's {LETTER_EPISODES} episodes", False),
    "an extra episode": (add_one_episode, r"twice or outside the protocol", False),
    "other package versions": (other_gymnasium, r"made with gymnasium 0\.29\.1", False),
    "env_kwargs human": (kwarg_human, r"env_kwargs has 'human'", True),
    "float actions on a discrete task": (float_actions_on_a_discrete_task, r"action_dtype 'float32' on HRC/LetterAssembly-v0", True),
    "action out of range": (action_out_of_range, r"action 99 is outside HRC/LetterAssembly-v0's action space \[0, 15\)", True),
    "longer than the episode limit": (longer_than_the_limit, r"outside 1 to \d+, HRC/LetterAssembly-v0's registered episode limit", True),
    "length is not its action log": (length_not_its_action_log, r"\['actions'\] is a list of \d+; expected a list of \d+ actions", True),
    "a 100,000-character method": (huge_method_name, r"meta\['method'\] is 'xxx.*\(100,002 characters\); expected a string of 1 to 80", False),
    "NaN in training": (nan_in_training, r"training\['elapsed_s'\] is nan; every number in a results file is finite", False),
    "Infinity in hyperparameters": (infinity_in_hyperparameters, r"hyperparameters'\]\['lr'\] is inf", False),
    "a huge command": (huge_command, r"meta\['command'\] is a string of 7,012 characters", False),
    "a long policy id": (long_policy_id, r"\['policy'\] is 'ppp.*; expected a string of 1 to 80", True),
}  # fmt: skip


def write(tmp_path: Path, data: dict[str, Any], name: str) -> Path:
    path = tmp_path / "leaderboards" / "submissions" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    # json.dumps, not atomic_write_json: a forger writes NaN and Infinity, which the project's writer refuses.
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def one_line(message: str) -> str:
    assert "\n" not in message and len(message) < 600, message
    return message


@pytest.mark.parametrize("case", list(LETTER_CASES))
def test_validate_verify_and_build_refuse_a_forged_file(case: str, tmp_path: Path, capsys: Any) -> None:
    edit, reason, names_a_record = LETTER_CASES[case]
    data = load(RANDOM)
    edit(data)
    path = write(tmp_path, data, "forged_letter_assembly.json")

    with pytest.raises(ResultsError, match=reason) as e:
        validate(path)
    message = one_line(str(e.value))
    assert str(path) in message and (not names_a_record or "records[" in message)

    with pytest.raises(SubmissionsError, match=reason) as built:
        build_leaderboard(path.parent, tmp_path / "leaderboards")
    assert built.value.errors == [message]
    assert not (tmp_path / "leaderboards" / "letter_assembly.md").exists()  # nothing half published

    # verify refuses it as well: before replaying (what a record may claim) or on replay (the numbers).
    assert main(["verify", str(path), "--stamp"]) == 2
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and path.name in out[0] and "verified:" not in out[0], out
    assert not (tmp_path / "leaderboards" / "verified").exists()


def test_the_forged_file_is_refused_even_without_its_kwargs(tmp_path: Path) -> None:
    """Cut to one action but with no kwarg to end the episode there: the replay sees the episode go on."""
    data = load(RANDOM)
    forged_short_episodes(data)
    for r in data["records"]:
        del r["env_kwargs"]
    path = write(tmp_path, data, "forged_letter_assembly.json")
    report = verify_results(path)
    assert not report.ok and "the episode is not over after its 1 logged actions" in report.summary()
    with pytest.raises(ValueError, match="only a verified file gets a stamp"):
        write_stamp(report)


def test_verify_names_the_file_and_record_and_checks_the_other_files(tmp_path: Path, capsys: Any) -> None:
    bad = load(RANDOM)
    bad["records"][3]["actions"][0] = 99
    bad_path = write(tmp_path, bad, "bad_letter_assembly.json")
    good_path = tmp_path / "leaderboards" / "submissions" / "random_letter_assembly.json"
    shutil.copyfile(RANDOM, good_path)
    assert main(["verify", str(bad_path), str(good_path)]) == 2
    captured = capsys.readouterr()
    lines = captured.out.strip().splitlines()
    assert lines[0].startswith("FAILED: ") and "bad_letter_assembly.json: records[3]" in lines[0]
    assert lines[1].startswith(f"random_letter_assembly.json: verified: {LETTER_EPISODES} episodes")
    assert "1 of 2 files failed verification" in captured.err and "Traceback" not in captured.err


def test_a_replay_that_raises_is_a_mismatch_of_its_record(tmp_path: Path) -> None:
    """What validation cannot see (here a product the env does not know) fails that record, not the run."""
    data = load(RANDOM)
    data["records"][5]["product"] = "NOTAWORD"
    path = write(tmp_path, data, "odd_letter_assembly.json")
    report = verify_results(path)
    assert not report.ok and report.replayed == len(data["records"])
    assert len(report.mismatches) == 1 and report.mismatches[0].startswith("records[5] ")
    assert "the replay raised ValueError" in report.mismatches[0]


TELEOP_CASES: dict[str, tuple[Callable[[dict[str, Any]], None], str]] = {
    "a mode the protocol does not evaluate": (
        lambda d: d["records"][2]["env_kwargs"].update(control="autopilot"),
        r"env_kwargs\['control'\] is 'autopilot'; the protocol evaluates 'human_agent', 'human_human', 'human', 'agent'",
    ),
    "a kwarg besides control": (
        lambda d: d["records"][2]["env_kwargs"].update(fusion_gain=0.0),
        r"env_kwargs has 'fusion_gain'; the protocol allows only control",
    ),
    "a record's control and its kwarg disagree": (
        lambda d: d["records"][2].update(control="agent"),
        r"control is 'agent' but env_kwargs\['control'\] is 'human'; they must agree",
    ),
    "an action of the wrong shape": (
        lambda d: d["records"][2].update(actions=[a[:3] for a in d["records"][2]["actions"]]),
        r"actions of shape \(3,\); HRC/TeleopAssist-v0's actions have shape \(4,\)",
    ),
    "a non-finite action": (
        lambda d: d["records"][2]["actions"][0].__setitem__(0, math.inf),
        r"\['actions'\] holds \[inf, .*expected lists of the same 1 to 64 finite numbers",
    ),
    "integer actions on a continuous task": (
        lambda d: d["records"][2].update(action_dtype="int64"),
        r"action_dtype is 'int64'; HRC/TeleopAssist-v0's actions are arrays logged as float32 or float64",
    ),
}


@pytest.mark.parametrize("case", list(TELEOP_CASES))
def test_a_record_claims_only_the_kwargs_and_actions_of_the_protocol(case: str, tmp_path: Path) -> None:
    edit, reason = TELEOP_CASES[case]
    data = load(TELEOP)
    edit(data)
    path = write(tmp_path, data, "forged_teleop_assist_full.json")
    with pytest.raises(ResultsError, match=reason) as e:
        validate(path)
    assert "records[2]" in one_line(str(e.value))
    with pytest.raises(ResultsError, match=reason):
        verify_results(path)


def test_an_oversized_integer_is_one_line_naming_the_file(tmp_path: Path) -> None:
    path = tmp_path / "big.json"
    path.write_text(
        RANDOM.read_text(encoding="utf-8").replace('"episode":0,', '"episode":' + "9" * 5000 + ",", 1)
    )
    with pytest.raises(ResultsError, match=r"big\.json: not valid JSON \(Exceeds the limit") as e:
        validate(path)
    one_line(str(e.value))


def test_a_finite_action_outside_the_box_is_an_action_the_env_clips(tmp_path: Path) -> None:
    """A policy may output 1.2: every continuous env clips it, as the replay does, so validate takes it."""
    data = load(TELEOP)
    data["records"][2]["actions"][0][0] = 1.5
    validate(write(tmp_path, data, "clipped_teleop_assist_full.json"))


def test_a_smoke_evaluation_of_a_tier_with_fewer_episodes_validates(tmp_path: Path) -> None:
    """`hrc-bench evaluate --budget smoke` evaluates the tier's episodes_per_condition, as validate expects."""
    out = tmp_path / "smoke.json"
    assert (
        main(
            [
                "evaluate",
                "--task",
                "HRC/TeleopAssist-v0",
                "--policy",
                "builtin:random",
                "--budget",
                "smoke",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert len(validate(out).records) == 12  # 3 eval seeds x 4 partners x 1 episode


def test_the_published_files_still_validate_and_pass_the_record_checks() -> None:
    for path in sorted(PUBLISHED.glob("*.json")):
        validate(path)


def test_written_files_get_the_usual_permissions(tmp_path: Path) -> None:
    import os

    mask = os.umask(0o022)  # the process's umask, which the writer read at import
    os.umask(mask)
    path = atomic_write_json(tmp_path / "results.json", {"a": 1})
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask  # 0644 under the usual umask 022, not mkstemp's 0600
