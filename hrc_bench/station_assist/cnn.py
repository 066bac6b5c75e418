"""The study's CNN behaviour classifier (plain torch): camera image -> robot behaviour.

Per-image, per-channel normalisation (the study's eqs. 1-3), six blocks of 3x3 convolution
(16, 32, 32, 64, 64, 64 filters, stride 1, "same" padding, ReLU) each followed by 2x2
max-pooling (rounding up, as the study's 75 -> 38), flatten (4160 at 800 x 300), dense 512,
dense 256, and a linear layer to the K + 1 behaviour logits (softmax in the loss).
Training: cross-entropy on the logits (the study's sparse cross-entropy), Adam at 0.002,
exponential learning-rate decay 0.98 stepped once per epoch, batches of 100, validation every
``validate_every`` iterations (and at the end) keeping the best parameters, at most 100 epochs.
Optionally each image's loss has a weight (``train(weights=...)``: the batch loss is the
weighted mean); the study weighs every image alike.

:func:`train` checkpoints after every epoch (atomically) and resumes from its checkpoint.
"""

from __future__ import annotations

import io
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from hrc_bench.io import atomic_write_bytes

FILTERS = (16, 32, 32, 64, 64, 64)


@dataclass(frozen=True)
class CNNConfig:
    """Training settings (the study's values by default)."""

    lr: float = 0.002
    """Adam's initial learning rate."""
    lr_decay: float = 0.98
    """Exponential decay of the learning rate, per epoch."""
    batch_size: int = 100
    """Images per training, validation and test batch."""
    epochs: int = 100
    """Training epochs (the study's maximum)."""
    validate_every: int = 500
    """Validate on the whole validation set every this many iterations (batches; and after the last).

    The study's "every 500 iterations" counts images, 5 batches of 100 (see
    ``baselines/hyperparams/cnn.toml``); the task card's budgets set this."""
    seed: int = 0
    """Seeds the initial weights and the batch order."""


class StationCNN(nn.Module):
    """Image (N, H, W, 3) uint8 or (N, 3, H, W) float in [0, 255] -> (N, n_classes) logits."""

    def __init__(self, height: int, width: int, n_classes: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = 3
        for filters in FILTERS:
            # max-pooling before ReLU: the same values and gradients (ReLU is monotone), on a
            # quarter of the activations
            layers += [nn.Conv2d(channels, filters, 3, padding=1), nn.MaxPool2d(2, ceil_mode=True), nn.ReLU()]
            channels = filters
        self.features = nn.Sequential(*layers)
        with torch.no_grad():
            self.n_flat = int(self.features(torch.zeros(1, 3, height, width)).numel())
        self.head = nn.Sequential(
            nn.Flatten(),
            nn.Linear(self.n_flat, 512),
            nn.ReLU(),
            nn.Linear(512, 256),
            nn.ReLU(),
            nn.Linear(256, n_classes),
        )
        self.shape = (height, width, n_classes)

    @staticmethod
    def normalize(images: torch.Tensor) -> torch.Tensor:
        """(N, H, W, 3) uint8 -> (N, 3, H, W): each image's channels to zero mean, unit deviation."""
        x = images.permute(0, 3, 1, 2).float()
        mean = x.mean(dim=(2, 3), keepdim=True)
        std = x.std(dim=(2, 3), keepdim=True, unbiased=False).clamp_min(1e-3)
        return (x - mean) / std

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(self.normalize(images)))


def _tensor(images: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(images))


@torch.no_grad()
def predict(model: StationCNN, images: np.ndarray, batch_size: int = 100) -> np.ndarray:
    """The most probable behaviour of each image."""
    model.eval()
    out = [
        model(_tensor(images[i : i + batch_size])).argmax(1).numpy()
        for i in range(0, len(images), batch_size)
    ]
    return np.concatenate(out) if out else np.zeros(0, np.int64)


def accuracy(model: StationCNN, images: np.ndarray, labels: np.ndarray, batch_size: int = 100) -> float:
    return float(np.mean(predict(model, images, batch_size) == labels)) if len(labels) else 0.0


