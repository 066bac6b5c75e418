"""The study's CNN: its architecture, that it learns at the smoke budget, resuming, the baseline script."""

from __future__ import annotations

import json
import re
import socket
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import hrc_bench  # noqa: F401
from hrc_bench.cards import load_card
from hrc_bench.station_assist import datasets as sd
from hrc_bench.station_assist import driver
from hrc_bench.station_assist.cnn import (
    CNNConfig,
    CNNPolicy,
    StationCNN,
    accuracy,
    load_model,
    save_model,
    train,
)

SMALL = "HRC/StationAssistSmall-v0"
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_architecture_matches_the_study():
    model = StationCNN(300, 800, 5)
    assert model.n_flat == 4160  # the study's flatten: 13 x 5 x 64
    convs = [m for m in model.features if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [16, 32, 32, 64, 64, 64]
    assert all(c.kernel_size == (3, 3) and c.stride == (1, 1) for c in convs)
    dense = [m for m in model.head if isinstance(m, torch.nn.Linear)]
    assert [(d.in_features, d.out_features) for d in dense] == [(4160, 512), (512, 256), (256, 5)]
    assert StationCNN(48, 128, 5).n_flat == 128  # the small configuration: 2 x 1 x 64


def test_normalisation_is_per_image_and_channel():
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (3, 12, 20, 3)).astype(np.uint8)
    images[1] //= 4  # a darker image normalises to the same statistics
    x = StationCNN.normalize(torch.from_numpy(images))
    assert x.shape == (3, 3, 12, 20)
    assert torch.allclose(x.mean(dim=(2, 3)), torch.zeros(3, 3), atol=1e-5)
    assert torch.allclose(x.std(dim=(2, 3), unbiased=False), torch.ones(3, 3), atol=1e-4)


def _toy(n=120, seed=0):
    """Images whose class is the colour of a square: learnable in a few epochs."""
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 3, n)
    images = rng.integers(0, 30, (n, 24, 32, 3)).astype(np.uint8)
    for i, y in enumerate(labels):
        images[i, 6:18, 8:24, y] = 250
    return images, labels


def test_resumed_training_is_identical(tmp_path):
    images, labels = _toy()
    config = CNNConfig(epochs=4, validate_every=1, batch_size=50)
    straight, h1 = train(images, labels, images, labels, 3, config)

    class Killed(Exception):
        pass

    def kill_after_two(epoch, epochs, stats):
        if epoch == 2:
            raise Killed

    ckpt = tmp_path / "checkpoint.pt"
    with pytest.raises(Killed):
        train(images, labels, images, labels, 3, config, checkpoint=ckpt, progress=kill_after_two)
    resumed, h2 = train(images, labels, images, labels, 3, config, checkpoint=ckpt)
    assert h2["iteration"] == h1["iteration"] and h2["best_val"] == h1["best_val"]
    for (k, a), b in zip(straight.state_dict().items(), resumed.state_dict().values(), strict=True):
        assert torch.equal(a, b), k


def test_keeps_the_best_validation_parameters(tmp_path):
    images, labels = _toy()
    model, history = train(
        images, labels, images, labels, 3, CNNConfig(epochs=6, validate_every=2, batch_size=40)
    )
    assert accuracy(model, images, labels) == history["best_val"] > 0.9
    save_model(model, tmp_path / "model.pt")
    again = load_model(tmp_path / "model.pt")
    assert accuracy(again, images, labels) == history["best_val"]


