"""`fcn-seg`: fully convolutional segmentation networks for the 39 APC objects + background (40 classes), in the
three variants of Table 2.1: color, color+depth (a second tower for depth, fused before decoding), depth only.

Trained from scratch on generated data: no pretrained weights can be downloaded here (the thesis fine-tuned
ImageNet VGG FCNs), so expect lower F-scores than its table for the same data. The network is small enough to
train on 2 CPU cores: inputs are downsampled 4x (160x120), four stride-2 stages (32-64-128-128 channels), a
decoder with skip connections and bilinear upsampling; predictions are upsampled back to full resolution.

Thresholds (the APC 2016 protocol compares a per-object confidence to a per-object threshold): per scene and
object, the mean of the object's probability over all views plus three standard deviations (the APC 2016
pipeline's rule), clipped to [0.05, 0.95]."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from shelftote.errors import InputError

from . import training
from .training import fit_pixelwise, load_checkpoint, save_checkpoint

N_CLASSES = 40
SCALE = 4  # input downsampling
VARIANTS = ("color", "color+depth", "depth")


@dataclass(frozen=True)
class TrainConfig:
    variant: str = "color"
    epochs: int = 8
    batch: int = 8
    lr: float = 2e-3
    fraction: float = 1.0  # of the training frames (the 1 % / 10 % / 100 % ablation)
    seed: int = 0
    width: int = 32


def _net(variant: str, width: int, n_classes: int = N_CLASSES):
    """Two towers (color; depth cloned into three channels), four stride-2 stages each, fused by convolutions,
    decoded with bilinear upsampling and skip connections to logits at the input's resolution."""
    import torch
    from torch import nn

    def block(i, o, stride):
        return nn.Sequential(nn.Conv2d(i, o, 3, stride, 1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True),
                             nn.Conv2d(o, o, 3, 1, 1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True))

    class Tower(nn.Module):
        def __init__(self, cin):
            super().__init__()
            w = width
            self.s1, self.s2, self.s3, self.s4 = block(cin, w, 2), block(w, 2 * w, 2), block(2 * w, 4 * w, 2), block(4 * w, 4 * w, 2)

        def forward(self, x):
            f1 = self.s1(x)
            f2 = self.s2(f1)
            f3 = self.s3(f2)
            return f1, f2, f3, self.s4(f3)

    class FCN(nn.Module):
        def __init__(self):
            super().__init__()
            w = width
            self.variant = variant
            self.color = Tower(3) if variant in ("color", "color+depth") else None
            self.depth = Tower(3) if variant in ("depth", "color+depth") else None  # depth cloned into 3 channels
            k = 2 if variant == "color+depth" else 1
            self.fuse = nn.Conv2d(4 * w * k, 4 * w, 1)
            self.up3 = block(4 * w + 4 * w * k, 2 * w, 1)
            self.up2 = block(2 * w + 2 * w * k, w, 1)
            self.up1 = block(w + w * k, w, 1)
            self.head = nn.Conv2d(w, n_classes, 1)

        def forward(self, rgb, depth):
            feats = []
            if self.color is not None:
                feats.append(self.color(rgb))
            if self.depth is not None:
                feats.append(self.depth(depth.expand(-1, 3, -1, -1)))
            f1, f2, f3, f4 = (torch.cat(level, 1) for level in zip(*feats))
            up = nn.functional.interpolate
            x = self.fuse(f4)
            x = self.up3(torch.cat([up(x, size=f3.shape[-2:], mode="bilinear", align_corners=False), f3], 1))
            x = self.up2(torch.cat([up(x, size=f2.shape[-2:], mode="bilinear", align_corners=False), f2], 1))
            x = self.up1(torch.cat([up(x, size=f1.shape[-2:], mode="bilinear", align_corners=False), f1], 1))
            return up(self.head(x), size=rgb.shape[-2:], mode="bilinear", align_corners=False)

    return FCN()


