"""Submitting: evaluate -> submit -> validate -> verify -> leaderboard, and hostile submissions refused or inert."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import hrc_bench
from hrc_bench.cards import load_card
from hrc_bench.cli import main
from hrc_bench.evaluation.policies import RandomPolicy
from hrc_bench.evaluation.protocol import evaluate, results_file
from hrc_bench.io import atomic_write_json
from hrc_bench.leaderboard.tables import build_leaderboard
from hrc_bench.results import submissions
from hrc_bench.results.schema import ResultsError
from hrc_bench.results.submissions import safe_name, submit, validate
from hrc_bench.results.verify import is_verified, spot_check, verify_results, write_stamp

# the protocol's episodes of one LetterAssembly policy: eval seeds x test humans x products x episodes
_LETTER = load_card("HRC/LetterAssembly-v0")
LETTER_EPISODES = len(_LETTER.eval_seeds) * len(_LETTER.test_humans) * 3 * _LETTER.episodes_per_product

TASK = "HRC/LetterAssembly-v0"
HOSTILE = "<script>alert(1)</script><img src=x onerror=alert(2)>[x](javascript:y)|=c"


@pytest.fixture(scope="module")
def evaluated() -> dict[str, Any]:
    """A real results file: the random policy under LetterAssembly's protocol, with action logs."""
    env = gym.make(TASK)
    records = evaluate(RandomPolicy(env.action_space), load_card(TASK), policy_id="random-test")
    return results_file(records, method="Random test", task=TASK, budget="none", train_seeds=[])


def write(tmp_path: Path, data: dict[str, Any], name: str = "results.json") -> Path:
    return atomic_write_json(tmp_path / name, data)


def refused(path: Path, match: str, **kw: Any) -> str:
    with pytest.raises(ResultsError, match=match) as e:
        validate(path, **kw)
    message = str(e.value)
    assert "\n" not in message
    return message


# -- the user's path --------------------------------------------------------------------------------------


def test_evaluate_submit_validate_verify_and_see_the_row(tmp_path, evaluated, capsys):
    results = write(tmp_path, evaluated)
    assert all(len(r["actions"]) == r["length"] for r in evaluated["records"])
    subs = tmp_path / "leaderboards" / "submissions"
    path = submit(results, name="My Method", authors="A. Person", url="https://example.org/p", out_dir=subs)
    assert path.name == "my_method_letter_assembly_none.json"
    assert main(["validate", str(path)]) == 0
    assert main(["verify", str(path), "--stamp"]) == 0
    assert f"verified: {LETTER_EPISODES} episodes" in capsys.readouterr().out
    assert is_verified(path)
    build_leaderboard(subs, tmp_path / "leaderboards")
    table = (tmp_path / "leaderboards" / "letter_assembly.md").read_text()
    row = next(line for line in table.splitlines() if line.startswith("| My Method"))
    assert "| yes |" in row
    page = (tmp_path / "leaderboards" / "index.html").read_text()
    assert "My Method" in page and "submissions/my_method_letter_assembly_none.json" in page

    # Edit one number: verify fails, and the stamp no longer matches the file's bytes.
    data = json.loads(path.read_text())
    data["records"][3]["return"] += 1.0
    path.write_text(json.dumps(data))
    assert not is_verified(path)
    assert main(["verify", str(path)]) == 2
    assert "return is" in capsys.readouterr().out
    build_leaderboard(subs, tmp_path / "leaderboards")
    row = next(
        line
        for line in (tmp_path / "leaderboards" / "letter_assembly.md").read_text().splitlines()
        if line.startswith("| My Method")
    )
    assert "| no |" in row


@pytest.mark.parametrize(
    ("field", "value"),
    [("return", 5.0), ("length", 3), ("success", True), ("rejections", 999), ("invalid_offers", 42)],
)
def test_verify_catches_each_edited_number(tmp_path, evaluated, field, value):
    data = copy.deepcopy(evaluated)
    record = data["records"][10]
    assert record[field] != value
    record[field] = value
    if field == "length":  # the action log must still be as long as the episode
        record["actions"] = record["actions"][:value]
    report = verify_results(write(tmp_path, data))
    assert not report.ok and len(report.mismatches) >= 1
    expected = "not over after its 3 logged actions" if field == "length" else f": {field} is"
    assert any(expected in m for m in report.mismatches), report.mismatches