def _save(path: Path, state: dict[str, Any]) -> None:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def train(
    images: np.ndarray,
    labels: np.ndarray,
    val_images: np.ndarray,
    val_labels: np.ndarray,
    n_classes: int,
    config: CNNConfig,
    checkpoint: Path | None = None,
    progress: Callable[[int, int, dict[str, float]], None] | None = None,
    weights: np.ndarray | None = None,
) -> tuple[StationCNN, dict[str, Any]]:
    """Train the CNN; return the model with the best validation parameters and the training history.

    ``progress(epoch, epochs, stats)`` is called after every epoch. With ``checkpoint`` the
    state after every epoch is saved there and a later call resumes from it. ``weights`` (one
    positive number per training image) weighs each image's cross-entropy in its batch's mean;
    ``None`` is the plain mean. The history records, per epoch, the wall time so far, and
    ``best_wall_time_s`` is the training time until the kept (best validation) parameters.
    """
    if weights is not None:
        weights = np.asarray(weights, np.float32)
        if weights.shape != (len(images),) or not np.all(np.isfinite(weights)) or np.any(weights <= 0):
            raise ValueError(
                f"weights must be {len(images)} positive finite numbers, one per training image; got shape "
                f"{weights.shape}"
            )
    torch.manual_seed(config.seed)
    height, width = images.shape[1:3]
    model = StationCNN(height, width, n_classes)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    scheduler = torch.optim.lr_scheduler.ExponentialLR(optimizer, gamma=config.lr_decay)
    state: dict[str, Any] = {
        "epoch": 0,
        "iteration": 0,
        "best_val": -1.0,
        "best_iteration": 0,
        "best_wall_time_s": 0.0,
        "best_params": None,
        "history": [],
        "wall_time_s": 0.0,
        "config": asdict(config),
    }
    if checkpoint is not None and checkpoint.exists():
        saved = torch.load(checkpoint, weights_only=False)
        model.load_state_dict(saved.pop("model"))
        optimizer.load_state_dict(saved.pop("optimizer"))
        scheduler.load_state_dict(saved.pop("scheduler"))
        state.update(saved)
    x_val = val_images

    start = time.perf_counter()
    elapsed = state["wall_time_s"]

    def validate() -> None:
        acc = accuracy(model, x_val, val_labels, config.batch_size)
        if acc > state["best_val"]:
            state["best_val"], state["best_iteration"] = acc, state["iteration"]
            # Rounded as each epoch's wall_time_s is, so the time to the kept parameters is never
            # above the epoch's that kept them (rounding is monotone; one rounded, one not is not).
            state["best_wall_time_s"] = round(elapsed + time.perf_counter() - start, 3)
            state["best_params"] = {k: v.detach().clone() for k, v in model.state_dict().items()}

    x, y = _tensor(images), torch.from_numpy(np.asarray(labels, np.int64))
    w = None if weights is None else torch.from_numpy(weights)
    while state["epoch"] < config.epochs:
        model.train()
        order = np.random.default_rng([config.seed, state["epoch"]]).permutation(len(images))
        losses = []
        for i in range(0, len(order), config.batch_size):
            batch = torch.from_numpy(order[i : i + config.batch_size])
            optimizer.zero_grad()
            if w is None:
                loss = nn.functional.cross_entropy(model(x[batch]), y[batch])
            else:
                each = nn.functional.cross_entropy(model(x[batch]), y[batch], reduction="none")
                loss = (each * w[batch]).sum() / w[batch].sum()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
            state["iteration"] += 1
            if state["iteration"] % config.validate_every == 0:
                validate()
                model.train()
        scheduler.step()
        state["epoch"] += 1
        if state["epoch"] == config.epochs:
            validate()
        state["wall_time_s"] = elapsed + time.perf_counter() - start
        stats = {
            "epoch": state["epoch"],
            "loss": float(np.mean(losses)),
            "best_val": state["best_val"],
            "wall_time_s": round(state["wall_time_s"], 3),
        }
        state["history"].append(stats)
        if checkpoint is not None:
            _save(
                checkpoint,
                {
                    **state,
                    "model": model.state_dict(),
                    "optimizer": optimizer.state_dict(),
                    "scheduler": scheduler.state_dict(),
                },
            )
        if progress is not None:
            progress(state["epoch"], config.epochs, stats)
    if state["best_params"] is not None:
        model.load_state_dict(state["best_params"])
    model.eval()
    history = {k: v for k, v in state.items() if k != "best_params"}
    return model, history


def save_model(model: StationCNN, path: Path) -> None:
    height, width, n_classes = model.shape
    _save(path, {"shape": [height, width, n_classes], "model": model.state_dict()})


def load_model(path: str | Path) -> StationCNN:
    saved = torch.load(path, weights_only=False)
    model = StationCNN(*saved["shape"])
    model.load_state_dict(saved["model"])
    model.eval()
    return model


class CNNPolicy:
    """The trained CNN as the controller: the most probable behaviour for each camera image (10 Hz)."""

    privileged = False
    batched = True
    """``evaluate`` runs the episodes side by side and calls :meth:`act_batch` (one forward pass)."""

    def __init__(self, model: StationCNN) -> None:
        self.model = model.eval()

    def reset(self, seed: int) -> None:
        pass

    @torch.no_grad()
    def __call__(self, obs: np.ndarray) -> np.int64:
        return np.int64(self.model(_tensor(obs[None])).argmax(1).item())

    @torch.no_grad()
    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        """The most probable behaviour for each image of a batch (``(n, H, W, 3)`` uint8)."""
        return self.model(_tensor(observations)).argmax(1).numpy().astype(np.int64)


def model_policy(path: str | Path) -> CNNPolicy:
    """The policy of a saved CNN (``model.pt``): what ``hrc-bench evaluate --policy model.pt`` runs
    (the card's ``[task] model_policy``)."""
    if Path(path).suffix != ".pt":
        raise ValueError(
            f"{path}: a StationAssist CNN is a model.pt file, not {Path(path).suffix or 'no suffix'}"
        )
    return CNNPolicy(load_model(path))
