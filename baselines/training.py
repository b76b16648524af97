"""What every trained baseline shares: where checkpoints live, how they are written (model.pt and manifest.json,
atomically) and read, and the pixel-wise training loop of the fully convolutional networks.

Checkpoints: `$SHELFTOTE_MODELS/NAME/model.pt` (default `~/.cache/shelftote/models/NAME/`), a torch file holding
`{"method", "config", "state"}`; `manifest.json` beside it records the data (path and sha256), config, seed, wall
time, loss per epoch and the torch version and thread count.

A method uses the user's own checkpoint where there is one, else the reference model shipped with the package
(`baselines/reference_models/NAME/`, trained here on generated data; `benchmarks/reference_models.py` makes
them and records their scores in their manifests). `SHELFTOTE_NO_REFERENCE_MODELS=1` turns the fallback off."""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path

from shelftote.atomic import atomic_file
from shelftote.errors import InputError
from shelftote.paths import cache_dir


def models_root() -> Path:
    env = os.environ.get("SHELFTOTE_MODELS")
    return Path(env) if env else cache_dir() / "models"


REFERENCE_MODELS = Path(__file__).with_name("reference_models")


def doctor_check() -> tuple[str, str, str]:
    """`shelftote doctor`'s row on model weights (entry-point group shelftote.checks): the reference models
    shipped, and the user's trained ones, which a method prefers."""
    shipped = sorted(p.parent for p in REFERENCE_MODELS.glob("*/model.pt")) if REFERENCE_MODELS.is_dir() else []
    mb = sum((p / "model.pt").stat().st_size for p in shipped) / 1e6
    root = models_root()
    mine = sorted(p.parent.name for p in root.glob("*/model.pt")) if root.is_dir() else []
    off = " (SHELFTOTE_NO_REFERENCE_MODELS: not used)" if os.environ.get("SHELFTOTE_NO_REFERENCE_MODELS") else ""
    return ("model weights", f"{len(shipped)} shipped",
            f"reference models {mb:.1f} MB in {REFERENCE_MODELS}{off}; yours in {root}: "
            + (", ".join(mine) if mine else "none trained yet")
            + " (a method loads yours first; `shelftote methods` names what each loads)")


def default_checkpoint(name: str) -> Path:
    """Where `shelftote train` writes NAME's checkpoint, and where a method looks first."""
    return models_root() / name / "model.pt"


def reference_checkpoint(name: str) -> Path | None:
    """The shipped reference model of NAME, where there is one (and the fallback is on)."""
    p = REFERENCE_MODELS / name / "model.pt"
    return p if p.is_file() and os.environ.get("SHELFTOTE_NO_REFERENCE_MODELS", "") in ("", "0") else None


def checkpoint_for(name: str) -> Path:
    """The checkpoint a method of NAME uses: the user's own, else the shipped reference model, else the user's
    path (absent: loading it says how to train one)."""
    own = default_checkpoint(name)
    return own if own.is_file() else (reference_checkpoint(name) or own)


def save_checkpoint(out: str | Path, method: str, config: dict, state, manifest: dict) -> dict:
    """Write `out/model.pt` then `out/manifest.json` (each to a temporary name, renamed when complete)."""
    import torch

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_file(out / "model.pt", "wb") as f:
        torch.save({"method": method, "config": config, "state": state}, f)
    manifest = {"method": method, "config": config, **manifest, "torch": torch.__version__,
                "threads": torch.get_num_threads()}
    with atomic_file(out / "manifest.json") as f:
        json.dump(manifest, f, indent=1)
    return manifest


def config_from(cls, recorded: dict, where: str | Path | None = None):
    """The configuration dataclass `cls` of a checkpoint's recorded fields, by one rule for every trained baseline:
    a field the checkpoint does not record (added since it was written) takes the value its `metadata["absent"]`
    names where there is one (the behaviour from before the field existed), else its default; a field `cls`
    has retired (its `RETIRED`: recorded by older checkpoints, no longer part of how a model is trained) is
    dropped; a recorded field this version does not know is an error naming `where`."""
    import dataclasses

    fields = {f.name: f for f in dataclasses.fields(cls)}
    if not isinstance(recorded, dict):
        raise InputError(where, f"its configuration is a {type(recorded).__name__}, not a mapping")
    recorded = {k: v for k, v in recorded.items() if k not in getattr(cls, "RETIRED", ())}
    unknown = sorted(set(recorded) - set(fields))
    if unknown:
        raise InputError(where, f"its configuration has fields this version does not know: {', '.join(unknown)} "
                                "(written by a newer shelftote?)")
    values = {k: f.metadata["absent"] for k, f in fields.items() if k not in recorded and "absent" in f.metadata}
    try:
        return cls(**{**values, **recorded})
    except (TypeError, ValueError) as e:
        raise InputError(where, f"its configuration does not fit {cls.__name__}: {e}") from None