def test_verify_replays_float_actions_exactly(tmp_path):
    task = "HRC/WarehouseCollect-v0"
    env = gym.make(task)
    card = load_card(task)
    records = evaluate(RandomPolicy(env.action_space), card, policy_id="random")
    assert records[0]["action_dtype"] == "float32"
    data = results_file(records, method="Random", task=task, budget="none", train_seeds=[])
    report = verify_results(write(tmp_path, data))
    assert report.ok, report.summary()
    assert report.steps == sum(r["length"] for r in records)
    with pytest.raises(ValueError, match="only a verified file"):
        data["records"][0]["reward_total"] = 1.0
        data["records"][0]["total_success"] = 99
        write_stamp(verify_results(write(tmp_path, data, "b.json")))


def test_a_spot_check_replays_one_episode_per_run_person_and_seed_and_gets_no_stamp(tmp_path, evaluated):
    path = write(tmp_path, copy.deepcopy(evaluated))
    results = validate(path)
    card = load_card(results.task)
    only = spot_check(results)
    groups = {(r["train_seed"], r["eval_seed"], r["human"], r.get(card.condition)) for r in results.records}
    assert len(only) == len(groups) < len(results.records)
    report = verify_results(results, only=only)
    assert report.ok and report.replayed == len(only)
    assert f"{len(only)} of {len(results.records)} episodes" in report.summary()
    with pytest.raises(ValueError, match="only a full replay gets a stamp"):
        write_stamp(report)
    data = copy.deepcopy(evaluated)  # an edit the spot check replays is caught
    data["records"][only[1]]["return"] = 123.0
    assert not verify_results(write(tmp_path, data, "b.json"), only=only).ok


def test_a_capped_spot_check_takes_each_run_and_condition_first_then_spreads(evaluated, tmp_path):
    results = validate(write(tmp_path, copy.deepcopy(evaluated)))
    card = load_card(results.task)
    every = spot_check(results)
    firsts = {}
    for i, r in enumerate(results.records):
        firsts.setdefault((r["train_seed"], r.get(card.condition)), i)
    assert len(firsts) < 5 < len(every)
    capped = spot_check(results, at_most=5)
    assert len(capped) == 5 and set(firsts.values()) <= set(capped) <= set(every)
    assert capped == sorted(capped) and capped == spot_check(results, at_most=5)
    assert spot_check(results, at_most=10**6) == every
    assert spot_check(results, at_most=1) == [0]
    with pytest.raises(ValueError, match="positive number"):
        spot_check(results, at_most=0)


def test_records_without_action_logs_validate_only_when_allowed(tmp_path, evaluated):
    data = copy.deepcopy(evaluated)
    for r in data["records"]:
        del r["actions"]
    path = write(tmp_path, data)
    refused(path, "no action log")
    assert validate(path, require_actions=False).meta["method"] == "Random test"
    report = verify_results(path)
    assert not report.ok and "NOT VERIFIED" in report.summary()


# -- validation refusals, one line each -----------------------------------------------------------------


def _edit(evaluated: dict[str, Any], fn: Any) -> dict[str, Any]:
    data = copy.deepcopy(evaluated)
    fn(data)
    return data