def prepare(color: np.ndarray, depth_m: np.ndarray, scale: int = SCALE, depth_unit_m: float = 1.5):
    """(3xhxw float color in [-1, 1], 1xhxw depth / depth_unit_m) at 1/scale resolution, as tensors."""
    import cv2
    import torch

    h, w = color.shape[0] // scale, color.shape[1] // scale
    c = cv2.resize(color, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 127.5 - 1.0
    d = cv2.resize(depth_m, (w, h), interpolation=cv2.INTER_NEAREST).astype(np.float32) / depth_unit_m
    return torch.from_numpy(c.transpose(2, 0, 1).copy()), torch.from_numpy(d[None].copy())


def _frames(data: Path, split: str | None):
    from shelftote.bop import Dataset

    ds = Dataset(data)
    splits = [split] if split else ds.splits()
    out = []
    for s in splits:
        for sid in ds.scene_ids(s):
            for fr in ds.scene(s, sid).frames:
                if fr.label_source is not None:
                    out.append(fr)
    if not out:
        raise InputError(data, "no frames with label images to train on")
    return ds, out


def train(data: str | Path, out: str | Path, cfg: TrainConfig, split: str | None = None, log=print) -> dict:
    """Train on the labelled frames of `data`; writes `out/model.pt` and `out/manifest.json` (data hash, config,
    seed, wall time, loss per epoch). Deterministic for a given seed and data on one machine."""
    import cv2
    import torch

    from eval.harness import dataset_hash

    if cfg.variant not in VARIANTS:
        raise InputError(None, f"variant must be one of {', '.join(VARIANTS)}, got {cfg.variant!r}")
    if not 0 < cfg.fraction <= 1:
        raise InputError(None, f"fraction must be in (0, 1], got {cfg.fraction}")
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    ds, frames = _frames(Path(data), split)
    keep = max(1, int(round(cfg.fraction * len(frames))))
    frames = [frames[i] for i in sorted(rng.choice(len(frames), keep, replace=False))]
    t0 = time.perf_counter()
    xs_c, xs_d, ys = [], [], []
    for fr in frames:
        c, d = prepare(fr.color, fr.depth)
        lab = fr.label
        y = cv2.resize(lab, (lab.shape[1] // SCALE, lab.shape[0] // SCALE), interpolation=cv2.INTER_NEAREST).astype(np.int64)
        y[y >= N_CLASSES] = -100  # 255 = unlabeled: ignored by the loss
        xs_c.append(c), xs_d.append(d), ys.append(torch.from_numpy(y))
    X_c, X_d, Y = torch.stack(xs_c), torch.stack(xs_d), torch.stack(ys)
    net = _net(cfg.variant, cfg.width)
    history = fit_pixelwise(net, X_c, X_d, Y, epochs=cfg.epochs, batch=cfg.batch, lr=cfg.lr, seed=cfg.seed,
                            n_classes=N_CLASSES, log=log)
    return save_checkpoint(out, "fcn-seg", asdict(cfg), net.state_dict(),
                           {"data": str(Path(data).resolve()), "data_sha256": dataset_hash(ds), "frames": len(frames),
                            "wall_s": round(time.perf_counter() - t0, 1), "loss": history})


def default_checkpoint(variant: str) -> Path:
    return training.default_checkpoint(f"fcn-seg-{variant.replace('+', '-')}")


class FcnSeg:
    """FCN segmentation (Table 2.1), color variant; checkpoint from `shelftote train fcn-seg`."""

    task = "segmentation"
    variant = "color"

    def __init__(self, checkpoint: str | Path | None = None):
        self.name = f"fcn-seg-{self.variant}"
        self.checkpoint = Path(checkpoint) if checkpoint else default_checkpoint(self.variant)
        self._net = None

    def _load(self):
        if self._net is None:
            ck = load_checkpoint(self.checkpoint, f"fcn-seg --data DIR --variant {self.variant}")
            net = _net(ck["config"]["variant"], ck["config"]["width"])
            net.load_state_dict(ck["state"])
            self._net = net.eval()
        return self._net

    def probabilities(self, frame, obj_ids: list[int]) -> np.ndarray:
        """(1 + k) x H x W softmax over background and the scene's objects (the APC task lists them)."""
        import torch

        net = self._load()
        c, d = prepare(frame.color, frame.depth)
        with torch.no_grad():
            logits = net(c[None], d[None])[0]
        sel = torch.tensor([0] + list(obj_ids))
        p = torch.softmax(logits[sel], 0)
        p = torch.nn.functional.interpolate(p[None], size=frame.color.shape[:2], mode="bilinear", align_corners=False)[0]
        return p.numpy()

    def predict(self, scene):
        ids = sorted({o.obj_id for o in scene.objects})
        conf = {}
        stats = {oid: [] for oid in ids}
        for fr in scene.frames:
            p = self.probabilities(fr, ids)
            conf[fr.im_id] = {oid: p[1 + j] for j, oid in enumerate(ids)}
            for j, oid in enumerate(ids):
                stats[oid].append(p[1 + j][::4, ::4].ravel())
        thresholds = {}
        for oid, v in stats.items():
            v = np.concatenate(v)
            thresholds[oid] = float(np.clip(v.mean() + 3 * v.std(), 0.05, 0.95))
        return conf, thresholds


class FcnSegColorDepth(FcnSeg):
    """FCN segmentation (Table 2.1), color+depth variant (two towers)."""

    variant = "color+depth"


class FcnSegDepth(FcnSeg):
    """FCN segmentation (Table 2.1), depth-only variant."""

    variant = "depth"
