"""The hrc-bench command: each subcommand works, bad input is one line on stderr and exit 2."""

from __future__ import annotations

import json

import pytest

from hrc_bench.cards import load_card
from hrc_bench.cli import main
from hrc_bench.training.arguments import UsageError, parse_seeds

TASK = "HRC/LetterAssembly-v0"


# the protocol's episodes of one LetterAssembly policy: eval seeds x test humans x products x episodes
_card = load_card("HRC/LetterAssembly-v0")
LETTER_EPISODES = len(_card.eval_seeds) * len(_card.test_humans) * 3 * _card.episodes_per_product


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_parse_seeds():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0,2,5") == [0, 2, 5]
    for bad in ("4-0", "a", "1,1", "-1"):
        with pytest.raises(UsageError, match="--seeds"):
            parse_seeds(bad)


def test_list_and_describe(capsys):
    code, out, _ = run(capsys, "list")
    assert code == 0 and TASK in out and "HRC/LetterAssemblyAmbiguous-v0" in out
    code, out, _ = run(capsys, "describe", TASK)
    assert code == 0 and "Discrete(15)" in out and "mistake-0.1" in out
    code, out, _ = run(capsys, "describe", "HRC/TeleopAssistPickPlace-v0")  # a variant: its own anchors
    assert code == 0 and "normalization: random = 0, expert = 1" in out
    assert "{" not in out  # read as a person reads it, not as Python dict reprs
    assert "records may carry env kwargs: control = [human_agent, human_human, human, agent]" in out


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "dtw-score, score, compare, validate, submit, verify, leaderboard." in out


def test_help_for_every_command(capsys):
    for cmd in ("list", "describe", "evaluate", "train", "datasets", "anchors", "score", "leaderboard"):
        with pytest.raises(SystemExit) as e:
            main([cmd, "--help"])
        assert e.value.code == 0
        assert "usage: hrc-bench" in capsys.readouterr().out


def test_evaluate_score_and_leaderboard(tmp_path, capsys):
    subs = tmp_path / "subs"
    for name in ("expert", "random"):
        code, out, err = run(
            capsys,
            "evaluate",
            "--task",
            TASK,
            "--policy",
            f"builtin:{name}",
            "--out",
            str(subs / f"{name}.json"),
        )
        assert code == 0, err
    data = json.loads((subs / "expert.json").read_text())
    assert data["schema"] == "hrc-bench/results/1" and len(data["records"]) == LETTER_EPISODES
    code, out, err = run(capsys, "score", str(subs / "expert.json"), str(subs / "random.json"), "--by-human")
    assert code == 0 and "builtin:expert" in out and "mistake-0.2" in out, err
    code, out, err = run(
        capsys, "leaderboard", "build", "--submissions", str(subs), "--out", str(tmp_path / "lb")
    )
    assert code == 0, err
    table = (tmp_path / "lb" / "letter_assembly.md").read_text()
    assert "builtin:expert" in table and "builtin:random" in table


def test_evaluate_names_the_budget_and_warns_of_too_few_seeds(tmp_path, capsys):
    """The printed table's budget column is --budget's; fewer seeds than `submit` needs get a note."""
    argv = [
        "evaluate",
        "--task",
        TASK,
        "--policy",
        "builtin:expert",
        "--train-seed",
        "0",
        "--budget",
        "sitting",
    ]
    code, out, err = run(capsys, *argv, "--out", str(tmp_path / "one.json"))
    assert code == 0, err
    assert "note: 1 train seed(s) at budget 'sitting'; `hrc-bench submit` needs at least 5" in err
    header, _, row = out.strip().splitlines()[-3:]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[[c.strip() for c in header.strip("|").split("|")].index("budget")] == "sitting"
    code, out, err = run(capsys, "evaluate", "--task", TASK, "--policy", "builtin:random")
    assert code == 0 and "note:" not in err, err  # untrained: no seeds to count