def _all_records(key: str, value: Any) -> Any:
    def fn(data: dict[str, Any]) -> None:
        for r in data["records"]:
            r[key] = value

    return fn


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d.update(schema="hrc-bench/results/0"), "not a hrc-bench results file"),
        (_all_records("protocol_revision", 0), "protocol revision 0"),
        (lambda d: d["records"][0].update(eval_seed=7), "eval_seed 7"),
        (lambda d: d["records"][0].update(human="oracle"), "human 'oracle'"),
        (lambda d: d["records"].pop(), f"lacks 1 of the protocol's {LETTER_EPISODES} episodes"),
        (lambda d: d["records"].append(copy.deepcopy(d["records"][0])), "repeats records"),
        (lambda d: d["records"][1].update(episode=0), "repeats records"),
        (lambda d: d["meta"]["packages"].update({"hrc-bench": "9.0.0"}), "made with hrc-bench 9.0.0"),
        (lambda d: d["meta"]["packages"].pop("gymnasium"), "gymnasium .not recorded."),
        (lambda d: d["records"][0].update(actions=[0, 1]), "expected a list of"),
        (lambda d: d["records"][0].update(actions="rm -rf /"), "expected a list of"),
        (lambda d: d["records"][0].update(action_dtype="object"), "action_dtype"),
        (lambda d: d["records"][0].update({"return": "7"}), "expected a finite number"),
        (lambda d: d.update(records="x"), "'records' is a string"),
        (lambda d: d["meta"].update(method=["a"]), "meta\\['method'\\]"),
        (lambda d: d["records"][0].update(env_kwargs={"human": {"x": 1}}), "env_kwargs"),
    ],
)
def test_validation_refuses_with_one_line(tmp_path, evaluated, edit, match):
    refused(write(tmp_path, _edit(evaluated, edit)), match)


def test_too_few_train_seeds_at_full_budget(tmp_path, evaluated):
    def one_seed(d: dict[str, Any]) -> None:
        d["meta"].update(budget="full", train_seeds=[0])
        for r in d["records"]:
            r["train_seed"] = 0

    refused(write(tmp_path, _edit(evaluated, one_seed)), "1 train seed.s. at budget 'full'; at least 3")


def test_too_few_train_seeds_at_sitting_budget(tmp_path, evaluated):
    def three_seeds(d: dict[str, Any]) -> None:  # every protocol episode, once per train seed
        d["meta"].update(budget="sitting", train_seeds=[0, 1, 2])
        d["records"] = [dict(r, train_seed=seed) for seed in (0, 1, 2) for r in d["records"]]

    refused(write(tmp_path, _edit(evaluated, three_seeds)), "3 train seed.s. at budget 'sitting'; at least 5")


def test_submit_page_states_each_tiers_seed_minimum():
    """docs/submit.md names the minimum `submit` enforces at every tier, so a user learns it first."""
    from hrc_bench.results.submissions import MIN_TRAIN_SEEDS

    text = " ".join((Path(__file__).resolve().parent.parent / "docs" / "submit.md").read_text().split())
    assert set(MIN_TRAIN_SEEDS) == {"sitting", "full", "smoke"}, "name a new tier's minimum in docs/submit.md"
    for tier, fewest in MIN_TRAIN_SEEDS.items():
        assert f"{fewest} at `{tier}`" in text or f"{fewest} train seeds at the `{tier}`" in text, tier


def test_a_file_without_meta_says_so(tmp_path, evaluated):
    refused(
        write(tmp_path, _edit(evaluated, lambda d: d.pop("meta"))), "it has no 'meta'; expected an object"
    )


def test_a_task_version_that_is_not_current(tmp_path, evaluated):
    gym.register(id="HRC/LetterAssembly-v1", entry_point="hrc_bench.letter_assembly.env:LetterAssemblyEnv")
    try:
        refused(write(tmp_path, evaluated), "not the current version .v1.")
    finally:
        del gym.registry["HRC/LetterAssembly-v1"]
    assert validate(write(tmp_path, evaluated))


# -- hostile submissions ----------------------------------------------------------------------------------


def test_oversized_file_refused_before_parsing(tmp_path, evaluated, monkeypatch):
    path = write(tmp_path, evaluated)
    monkeypatch.setattr(submissions, "MAX_BYTES", 1000)
    refused(path, "at most 1,000")


def test_deeply_nested_json_refused(tmp_path, evaluated):
    deep = tmp_path / "deep.json"
    deep.write_text('{"schema": "hrc-bench/results/1", "training": ' + "[" * 100_000 + "]" * 100_000 + "}")
    refused(deep, "nested too deeply|levels deep")
    data = copy.deepcopy(evaluated)
    nested: Any = 1
    for _ in range(20):
        nested = {"a": nested}
    data["training"] = nested
    refused(write(tmp_path, data), "nested 1[0-9]\\+ levels deep")