def test_loss_weights_shift_the_decision_toward_the_weighted_images():
    """The same image labelled 1 twice and 0 once: unweighted the CNN says 1 (p about 2/3); with
    the 0 weighted 5 it says 0 (p about 5/7), the weighted mean's optimum."""
    images, _ = _toy(n=3)
    images[:] = images[0]
    labels = np.array([1, 1, 0])
    config = CNNConfig(epochs=60, validate_every=10**6, batch_size=3)  # validated once, after the last epoch
    plain, _ = train(images, labels, images[:1], np.array([1]), 2, config)
    weighted, history = train(
        images, labels, images[:1], np.array([0]), 2, config, weights=np.array([1.0, 1.0, 5.0])
    )
    with torch.no_grad():
        p_plain = torch.softmax(plain(torch.from_numpy(images[:1])), 1)[0, 0].item()
        p_weighted = torch.softmax(weighted(torch.from_numpy(images[:1])), 1)[0, 0].item()
    assert p_plain == pytest.approx(1 / 3, abs=0.08) and p_weighted == pytest.approx(5 / 7, abs=0.08)
    epochs = history["history"]
    assert [e["epoch"] for e in epochs] == list(range(1, 61))
    assert (
        0
        <= history["best_wall_time_s"]
        <= epochs[-1]["wall_time_s"]
        == pytest.approx(history["wall_time_s"], abs=1e-3)
    )


@pytest.mark.parametrize("weights", [np.ones(2), np.array([1.0, 0.0, 1.0]), np.array([1.0, np.nan, 1.0])])
def test_bad_loss_weights_clear_error(weights):
    images, labels = _toy(n=3)
    with pytest.raises(ValueError, match="weights must be 3 positive finite numbers, one per training image"):
        train(images, labels, images, labels, 3, CNNConfig(epochs=1), weights=weights)


def test_pooling_before_relu_is_the_studys_conv_relu_pool():
    """The blocks pool before the ReLU (cheaper); the values and the gradients are those of conv, ReLU, pool."""
    torch.manual_seed(0)
    model = StationCNN(48, 128, 5)
    layers = list(model.features)
    study = torch.nn.Sequential(
        *[m for i in range(0, len(layers), 3) for m in (layers[i], layers[i + 2], layers[i + 1])]
    )
    assert [type(m) for m in study[:3]] == [torch.nn.Conv2d, torch.nn.ReLU, torch.nn.MaxPool2d]
    # flat regions, like the rendered table, make ties in the pooling windows
    images = torch.zeros(4, 48, 128, 3, dtype=torch.uint8)
    images[:, 10:30, 20:90] = torch.randint(0, 255, (4, 1, 1, 3), dtype=torch.uint8)
    images[2:] = torch.randint(0, 255, (2, 48, 128, 3), dtype=torch.uint8)
    x = model.normalize(images)
    ours, theirs = model.features(x), study(x)
    assert torch.equal(ours, theirs)
    ours.square().sum().backward()
    ours_grads = [p.grad.clone() for p in model.features.parameters()]
    model.zero_grad()
    study(x).square().sum().backward()
    assert all(torch.equal(a, p.grad) for a, p in zip(ours_grads, model.features.parameters(), strict=True))


def test_the_policy_on_a_batch_acts_as_on_each_image():
    torch.manual_seed(1)
    model = StationCNN(48, 128, 5)
    with torch.no_grad():  # without its biases an untrained head's choice depends on the image
        for layer in model.head:
            if isinstance(layer, torch.nn.Linear):
                layer.bias.zero_()
    policy = CNNPolicy(model)
    env = gym.make(SMALL)
    images = np.stack([env.reset(seed=s)[0] for s in range(3)] + [env.step(1)[0] for _ in range(5)])
    noise = np.random.default_rng(0).integers(0, 256, (8, *images.shape[1:]), dtype=np.uint8)
    images = np.concatenate([images, noise])
    batch = policy.act_batch(images)
    assert batch.dtype == np.int64 and batch.shape == (16,)
    assert len(set(batch.tolist())) > 1  # different images, different actions: the order matters
    assert batch.tolist() == [int(policy(image)) for image in images]


def _script():
    sys.path.insert(0, str(ROOT / "baselines"))
    try:
        import cnn as script  # baselines/cnn.py
    finally:
        sys.path.pop(0)
    return script


def _run_script(args: list[str]) -> int:
    return _script().main(args)


