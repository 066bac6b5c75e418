"""Task cards: the shipped ones are valid and consistent; malformed ones fail with a clear line."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import gymnasium as gym
import pytest

import hrc_bench  # noqa: F401
from hrc_bench.cards import CardError, all_cards, cards_dir, load_card, load_card_file, parse_card
from hrc_bench.evaluation.anchors import measure_anchors


def card_data():
    return tomllib.loads((cards_dir() / "letter_assembly.toml").read_text())


def test_shipped_cards_register_and_make():
    for card in all_cards().values():
        env = gym.make(card.id)
        assert env.spec.max_episode_steps == card.max_episode_steps
        for v in card.variants:
            gym.make(v.id)


def test_letter_assembly_protocol_numbers():
    card = load_card("HRC/LetterAssembly-v0")
    assert card.budget("full")["episodes"] == 150 and card.budget("full")["demonstrations"] == 3
    assert card.primary_metric == "return" and card.primary_max == 7.0
    assert not set(card.train_seeds) & set(card.eval_seeds)
    assert card.version == 0 and card.reference["dqfd_converged_by_episode"] == 100


@pytest.mark.parametrize("task", ["HRC/LetterAssembly-v0", "HRC/WarehouseCollect-v0"])
def test_anchors_in_the_card_match_a_fresh_measurement(task):
    card = load_card(task)
    assert measure_anchors(card) == {k: card.normalization[k] for k in ("random", "expert")}


def test_warehouse_collect_protocol_numbers():
    card = load_card("HRC/WarehouseCollect-v0")
    full = card.budget("full")
    assert (
        full["steps"] == 35_000
        and full["stage_steps"] == 1000
        and full["help_stages"] * full["stage_steps"] == 5000
    )
    assert full["runs"] >= 10 and len(card.train_seeds) >= full["runs"]
    assert card.condition == "scene" and card.conditions == tuple(range(7)) and card.episodes_per_product == 3
    assert card.evaluation_humans() == ("none",) and card.primary_metric == "total_success"
    assert card.reference["setup_i_total_success"] == 6.7


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d.pop("task"), r"missing key 'task'"),
        (lambda d: d.update(schema=99), r"schema 99 is not supported"),
        (lambda d: d["task"].update(id="LetterAssembly"), r"id must look like 'HRC/Name-vN'"),
        (
            lambda d: d["protocol"].update(eval_seeds=[0, 1000]),
            r"eval_seeds must be disjoint from train_seeds",
        ),
        (lambda d: d["protocol"].update(train_seeds="0-4"), r"'train_seeds' must be list"),
        (lambda d: d["humans"].update(test=["oracle"], train=["oracle"]), r"held out from train"),
        (lambda d: d["protocol"]["budgets"].pop("smoke"), r"missing the 'smoke' tier"),
        (lambda d: d["protocol"]["budgets"]["full"].update(episodes=-3), r"non-negative integers"),
        (lambda d: d["task"].update(max_episode_steps="50"), r"'max_episode_steps' must be int"),
        (lambda d: d["task"].pop("expert"), r"missing key 'expert'"),
        (lambda d: d["task"].update(expert="ExpertPolicy"), r'expert must be "module:callable"'),
        (lambda d: d["humans"].update(profiles="hrc-bench.profiles"), r"profiles must be a module name"),
        (
            lambda d: d["protocol"]["budgets"]["smoke"].update(eval_seeds=9),
            r"smoke\]: eval_seeds = 9 is more than the protocol's 3 eval seeds",
        ),
        (lambda d: d["protocol"]["budgets"]["smoke"].update(eval_seeds=0), r"eval_seeds must be at least 1"),
        (
            lambda d: d["protocol"].update(reset_options=["ranges"]),
            r"reset_options must be a table of reset option = its value",
        ),
        (
            lambda d: d["protocol"].update(reset_options={"ranges": ["held_out"]}),
            r"reset_options must be a table of reset option = its value",
        ),
        (
            lambda d: d["protocol"].update(reset_options={"product": "X"}),
            r"reset_options must not set 'product', the condition the protocol varies",
        ),
        (
            lambda d: d.update(variants=[{"id": "HRC/Other-v0", "kwargs": {}, "revision": 0}]),
            r"\[\[variants\]\] #0: revision must be a positive integer, got 0",
        ),
        (
            lambda d: d.update(variants=[{"id": "HRC/Other-v0", "kwargs": {}, "revision": True}]),
            r"revision must be a positive integer, got True",
        ),
        (
            lambda d: d.update(
                variants=[{"id": "HRC/Other-v0", "kwargs": {}, "protocol": {"eval_seeds": [7]}}]
            ),
            r"\[variants.protocol\] may set only reset_options, got \['eval_seeds'\]",
        ),
        (
            lambda d: d.update(
                variants=[
                    {"id": "HRC/Other-v0", "kwargs": {}, "protocol": {"reset_options": {"product": "X"}}}
                ]
            ),
            r"reset_options must not set 'product'",
        ),
    ],
)
def test_malformed_card_clear_error(edit, match):
    data = card_data()
    edit(data)
    with pytest.raises(CardError, match=match):
        parse_card(data, "bad.toml")


def test_card_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("schema = [1,\n")
    with pytest.raises(CardError, match=r"bad.toml: not valid TOML"):
        load_card_file(bad)
    with pytest.raises(CardError, match=r"does not exist"):
        load_card_file(tmp_path / "none.toml")


def test_unknown_task_lists_known():
    with pytest.raises(CardError, match=r"unknown task 'HRC/Nope-v0'; known tasks: .*HRC/LetterAssembly-v0"):
        load_card("HRC/Nope-v0")
    assert load_card("HRC/LetterAssemblyAmbiguous-v0").id == "HRC/LetterAssembly-v0"


def test_a_variant_has_its_own_anchors_or_the_tasks(tmp_path):
    from dataclasses import replace

    from hrc_bench.evaluation.anchors import write_anchors
    from hrc_bench.evaluation.scoring import anchors

    teleop = load_card("HRC/TeleopAssist-v0")
    assert anchors(teleop, "HRC/TeleopAssist-v0") == (teleop.normalization["random"], 1.0)
    assert anchors(teleop, "HRC/TeleopAssistPickPlace-v0") == (0.0, 1.0)  # measured on pick-and-place
    station = load_card("HRC/StationAssist-v0")
    assert station.normalization_for("HRC/StationAssistSmall-v0") is station.normalization  # inherited
    # write_anchors writes a variant's into its own table, the task's stay
    path = tmp_path / "teleop.toml"
    path.write_text(Path(teleop.path).read_text())
    card = replace(teleop, path=str(path))
    write_anchors(card, {"random": 0.25, "expert": 0.75}, "HRC/TeleopAssistPickPlace-v0")
    again = load_card_file(path)
    assert again.normalization_for("HRC/TeleopAssistPickPlace-v0") == {"random": 0.25, "expert": 0.75}
    assert again.normalization == teleop.normalization
    with pytest.raises(CardError, match=r"no \[\[variants\]\] entry whose first line is id = 'HRC/Nope-v0'"):
        write_anchors(card, {"random": 0.0}, "HRC/Nope-v0")
    station_copy = tmp_path / "station.toml"
    station_copy.write_text(Path(station.path).read_text())
    with pytest.raises(CardError, match=r"no \[variants.normalization\] table for HRC/StationAssistSmall-v0"):
        write_anchors(replace(station, path=str(station_copy)), {"random": 0.0}, "HRC/StationAssistSmall-v0")


def test_every_cards_expert_is_what_builtin_expert_gives():
    """Dispatch by registration: ``builtin:expert`` is the card's ``[task] expert``, for every id."""
    from gymnasium.envs.registration import load_env_creator

    from hrc_bench.evaluation.policies import builtin_policy
    from hrc_bench.registration import load_callable

    ids = sorted(k for k in gym.registry if k.startswith("HRC/"))
    for env_id in ids:
        env = gym.make(env_id)
        expected = load_callable(load_card(env_id).expert)
        assert type(builtin_policy("expert", env)) is expected, env_id
        env.close()
    with pytest.raises(ValueError, match=r"builtin:expert needs an env made by gymnasium\.make"):
        builtin_policy("expert", load_env_creator(load_card(ids[0]).entry_point)())  # not made by gym.make