@pytest.mark.parametrize(
    "text",
    ["not json {", "\ufeff{}", "[1, 2]", '{"schema": "hrc-bench/results/1"}', "NaN"],
)
def test_garbage_refused(tmp_path, text):
    path = tmp_path / "g.json"
    path.write_text(text)
    with pytest.raises(ResultsError):
        validate(path)


def test_binary_and_pickle_refused_as_data(tmp_path):
    import pickle

    path = tmp_path / "p.json"
    path.write_bytes(pickle.dumps({"schema": "hrc-bench/results/1"}))
    refused(path, "not UTF-8|not valid JSON")
    other = tmp_path / "results.pkl"
    other.write_bytes(b"{}")
    refused(other, "a .json file")


def test_hostile_method_name_is_shown_inert(tmp_path, evaluated):
    subs = tmp_path / "lb" / "submissions"
    path = submit(
        write(tmp_path, evaluated), name=HOSTILE, authors=HOSTILE[:60], url="https://e.org", out_dir=subs
    )
    assert path.parent == subs and path.name.startswith("script_alert_1_script_img_src_x_onerror")
    build_leaderboard(subs, tmp_path / "lb")
    md = (tmp_path / "lb" / "letter_assembly.md").read_text()
    assert "<script>" not in md and "<img" not in md and not re.search(r"(?<!\\)\]\(javascript", md)
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in md
    page = (tmp_path / "lb" / "index.html").read_text()
    assert "<script>alert" not in page and "<img src=x" not in page and page.count("<script") == 1
    assert not re.search(r"<[a-z]+\s[^>]*\bonerror\s*=", page)
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    csv_text = (tmp_path / "lb" / "letter_assembly.csv").read_text()
    assert "\n" + HOSTILE[:8] in csv_text  # a text cell; the CSV guard only prefixes formula starts


def test_hostile_file_written_by_hand_is_shown_inert(tmp_path, evaluated):
    """A pull request can add any JSON, bypassing ``submit``: the tables still show it as text."""
    subs = tmp_path / "lb" / "submissions"
    data = copy.deepcopy(evaluated)
    data["meta"]["method"] = '=HYPERLINK("x")' + HOSTILE[:60]  # as long as a name may be
    data["submission"] = {"name": HOSTILE, "authors": [HOSTILE], "url": "javascript:alert(1)"}
    write(subs, data, "by_hand.json")
    build_leaderboard(subs, tmp_path / "lb")
    md = (tmp_path / "lb" / "letter_assembly.md").read_text()
    assert "<script>" not in md and "<img" not in md and not re.search(r"(?<!\\)\]\(javascript", md)
    page = (tmp_path / "lb" / "index.html").read_text()
    assert "<script>alert" not in page and "<img src=x" not in page and page.count("<script") == 1
    assert "javascript:alert" not in page.replace("&quot;", "")[: page.find("<body")]  # no link to it
    assert 'href="javascript' not in page
    csv_text = (tmp_path / "lb" / "letter_assembly.csv").read_text()
    assert "\n'=HYPERLINK" in csv_text or "\n\"'=HYPERLINK" in csv_text


@pytest.mark.parametrize("name", ["../../etc/passwd", "a/b\\c", "CON", "x" * 500, " spaced name "])
def test_submission_file_names_are_safe(name):
    s = safe_name(name)
    assert s and len(s) <= 48 and all(c.isalnum() or c == "_" for c in s) and s == s.lower()


@pytest.mark.parametrize("name", ["", "   ", "%%%"])
def test_names_without_letters_refused(tmp_path, evaluated, name):
    with pytest.raises(ResultsError):
        submit(write(tmp_path, evaluated), name=name, authors="a", url="https://e.org", out_dir=tmp_path)


@pytest.mark.parametrize(
    "url", ["javascript:alert(1)", "data:text/html,x", "ftp://e.org", 'https://e.org/"><x', "e.org"]
)
def test_submit_refuses_unsafe_urls(tmp_path, evaluated, url):
    with pytest.raises(ResultsError, match="--url must be an http"):
        submit(write(tmp_path, evaluated), name="m", authors="a", url=url, out_dir=tmp_path)