def load_checkpoint(path: str | Path, train_hint: str) -> dict:
    """The checkpoint's dict; one clear line naming the path and the training command when there is none."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise InputError(path, f"no trained model; train one with `shelftote train {train_hint} --out {path.parent}`")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # a truncated or foreign file
        raise InputError(path, f"not a shelftote checkpoint ({type(e).__name__}: {e})") from None
    if not (isinstance(ck, dict) and isinstance(ck.get("config"), dict) and isinstance(ck.get("state"), dict)):
        raise InputError(path, "not a shelftote checkpoint (expected a mapping with a 'config' mapping and a "
                               "'state' of weights)")
    ck["state"] = cast_floats(ck["state"], torch.float32)  # reference models store float16
    return ck


@contextlib.contextmanager
def fitting(path: str | Path):
    """Building networks from a checkpoint's configuration and loading its weights: a configuration that lacks
    a key or has a wrong value, or weights of other shapes, become one line naming the checkpoint."""
    try:
        yield
    except InputError:
        raise
    except KeyError as e:
        raise InputError(path, f"its configuration lacks {e}") from None
    except (TypeError, ValueError, RuntimeError) as e:
        first = str(e).strip().splitlines()[0][:160] if str(e).strip() else type(e).__name__
        raise InputError(path, f"its configuration or weights do not fit the network ({first})") from None


def cast_floats(state, dtype):
    """`state` (a state dict, or dicts / lists of them) with its floating-point tensors cast to `dtype`."""
    import torch

    if isinstance(state, torch.Tensor):
        return state.to(dtype) if state.is_floating_point() else state
    if isinstance(state, dict):
        return type(state)((k, cast_floats(v, dtype)) for k, v in state.items())
    if isinstance(state, (list, tuple)):
        return type(state)(cast_floats(v, dtype) for v in state)
    return state


def class_weights(Y, n_classes: int):
    """Inverse square root of each class's share of the labelled pixels (ignored = -100), mean 1."""
    import torch

    counts = torch.bincount(Y[Y >= 0].flatten(), minlength=n_classes).float()
    w = (counts.sum() / counts.clamp(min=1)).sqrt()
    return w / w.mean()


def sampled_class_weights(dataset, n_classes: int, seed: int, max_items: int = 256):
    """`class_weights` of the labels of up to `max_items` items of `dataset` (items (color, depth, label)),
    chosen by seed: a large set need not be read whole to weight its classes."""
    import torch

    n = len(dataset)
    g = torch.Generator().manual_seed(seed)
    idx = torch.randperm(n, generator=g)[:max_items].sort().values.tolist() if n > max_items else range(n)
    return class_weights(torch.stack([dataset[i][2] for i in idx]), n_classes)


def fit_pixelwise_data(net, dataset, weights, *, epochs: int, batch: int, lr: float, seed: int,
                       vflip: bool = False, log=print, label: str = "", workers: int = 0,
                       sample_weights=None) -> list[float]:
    """Train `net(color, depth) -> logits at the input's resolution` with class-weighted cross entropy on the
    labelled pixels (label -100 = ignored) of `dataset`, a torch Dataset of (color, depth, label) tensors read
    through a DataLoader (`workers` processes; the batches do not depend on their number). AdamW with a one-cycle
    schedule and random horizontal (and with `vflip`, vertical) flips of each batch. Each epoch visits every item
    once in a random order, or, with `sample_weights` (one per item), draws len(dataset) items with replacement in
    proportion to them. Deterministic for a seed (the caller seeds the network's initialisation). Returns the
    mean loss per epoch."""
    import torch

    n = len(dataset)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    steps = epochs * ((n + batch - 1) // batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=max(steps, 1))
    loss_fn = torch.nn.CrossEntropyLoss(weight=weights, ignore_index=-100)
    g = torch.Generator().manual_seed(seed)  # the order of items and the flips, drawn here in the main loop
    sampler = _EpochOrder()
    loader = torch.utils.data.DataLoader(dataset, batch_size=batch, sampler=sampler, num_workers=workers,
                                         generator=torch.Generator().manual_seed(seed + 1),
                                         persistent_workers=workers > 0)
    history = []
    t0 = time.perf_counter()
    for epoch in range(epochs):
        if sample_weights is None:
            sampler.order = torch.randperm(n, generator=g).tolist()
        else:
            sampler.order = torch.multinomial(sample_weights, n, replacement=True, generator=g).tolist()
        net.train()
        total, count = 0.0, 0
        for c, d, y in loader:
            for axis in ((-1, -2) if vflip else (-1,)):
                if torch.rand(1, generator=g).item() < 0.5:
                    c, d, y = c.flip(axis), d.flip(axis), y.flip(axis)
            if not (y >= 0).any():
                continue
            opt.zero_grad()
            loss = loss_fn(net(c, d), y)
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(y)
            count += len(y)
        history.append(total / max(count, 1))
        log(f"{label}epoch {epoch + 1}/{epochs}: loss {history[-1]:.4f} ({time.perf_counter() - t0:.0f} s)")
    return history


class _EpochOrder:
    """A sampler whose order the training loop sets before each epoch, so that the draws for the order and for
    the flips come from one generator in one sequence, whatever the DataLoader prefetches."""

    def __init__(self):
        self.order: list[int] = []

    def __iter__(self):
        return iter(list(self.order))

    def __len__(self) -> int:
        return len(self.order)


CURVE_COLORS = ((78, 121, 167), (255, 87, 89), (89, 169, 79), (237, 201, 72), (242, 142, 43), (176, 122, 161))


def plot_learning_curves(path: Path, curves: dict[str, dict], series: list[tuple[str, str, str]], ylabel: str,
                         legend: dict) -> None:
    """Success rates per training step as a PNG: a colour per method of `curves` ({method: {key: values}}), a
    line style per `series` entry (key, label, matplotlib line style); `legend`: matplotlib legend options."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(6.4, 4))
    for k, (name, c) in enumerate(curves.items()):
        col = np.array(CURVE_COLORS[k % len(CURVE_COLORS)]) / 255
        for key, label, ls in series:
            ax.plot(c[key], color=col, lw=2, ls=ls, label=f"{name}: {label}")
    ax.set_ylim(0, 1)
    ax.set_xlabel("training step")
    ax.set_ylabel(ylabel)
    ax.grid(True, color="0.85")
    ax.legend(**legend)
    fig.tight_layout()
    with atomic_file(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)