def test_baseline_script_missing_dataset_names_the_build_command(capsys):
    assert _run_script(["--task", SMALL, "--train", "D1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "hrc-bench datasets build --task HRC/StationAssistSmall-v0" in err and err.count("\n") == 1


def test_baseline_script_rejects_overlapping_splits(capsys):
    assert _run_script(["--task", SMALL, "--train", "D1", "--val", "D1", "--no-progress"]) == 2
    assert "must be different demonstrations" in capsys.readouterr().err


def test_baseline_script_rejects_a_bad_thread_count(capsys):
    assert _run_script(["--task", SMALL, "--train", "D1", "--threads", "0", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--threads must be a positive number of torch CPU threads, got 0" in err and err.count("\n") == 1


@pytest.mark.expensive
def test_baseline_script_at_smoke_budget(tmp_path, capsys, monkeypatch):
    """The CI run: train on D1 at the smoke budget and evaluate in closed loop --train-only (the run
    folder, no results file); it learns: the loss falls well below what the label frequencies alone
    give, and validation beats always answering the commonest label. Then again without it: the seed
    reused, accuracy reported, results written."""
    from hrc_bench.results.schema import load_results
    from hrc_bench.results.submissions import validate

    sd.build(SMALL, ["D1", "D3", "D4"])  # the split the script uses by default (D2 is not read)
    monkeypatch.setenv("HRC_BENCH_RAY_NODE_ID", "node-2")
    out = tmp_path / "runs"
    base = out / "cnn" / "station_assist_small" / "d1" / "smoke"
    args = ["--task", SMALL, "--train", "D1", "--budget", "smoke", "--seeds", "0", "--out", str(out)]
    assert _run_script([*args, "--no-progress", "--train-only"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == (
        f"cnn d1: trained seed(s) 0 into {base}; no results file (--train-only): "
        "run again without it, with every seed, to write it"
    )
    assert not (out / "submissions").exists() and (base / "seed0" / "eval.json").exists()
    config = json.loads((base / "seed0" / "config.json").read_text())
    assert config["node"] == {"host": socket.gethostname(), "ray_node_id": "node-2"}
    assert config["budget_values"] == dict(load_card(SMALL).budget("smoke").values)
    trained = json.loads((base / "seed0" / "eval.json").read_text())
    d1, d3 = sd.load(SMALL, "D1"), sd.load(SMALL, "D3")
    prior = np.bincount(d1.labels, minlength=5) / len(d1.labels)
    entropy = -float(np.sum(prior[prior > 0] * np.log(prior[prior > 0])))  # the loss of guessing by frequency
    assert trained["history"][-1]["loss"] < 0.85 * entropy
    assert trained["history"][-1]["best_val"] >= float(np.mean(d3.labels == 0))
    env = gym.make(SMALL)
    obs, _ = env.reset(seed=0)
    assert env.action_space.contains(CNNPolicy(load_model(base / "seed0" / "model.pt"))(obs))
    assert _run_script([*args, "--no-progress"]) == 0
    printed, err = capsys.readouterr()
    assert f"cnn d1 seed 0: finished earlier, reusing its results ({base / 'seed0' / 'eval.json'})" in err
    card = load_card(SMALL)
    n = len(card.test_humans)
    assert (
        f"closed loop on {n} episodes" in printed
    )  # smoke evaluates the first eval seed (the card's eval_seeds)
    path = out / "submissions" / "cnn_d1_station_assist_small_smoke.json"
    results = load_results(path)
    validate(path)  # what the leaderboard asks of it: the smoke tier's eval seeds, every test assembler
    assert len(results.records) == n and {r["human"] for r in results.records} == set(card.test_humans)
    assert {r["eval_seed"] for r in results.records} == {load_card(SMALL).eval_seeds[0]}
    table = results.training["accuracy_table"]
    assert table["train"] == "D1" and table["validation"] == "D3" and 0 <= table["test_pct"] <= 100
    assert all("waiting_time" in r and "safety_violations" in r for r in results.records)
    assert (
        json.loads(path.read_text())["records"]
        == json.loads((base / "seed0" / "eval.json").read_text())["records"]
    )
    assert json.loads(path.read_text())["training"]["time"]["seeds"]["0"]["status"] == "reused"

    # A seed finished under an older protocol revision: its closed loop again, from its model.
    done = base / "seed0" / "eval.json"
    summary = json.loads(done.read_text())
    stale = [{**r, "protocol_revision": card.revision - 1} for r in summary["records"]]
    done.write_text(json.dumps({**summary, "records": stale}))
    assert _run_script([*args, "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert (
        f"cnn d1 seed 0: its final test re-run under protocol revision {card.revision} (was {card.revision - 1})"
        in err
    )
    again = json.loads(done.read_text())
    assert again["records"] == summary["records"]  # the same model and protocol: the same episodes
    assert again["history"] == summary["history"] and [r["to_revision"] for r in again["reevaluated"]] == [
        card.revision
    ]


def test_reference_policies_write_results(tmp_path, capsys):
    from hrc_bench.results.schema import load_results

    assert (
        _run_script(["--task", SMALL, "--reference", "oracle", "--out", str(tmp_path), "--no-progress"]) == 0
    )
    assert "oracle: success 100.0%" in capsys.readouterr().out
    results = load_results(tmp_path / "submissions" / "oracle_station_assist_small.json")
    n = len(load_card(SMALL).eval_seeds) * len(load_card(SMALL).test_humans)  # one episode each
    assert len(results.records) == n and all(r["safety_violations"] == 0 for r in results.records)
    assert _run_script(["--task", SMALL, "--reference", "psychic", "--no-progress"]) == 2
    assert "unknown reference policy 'psychic'; known: hold, random, oracle" in capsys.readouterr().err
    assert _run_script(["--task", SMALL, "--reference", "oracle", "--train-only", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--reference trains nothing" in err and "pass one of them" in err and err.count("\n") == 1


def test_baseline_weighs_hazard_stop_images_by_its_hyperparameter(hazard_series):
    from hrc_bench.training.hyperparams import load_hyperparams

    demo = hazard_series
    assert driver.hazard_weights([demo], 1.0) is None  # the study: the plain mean
    weights = driver.hazard_weights([demo, demo], 5.0)
    assert weights.shape == (120,) and sorted(set(weights.tolist())) == [1.0, 5.0]
    assert np.flatnonzero(weights == 5.0).tolist() == [9, 69]  # 4.5 s in each copy
    with pytest.raises(ValueError, match="hazard_weight must be a positive number"):
        driver.hazard_weights([demo], 0.0)
    assert load_hyperparams("cnn", SMALL)["hazard_weight"] > 1


def test_baseline_script_says_where_a_seed_resumes_and_keeps_the_points(tmp_path, capsys):
    """A checkpoint left by a killed seed: one line per resume, and the points of every attempt kept beside it."""
    ckpt = tmp_path / "checkpoint.pt"
    assert driver.resume_points("cnn d1 seed 0", ckpt, 3) == []  # a fresh start
    torch.save({"epoch": 1, "wall_time_s": 2.5}, ckpt)
    first = driver.resume_points("cnn d1 seed 0", ckpt, 3)
    torch.save({"epoch": 2, "wall_time_s": 4.0}, ckpt)  # killed again, one epoch later
    second = driver.resume_points("cnn d1 seed 0", ckpt, 3)
    assert capsys.readouterr().err.splitlines() == [
        f"cnn d1 seed 0: resumed from {ckpt} at epoch 1 of 3",
        f"cnn d1 seed 0: resumed from {ckpt} at epoch 2 of 3",
    ]
    assert first == [{"checkpoint": str(ckpt), "epoch": 1, "train_time_s": 2.5}]
    assert second == [*first, {"checkpoint": str(ckpt), "epoch": 2, "train_time_s": 4.0}]
    ckpt.unlink()
    assert driver.resume_points("cnn d1 seed 0", ckpt, 3) == []  # started over: the old points go
    assert not (tmp_path / driver.RESUMES).exists()


def test_sitting_budget_trains_on_the_sitting_demonstration():
    """--budget sitting: the sitting recording trains (with or without --train sitting), D3 and D4 as at
    full; smoke and full keep D1 by default."""
    cfg = sd.config(SMALL)
    sitting = {"train": [sd.SITTING], "validation": ["D3"], "test": ["D4"]}
    assert driver.training_split(cfg, "sitting", None, "D3", "D4") == sitting
    assert driver.training_split(cfg, "sitting", [sd.SITTING], "D3", "D4") == sitting
    assert driver.training_split(cfg, "sitting", [sd.SITTING2], "D3", "D4") == {
        **sitting,
        "train": [sd.SITTING2],
    }
    for budget in ("smoke", "full"):
        assert driver.training_split(cfg, budget, None, "D3", "D4")["train"] == ["D1"]
        assert driver.training_split(cfg, budget, ["D1", "D2"], "D3", "D4")["train"] == ["D1", "D2"]


@pytest.mark.parametrize(
    ("budget", "demos", "val", "match"),
    [
        (
            "sitting",
            ["D1"],
            "D3",
            "--budget sitting trains on one sitting demonstration (sitting or sitting2), got --train D1; drop",
        ),
        (
            "full",
            ["sitting"],
            "D3",
            "the sitting budget's training sets, got one at --budget full; train on it",
        ),
        (
            "full",
            ["D1", "sitting2"],
            "D3",
            "the sitting budget's training sets, got one at --budget full; train on it",
        ),
        (
            "sitting",
            ["sitting", "sitting2"],
            "D3",
            "trains on one sitting demonstration (sitting or sitting2)",
        ),
        ("smoke", ["D1"], "sitting", "the sitting demonstrations train only; validate and test on D1..D4"),
        ("smoke", ["D1"], "sitting2", "the sitting demonstrations train only; validate and test on D1..D4"),
        (
            "sitting",
            ["sitting2"],
            "D1",
            "the sitting demonstration's first 3 vehicles are D1's: validate and test",
        ),
        ("sitting", None, "D1", "the sitting demonstration's first 3 vehicles are D1's: validate and test"),
    ],
)
def test_sitting_budget_bad_split_one_line_error(budget, demos, val, match, capsys):
    from hrc_bench.training.arguments import UsageError

    with pytest.raises(UsageError, match=re.escape(match)):
        driver.training_split(sd.config(SMALL), budget, demos, val, "D4")
    args = ["--task", SMALL, "--budget", budget, "--val", val, "--no-progress"]
    assert _run_script([*args, *(["--train", *demos] if demos else [])]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1


def test_sitting_budget_missing_recording_names_the_build_command(capsys):
    assert _run_script(["--task", SMALL, "--budget", "sitting", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "hrc-bench datasets build --task HRC/StationAssistSmall-v0 --tier sitting" in err
    assert "demonstration sitting" in err and err.count("\n") == 1


def test_sitting_results_say_which_demonstration_trained(tmp_path, monkeypatch, capsys):
    """The driver end to end at --budget sitting, training and closed loop stubbed: the results file names
    the sitting recording, its demonstrator, images and duration; D1's wording is unchanged."""
    cnn = _script()
    sitting = sd.record(SMALL, sd.SITTING, rounds=1)
    sitting.meta["rounds"] = 8  # stands for the card's 8 vehicles
    d3, d4 = (sd.record(SMALL, n, rounds=1) for n in ("D3", "D4"))
    monkeypatch.setattr(sd, "load", lambda task, name: {sd.SITTING: sitting, "D3": d3, "D4": d4}[name])
    trained = []

    def stub(task, card, seed, budget, hp, split, demos, run_dir, tag, progress, weights=None):
        trained.append((budget, split, len(weights) if weights is not None else None, run_dir))
        record = {"success": 1.0, "waiting_time": 0.0, "safety_violations": 0}
        accuracy = {k: 1.0 for k in ("validation", "validation_truth", "test", "test_truth")}
        return {"records": [record], "accuracy": accuracy, "train_wall_time_s": 1.0, "best_iteration": 1}

    monkeypatch.setattr(driver, "train_seed", stub)
    out = tmp_path / "runs"
    assert (
        cnn.main(["--task", SMALL, "--budget", "sitting", "--seeds", "0", "--out", str(out), "--no-progress"])
        == 0
    )
    ((budget, split, n_weights, run_dir),) = trained
    assert budget == "sitting" and split == {"train": [sd.SITTING], "validation": ["D3"], "test": ["D4"]}
    assert n_weights in (None, len(sitting.times)) and run_dir.parts[-3:] == ("sitting", "sitting", "seed0")
    results = json.loads((out / "submissions" / "cnn_sitting_station_assist_small_sitting.json").read_text())
    training, n = results["training"], len(sitting.times)
    assert results["meta"]["method"] == "CNN (train sitting, validate D3)"
    assert (
        training["trained_with"]
        == f"the sitting demonstration (steady: 8 vehicles from D1's on, {n} images, {n / 2:g} s)"
    )
    assert training["demonstration"] == {
        "name": "sitting",
        "demonstrator": "steady",
        "vehicles": 8,
        "extends": "D1",
        "images": n,
        "duration_s": n / 2,
    }
    assert (
        training["accuracy_table"]["train"] == "sitting" and training["accuracy_table"]["train_images"] == n
    )
    assert driver.trained_with({"D3": d3, "D4": d4}, ["D3", "D4"]) == "demonstrations D3 (reachy), D4 (tall)"


def test_sitting2_results_name_both_people(tmp_path, monkeypatch):
    """--budget sitting --train sitting2, training and closed loop stubbed: its own results file, method
    and human time, and the recording's two people per vehicle in ``training.demonstration``."""
    cnn = _script()
    pair = sd.record(SMALL, sd.SITTING2, rounds=2)
    d3, d4 = (sd.record(SMALL, n, rounds=1) for n in ("D3", "D4"))
    monkeypatch.setattr(sd, "load", lambda task, name: {sd.SITTING2: pair, "D3": d3, "D4": d4}[name])

    def stub(task, card, seed, budget, hp, split, demos, run_dir, tag, progress, weights=None):
        assert split["train"] == [sd.SITTING2] and run_dir.parts[-3:] == ("sitting2", "sitting", "seed0")
        record = {"success": 1.0, "waiting_time": 0.0, "safety_violations": 0}
        accuracy = {k: 1.0 for k in ("validation", "validation_truth", "test", "test_truth")}
        return {"records": [record], "accuracy": accuracy, "train_wall_time_s": 1.0, "best_iteration": 1}

    monkeypatch.setattr(driver, "train_seed", stub)
    out = tmp_path / "runs"
    args = ["--task", SMALL, "--budget", "sitting", "--train", "sitting2", "--seeds", "0", "--out", str(out)]
    assert cnn.main([*args, "--no-progress"]) == 0
    results = json.loads((out / "submissions" / "cnn_sitting2_station_assist_small_sitting.json").read_text())
    training, n = results["training"], len(pair.times)
    assert results["meta"]["method"] == "CNN (train sitting2, validate D3)"
    assert training["human_minutes"] == load_card(SMALL).human_minutes_for("sitting", "cnn-sitting2") == 29.6
    assert training["trained_with"] == (
        "the sitting split between two people (steady's first 1 vehicles of the sitting, then "
        f"bumpers-first's 1 from their own seeds, {n} images, {n / 2:g} s of simulated time)"
    )
    demo = training["demonstration"]
    assert demo["demonstrators"] == ["steady", "bumpers-first"] and demo["seeds"] == [30100, 30500]
    assert (demo["name"], demo["demonstrator"], demo["images"]) == ("sitting2", "steady and bumpers-first", n)
