"""What every trained baseline shares: where checkpoints live, how they are written (model.pt and manifest.json,
atomically) and read, and the pixel-wise training loop of the fully convolutional networks.

Checkpoints: `$SHELFTOTE_MODELS/NAME/model.pt` (default `~/.cache/shelftote/models/NAME/`), a torch file holding
`{"method", "config", "state"}`; `manifest.json` beside it records the data (path and sha256), config, seed, wall
time, loss per epoch and the torch version and thread count."""

from __future__ import annotations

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


def default_checkpoint(name: str) -> Path:
    return models_root() / name / "model.pt"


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


def load_checkpoint(path: str | Path, train_hint: str) -> dict:
    """The checkpoint's dict; one clear line naming the path and the training command when there is none."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise InputError(path, f"no trained model; train one with `shelftote train {train_hint} --out {path.parent}`")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # a truncated or foreign file
        raise InputError(path, f"not a shelftote checkpoint ({type(e).__name__}: {e})") from None


def class_weights(Y, n_classes: int):
    """Inverse square root of each class's share of the labelled pixels (ignored = -100), mean 1."""
    import torch

    counts = torch.bincount(Y[Y >= 0].flatten(), minlength=n_classes).float()
    w = (counts.sum() / counts.clamp(min=1)).sqrt()
    return w / w.mean()


def fit_pixelwise(net, X_c, X_d, Y, *, epochs: int, batch: int, lr: float, seed: int, n_classes: int,
                  vflip: bool = False, log=print, label: str = "") -> list[float]:
    """Train `net(color, depth) -> logits at the input's resolution` with class-weighted cross entropy on the
    labelled pixels of Y (N x h x w int64, -100 = ignored), AdamW with a one-cycle schedule and random horizontal
    (and with `vflip`, vertical) flips of each batch. Deterministic for a seed (the caller seeds the network's
    initialisation). Returns the mean loss per epoch."""
    import torch

    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    steps = epochs * ((len(Y) + batch - 1) // batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=max(steps, 1))
    loss_fn = torch.nn.CrossEntropyLoss(weight=class_weights(Y, n_classes), ignore_index=-100)
    g = torch.Generator().manual_seed(seed)
    history = []
    t0 = time.perf_counter()
    for epoch in range(epochs):
        net.train()
        perm = torch.randperm(len(Y), generator=g)
        total, n = 0.0, 0
        for i in range(0, len(Y), batch):
            idx = perm[i:i + batch]
            c, d, y = X_c[idx], X_d[idx], Y[idx]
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
            total += loss.item() * len(idx)
            n += len(idx)
        history.append(total / max(n, 1))
        log(f"{label}epoch {epoch + 1}/{epochs}: loss {history[-1]:.4f} ({time.perf_counter() - t0:.0f} s)")
    return history