def test_the_datasets_command_goes_to_the_cards_entry_and_refuses_a_task_without_one(capsys):
    from hrc_bench.cli import main
    from hrc_bench.registration import load_callable

    with_data = {c.id for c in all_cards().values() if c.datasets}
    assert with_data == {"HRC/LetterAssembly-v0", "HRC/CobotPickPlace-v0", "HRC/StationAssist-v0"}
    assert all(callable(load_callable(c.datasets)) for c in all_cards().values() if c.datasets)
    assert main(["datasets", "build", "--task", "HRC/WarehouseCollect-v0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "HRC/WarehouseCollect-v0 has no demonstration datasets" in err and "HRC/CobotPickPlace-v0" in err


def test_a_tier_may_evaluate_fewer_seeds_and_episodes_than_the_protocol():
    """StationAssist's smoke evaluates its first eval seed; CobotPickPlace's 2 episodes per condition;
    every other tier the card's whole protocol."""
    station, cobot = load_card("HRC/StationAssist-v0"), load_card("HRC/CobotPickPlace-v0")
    assert station.evaluated_at("smoke").eval_seeds == station.eval_seeds[:1] and len(station.eval_seeds) == 3
    assert cobot.evaluated_at("smoke").episodes_per_product == 2 < cobot.episodes_per_product
    for card in (station, cobot):
        for budget in ("sitting", "full", "none"):
            assert card.evaluated_at(budget) == card


def test_a_variant_is_evaluated_under_its_own_revision_and_reset_options():
    """TeleopAssist's revision 2 changed reach's test only: pick-and-place keeps revision 1, no options."""
    reach, pick = load_card("HRC/TeleopAssist-v0"), load_card("HRC/TeleopAssistPickPlace-v0")
    assert reach.revision == 2 and reach.episode_options(None) == {"ball": "raised"}
    assert pick.revision == 1 and pick.reset_options == {} and pick.episode_options(None) is None
    assert pick.id == reach.id and pick.path == reach.path  # the same card, as the variant is evaluated
    assert reach.for_id("HRC/TeleopAssistPickPlace-v0") == pick and reach.for_id(reach.id) is reach
    from hrc_bench.evaluation.policies import builtin_policy
    from hrc_bench.evaluation.protocol import evaluate
    from hrc_bench.teleop_assist.driver import env_id_for

    card, env_id, _ = env_id_for("HRC/TeleopAssist-v0", "pick_and_place")  # the script's --mode
    assert (
        env_id == "HRC/TeleopAssistPickPlace-v0" and card.revision == 1 and card.episode_options(None) is None
    )
    # The main card evaluating the variant stamps the variant's revision and resets without options.
    one = dataclasses.replace(reach, episodes_per_product=1, eval_seeds=(1000,), test_humans=("lost-novice",))
    env = gym.make("HRC/TeleopAssistPickPlace-v0")
    records = evaluate(builtin_policy("random", env), one, policy_id="builtin:random", env_id=env.spec.id)
    assert [r["protocol_revision"] for r in records] == [1]
    data = card_data()
    data["variants"] = [{"id": "HRC/Other-v0", "kwargs": {}}]
    card = parse_card(data, "card.toml")
    assert card.variants[0].revision is None and card.variants[0].reset_options is None  # the card's