def test_leaderboard_refuses_unsafe_file_names(tmp_path, evaluated):
    subs = tmp_path / "submissions"
    subs.mkdir()
    write(subs, evaluated, "Bad Name<x>.json")
    with pytest.raises(ResultsError, match="lowercase letters, digits and underscores"):
        build_leaderboard(subs, tmp_path)


def test_submit_does_not_overwrite(tmp_path, evaluated):
    results = write(tmp_path, evaluated)
    submit(results, name="m", authors="a", url="https://e.org", out_dir=tmp_path / "s")
    with pytest.raises(ResultsError, match="--overwrite"):
        submit(results, name="m", authors="a", url="https://e.org", out_dir=tmp_path / "s")


def test_evaluate_cli_several_seeds_of_a_module_policy(tmp_path):
    out = tmp_path / "r.json"
    code = main(
        ["evaluate", "--task", TASK, "--policy", "tests.test_submissions:first_action",
         "tests.test_submissions:first_action", "--train-seeds", "0-1", "--method", "first", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    data = json.loads(out.read_text())
    assert data["meta"]["train_seeds"] == [0, 1] and {r["train_seed"] for r in data["records"]} == {0, 1}
    assert verify_results(out).ok
    assert main(["evaluate", "--task", TASK, "--policy", "a:b", "c:d", "--out", str(out)]) == 2


def first_action(obs: Any) -> int:
    """A module:callable policy for the CLI test: always the first action."""
    return 0


def test_package_is_what_results_record():
    assert json.loads(json.dumps(hrc_bench.__version__)) == hrc_bench.__version__
    assert np.isfinite(submissions.MAX_BYTES)


CI_REPLAYS = 6
CI_STEPS = 12_000
"""Env steps a file's spot check may replay in all (StationAssist's episodes run to 5,400 steps); the first is always replayed."""
PUBLISHED = sorted((Path(__file__).resolve().parent.parent / "leaderboards" / "submissions").glob("*.json"))


@pytest.mark.parametrize("path", PUBLISHED, ids=[p.stem for p in PUBLISHED])
def test_every_published_row_validates_and_replays(path):
    """What CI runs on submissions: `hrc-bench validate`, then `verify` against the file's stamp.

    CI replays a spot check of CI_REPLAYS episodes of each file (the first of each run and
    condition first), as many of them, in file order, as fit in CI_STEPS env steps, which keeps its
    time in bounds; the stamp it checks is a full replay.
    """
    results = validate(path)
    only, steps = [], 0
    for i in spot_check(results, at_most=CI_REPLAYS):
        steps += results.records[i]["length"]
        if only and steps > CI_STEPS:
            break
        only.append(i)
    report = verify_results(results, only=only)
    assert report.ok, report.summary()
    assert is_verified(path), f"{path.name}: its stamp in leaderboards/verified/ is missing or stale"


def test_a_tier_that_evaluates_fewer_eval_seeds_is_held_to_its_own_plan(tmp_path):
    """StationAssist's smoke evaluates its first eval seed only: a file cut to that seed validates as
    smoke and is refused, in one line naming the missing seed, as the full budget it was trained at."""
    published = (
        Path(__file__).resolve().parents[1] / "leaderboards/submissions/cnn_d1_station_assist_small_full.json"
    )
    data = json.loads(published.read_text())
    first, second = load_card("HRC/StationAssistSmall-v0").eval_seeds[:2]
    data["records"] = [r for r in data["records"] if r["eval_seed"] == first]
    path = tmp_path / "cut.json"
    atomic_write_json(path, data)
    with pytest.raises(ResultsError, match=f"has no episodes on eval_seed {second} with human") as refused:
        validate(path)
    assert "\n" not in str(refused.value)
    data["meta"]["budget"] = "smoke"
    atomic_write_json(path, data)
    n = 5 * len(load_card("HRC/StationAssistSmall-v0").test_humans)  # 5 train seeds x every test assembler
    assert len(validate(path).records) == len(data["records"]) == n