def test_evaluate_importable_callable(tmp_path, capsys, monkeypatch):
    (tmp_path / "my_policy.py").write_text("def act(obs):\n    return int(obs[len(obs) - 1].argmax())\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    code, _, err = run(
        capsys,
        "evaluate",
        "--task",
        TASK,
        "--policy",
        "my_policy:act",
        "--method",
        "mine",
        "--out",
        str(tmp_path / "r.json"),
    )
    assert code == 0, err
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["meta"]["method"] == "mine" and len(data["records"]) == LETTER_EPISODES


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["describe", "HRC/Nope-v0"], "unknown task 'HRC/Nope-v0'"),
        (
            [
                "datasets",
                "build",
                "--task",
                "HRC/StationAssistSmall-v0",
                "--budget",
                "sitting",
                "--tier",
                "D1",
            ],
            "sitting demonstrations are --tier sitting or sitting2 (or all)",
        ),
        (["evaluate", "--task", TASK, "--policy", "builtin:smart"], "unknown built-in policy 'smart'"),
        (["evaluate", "--task", TASK, "--policy", "nothing.zip"], "no such model file"),
        (["evaluate", "--task", TASK, "--policy", "model.pt"], "has no .pt model format"),
        (["evaluate", "--task", "HRC/StationAssistSmall-v0", "--policy", "nothing.pt"], "no such model file"),
        (["evaluate", "--task", TASK, "--policy", "no_such_module:f"], "cannot import it"),
        (["evaluate", "--task", TASK, "--policy", "???"], "--policy must be"),
        (["train", "--algo", "dqfd", "--task", TASK, "--seeds", "x"], "--seeds must look like"),
        (
            ["train", "--algo", "dqfd", "--task", TASK, "--seeds", "0", "--no-progress"],
            "hrc-bench datasets build",
        ),
        (
            ["train", "--algo", "dqfd", "--task", "HRC/CobotPickPlace-v0"],
            "HRC/CobotPickPlace-v0 trains cql_sac, sac, bc (baselines/cql_sac.py); got --algo dqfd",
        ),
        (
            ["train", "--algo", "cnn", "--task", "HRC/StationAssistSmall-v0", "--human", "slow"],
            "trains on its recorded demonstrations; --human is not an option here",
        ),
        (
            ["train", "--algo", "sac", "--task", "HRC/TeleopAssist-v0"],
            "HRC/TeleopAssist-v0 trains tqc_her, tqc_her_plain",
        ),
        (
            ["train", "--algo", "dqfd", "--task", "HRC/WarehouseCollect-v0", "--no-progress"],
            "HRC/WarehouseCollect-v0 trains td3, td3_help",
        ),
        (["train", "--algo", "td3", "--task", TASK, "--no-progress"], f"{TASK} trains dqfd, dqn"),
        (["datasets", "verify", "--task", TASK], "hrc-bench datasets build --task"),
        (["datasets", "build", "--task", TASK, "--tier", "great"], "unknown dataset tier"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path, argv, message, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{not json", "not valid JSON"),
        ('{"schema": "other/1", "meta": {}, "records": []}', "not a hrc-bench results file"),
        ("[1, 2]", "x.json"),
    ],
)
def test_score_rejects_malformed_results(tmp_path, capsys, content, message):
    bad = tmp_path / "x.json"
    bad.write_text(content)
    code, _, err = run(capsys, "score", str(bad))
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    (tmp_path / "subs").mkdir()
    (tmp_path / "subs" / "x.json").write_text(content)
    code, _, err = run(
        capsys, "leaderboard", "build", "--submissions", str(tmp_path / "subs"), "--out", str(tmp_path / "lb")
    )
    assert code == 2 and message in err


def test_dtw_score_of_an_operator_against_the_guidance(capsys):
    with pytest.raises(SystemExit) as e:
        main(["dtw-score", "--help"])
    assert e.value.code == 0 and "usage: hrc-bench dtw-score" in capsys.readouterr().out
    code, out, _ = run(
        capsys, "dtw-score", "--task", "HRC/TeleopAssist-v0", "--human", "shaky-novice", "--seed", "3"
    )
    assert code == 0 and "operator shaky-novice (control=human) against builtin:expert" in out
    score = float(out.split("score ")[1].split(" / 100")[0])
    assert 0.0 <= score <= 100.0
    again = run(capsys, "dtw-score", "--human", "shaky-novice", "--seed", "3")[1]
    assert again == out  # one seed, one episode: the same score
    code, _, err = run(capsys, "dtw-score", "--task", TASK, "--human", "oracle", "--seed", "0")
    assert code == 2 and "no teleop partner" in err and err.count("\n") == 1
    code, _, err = run(capsys, "dtw-score", "--human", "sleepy", "--seed", "0")
    assert code == 2 and "unknown human profile 'sleepy'" in err and err.count("\n") == 1


def test_a_pt_policy_is_loaded_by_the_tasks_registered_loader(tmp_path):
    """StationAssist's card names the loader of its saved CNNs (``[task] model_policy``)."""
    import gymnasium as gym

    from hrc_bench.cli import load_policy
    from hrc_bench.station_assist.cnn import CNNPolicy, StationCNN, save_model

    save_model(StationCNN(48, 128, 5), tmp_path / "model.pt")
    env = gym.make("HRC/StationAssistSmall-v0")
    policy = load_policy(str(tmp_path / "model.pt"), env, None)
    assert isinstance(policy, CNNPolicy) and env.action_space.contains(policy(env.reset(seed=0)[0]))


def test_the_default_method_name_fits_a_results_file():
    """``evaluate`` names the method after the policy; a long model path keeps its last parts."""
    from hrc_bench.cli import _method_name

    assert _method_name("builtin:random") == "builtin:random"
    long = "/tmp/" + "a" * 50 + "/tqc_her/teleop_assist/sitting/seed0/model.zip"
    assert _method_name(long) == ".../tqc_her/teleop_assist/sitting/seed0/model.zip"
    assert len(_method_name("/" + "x" * 300 + ".zip")) == 80
    for spec in (long, "/" + "x" * 300 + ".zip", "a/" * 100 + "m.zip"):
        assert 1 <= len(_method_name(spec)) <= 80 and _method_name(spec).isprintable()
