"""`fcn-seg`: fully convolutional segmentation networks for the 39 APC objects + background (40 classes), in the
variants of Table 2.1: color, color+depth (a second tower for depth, fused before decoding), depth only, and the
thesis's own depth input, HHA (`shelftote.hha`): hha and color+hha.

Trained from scratch: no pretrained weights can be downloaded here (the thesis fine-tuned ImageNet VGG FCNs), so
expect lower F-scores than its table for the same data. The network is small enough to train on 2 CPU cores:
inputs are downsampled 4x (160x120), four stride-2 stages (32-64-128-128 channels), a decoder with skip
connections and bilinear upsampling; predictions are upsampled back to full resolution.

Training data (`shelftote train fcn-seg --data DIR`): a canonical dataset with label images, or the APC 2016
self-supervised training set in its original layout (shelf/OBJECT/scene-NNNN/, read as it is, streamed through
a DataLoader; each mask's pixels labelled with its object's id; images drawn with probability inversely
proportional to their object's image count, so that objects come up equally often, as the original trainer's
round-robin over objects). `--environment shelf|tote` trains the original's separate shelf and tote networks
(`fcn-seg-VARIANT-shelf` / `-tote`); a method uses the network of a scene's environment where one was trained,
else the joint one.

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
from .training import config_from, fit_pixelwise_data, load_checkpoint, sampled_class_weights, save_checkpoint
from .trunks import PRETRAINED, SCRATCH, manifest_record, suffix

N_CLASSES = 40
SCALE = 4  # input downsampling
VARIANTS = ("color", "color+depth", "depth", "color+hha", "hha")
ENVIRONMENTS = ("shelf", "tote")
IN_MEMORY_MAX_FRAMES = 2000  # smaller sets are decoded once and kept in memory; larger ones stream


@dataclass(frozen=True)
class TrainConfig:
    variant: str = "color"
    epochs: int = 8
    batch: int = 8
    lr: float = 2e-3
    fraction: float = 1.0  # of the training frames (the 1 % / 10 % / 100 % ablation)
    seed: int = 0
    width: int = 32
    environment: str | None = None  # shelf | tote: the original's separate networks
    workers: int = 0  # DataLoader worker processes when streaming
    trunk: str = SCRATCH  # or a name in baselines.trunks.TRUNKS: frozen ImageNet towers (color, color+depth)
    scale: int = SCALE  # input downsampling


TRUNK_VARIANTS = ("color", "color+depth")


def segmentation_net(cfg: TrainConfig):
    """The untrained network of a configuration: `fcn_net` from scratch, or `trunk_fcn` on a frozen trunk."""
    if cfg.trunk == SCRATCH:
        return fcn_net(cfg.variant, cfg.width)
    if cfg.variant not in TRUNK_VARIANTS:
        raise InputError(None, f"a pretrained trunk takes the variants {', '.join(TRUNK_VARIANTS)}, "
                               f"not {cfg.variant!r}")
    return trunk_fcn(cfg.trunk, cfg.width, N_CLASSES, with_depth=depth_input(cfg.variant) == "depth")


def uses_color(variant: str) -> bool:
    return variant.startswith("color")


def depth_input(variant: str) -> str | None:
    """What the second tower sees: "depth" (meters, cloned into three channels), "hha", or None."""
    return "hha" if variant.endswith("hha") else "depth" if variant.endswith("depth") else None


def fcn_net(variant: str, width: int, n_classes: int = N_CLASSES):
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
            self.color = Tower(3) if uses_color(variant) else None
            self.depth = Tower(3) if depth_input(variant) else None  # depth cloned into 3 channels, or HHA
            k = 2 if self.color is not None and self.depth is not None else 1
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
                feats.append(self.depth(depth.expand(-1, 3, -1, -1)))  # HHA has its three already
            f1, f2, f3, f4 = (torch.cat(level, 1) for level in zip(*feats))
            up = nn.functional.interpolate
            x = self.fuse(f4)
            x = self.up3(torch.cat([up(x, size=f3.shape[-2:], mode="bilinear", align_corners=False), f3], 1))
            x = self.up2(torch.cat([up(x, size=f2.shape[-2:], mode="bilinear", align_corners=False), f2], 1))
            x = self.up1(torch.cat([up(x, size=f1.shape[-2:], mode="bilinear", align_corners=False), f1], 1))
            return up(self.head(x), size=rgb.shape[-2:], mode="bilinear", align_corners=False)

    return FCN()


def trunk_fcn(trunk: str, width: int, n_classes: int = N_CLASSES, with_depth: bool = True):
    """`fcn_net`'s two-tower network (same inputs and outputs) with frozen ImageNet-pretrained towers: the trunk
    (`baselines.trunks`) sees the color image, and the depth cloned into three channels as the thesis fed its
    ResNet towers; a trained decoder takes both towers' features at strides 4, 8, 16 and 32 (1x1 projections,
    top-down bilinear upsampling and sums, two 3x3 convolutions) to logits at the input's resolution. The trunk
    is not a registered submodule: it is neither trained nor saved (its weights are the package's), and it stays
    in eval mode while the decoder trains. Without `with_depth`, the color tower alone."""
    import torch
    from torch import nn

    from .trunks import trunk as load_trunk

    tr = load_trunk(trunk)
    chans = {s: c for s, c in tr.stage_channels.items() if s >= 4}

    class TrunkFCN(nn.Module):
        def __init__(self):
            super().__init__()
            object.__setattr__(self, "trunk", tr)
            k = 2 if with_depth else 1
            self.lateral = nn.ModuleDict({str(s): nn.Conv2d(k * c, width, 1) for s, c in chans.items()})
            self.smooth = nn.Sequential(nn.Conv2d(width, width, 3, 1, 1, bias=False), nn.BatchNorm2d(width),
                                        nn.ReLU(inplace=True), nn.Conv2d(width, width, 3, 1, 1, bias=False),
                                        nn.BatchNorm2d(width), nn.ReLU(inplace=True))
            self.head = nn.Conv2d(width, n_classes, 1)

        def forward(self, rgb, depth):
            up = nn.functional.interpolate
            towers = [self.trunk.stages(rgb)]
            if with_depth:  # depth in its units, cloned into three channels in [-1, 1]
                towers.append(self.trunk.stages((depth.expand(-1, 3, -1, -1) * 2.0 - 1.0).clamp(-1.0, 1.0)))
            x = None
            for s in sorted(chans, reverse=True):  # 32, 16, 8, 4
                lat = self.lateral[str(s)](torch.cat([t[s] for t in towers], 1))
                x = lat if x is None else lat + up(x, size=lat.shape[-2:], mode="bilinear", align_corners=False)
            return up(self.head(self.smooth(x)), size=rgb.shape[-2:], mode="bilinear", align_corners=False)

    return TrunkFCN()


def prepare(color: np.ndarray, depth_m: np.ndarray, scale: int = SCALE, depth_unit_m: float = 1.5):
    """(3xhxw float color in [-1, 1], 1xhxw depth / depth_unit_m) at 1/scale resolution, as tensors."""
    import cv2
    import torch

    h, w = color.shape[0] // scale, color.shape[1] // scale
    c = cv2.resize(color, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 127.5 - 1.0
    d = cv2.resize(depth_m, (w, h), interpolation=cv2.INTER_NEAREST).astype(np.float32) / depth_unit_m
    return torch.from_numpy(c.transpose(2, 0, 1).copy()), torch.from_numpy(d[None].copy())


def network_inputs(inputs: dict, variant: str, scale: int = SCALE):
    """(color tensor, second-tower tensor) of one frame for `variant`: the depth as `prepare` makes it, or the
    HHA image downsampled like the color and scaled to [-1, 1]."""
    import cv2
    import torch

    c, d = prepare(inputs["color"], inputs["depth_m"], scale)
    if depth_input(variant) == "hha":
        h, w = c.shape[-2:]
        hha = cv2.resize(inputs["hha"], (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 127.5 - 1.0
        d = torch.from_numpy(hha.transpose(2, 0, 1).copy())
    return c, d


def label_target(label: np.ndarray, scale: int = SCALE):
    """HxW uint8 object ids -> int64 tensor at 1/scale (nearest), 255 (unlabeled) -> -100 (ignored)."""
    import cv2
    import torch

    y = cv2.resize(label, (label.shape[1] // scale, label.shape[0] // scale),
                   interpolation=cv2.INTER_NEAREST).astype(np.int64)
    y[y >= N_CLASSES] = -100
    return torch.from_numpy(y)


class _Items:
    """(color, second tower, label) tensors of a SegmentationFrames subset, for the training loop."""

    def __init__(self, frames, indices: list[int], variant: str, scale: int = SCALE):
        self.frames, self.indices, self.variant, self.scale = frames, indices, variant, scale

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, k: int):
        inputs, label = self.frames.raw(self.indices[k])
        c, d = network_inputs(inputs, self.variant, self.scale)
        return c, d, label_target(label, self.scale)


def train(data: str | Path, out: str | Path, cfg: TrainConfig, split: str | None = None, log=print) -> dict:
    """Train on the labelled frames of `data` (a canonical dataset or the APC 2016 training layout); writes
    `out/model.pt` and `out/manifest.json` (data hash, config, seed, wall time, loss per epoch). Deterministic
    for a given seed and data on one machine, whatever the number of workers."""
    import torch

    from shelftote.torchdata import SegmentationFrames

    if cfg.variant not in VARIANTS:
        raise InputError(None, f"variant must be one of {', '.join(VARIANTS)}, got {cfg.variant!r}")
    if not 0 < cfg.fraction <= 1:
        raise InputError(None, f"fraction must be in (0, 1], got {cfg.fraction}")
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    frames = SegmentationFrames(data, split, cfg.environment, with_hha=depth_input(cfg.variant) == "hha")
    n = len(frames)
    keep = max(1, int(round(cfg.fraction * n)))
    indices = [int(i) for i in sorted(rng.choice(n, keep, replace=False))]
    t0 = time.perf_counter()
    net = segmentation_net(cfg)  # before the data: a variant the trunk cannot take is refused at once
    items = _Items(frames, indices, cfg.variant, cfg.scale)
    if len(items) <= IN_MEMORY_MAX_FRAMES:  # decode once, keep in memory
        cols = list(zip(*(items[k] for k in range(len(items)))))
        items = torch.utils.data.TensorDataset(*(torch.stack(c) for c in cols))
    weights = sampled_class_weights(items, N_CLASSES, cfg.seed, max_items=len(items) if isinstance(
        items, torch.utils.data.TensorDataset) else 256)
    sample_weights = None
    if frames.layout == "apc2016-training":  # every object as often, as the original's round-robin
        objs = np.array([frames.objects[i] for i in indices])
        counts = {o: int((objs == o).sum()) for o in set(objs.tolist())}
        sample_weights = torch.tensor([1.0 / counts[o] for o in objs.tolist()], dtype=torch.float64)
    history = fit_pixelwise_data(net, items, weights, epochs=cfg.epochs, batch=cfg.batch, lr=cfg.lr, seed=cfg.seed,
                                 log=log, workers=cfg.workers, sample_weights=sample_weights)
    return save_checkpoint(out, "fcn-seg", asdict(cfg), net.state_dict(),
                           {"data": str(Path(data).resolve()), "data_layout": frames.layout,
                            "data_sha256": frames.fingerprint(), "frames": len(indices),
                            "wall_s": round(time.perf_counter() - t0, 1), "loss": history,
                            **manifest_record(cfg.trunk)})


def checkpoint_name(variant: str, environment: str | None = None, trunk: str = SCRATCH) -> str:
    return f"fcn-seg-{variant.replace('+', '-')}" + suffix(trunk) + (f"-{environment}" if environment else "")


def default_checkpoint(variant: str, environment: str | None = None, trunk: str = SCRATCH) -> Path:
    return training.default_checkpoint(checkpoint_name(variant, environment, trunk))


class FcnSeg:
    """FCN segmentation (Table 2.1), color variant; checkpoint from `shelftote train fcn-seg`."""

    task = "segmentation"
    variant = "color"
    trunk = SCRATCH

    def __init__(self, checkpoint: str | Path | None = None):
        self.name = f"fcn-seg-{self.variant}" + suffix(self.trunk)
        self.checkpoint = Path(checkpoint) if checkpoint else None
        self._nets: dict = {}

    def _checkpoint_for(self, environment: str) -> Path:
        if self.checkpoint is not None:
            return self.checkpoint
        # the user's own environment network, their shared one, then the reference models in the same order
        names = [checkpoint_name(self.variant, e, self.trunk) for e in (environment, None)]
        for p in [training.default_checkpoint(n) for n in names] + [training.reference_checkpoint(n) for n in names]:
            if p is not None and p.is_file():
                return p
        return default_checkpoint(self.variant, None, self.trunk)

    def weights(self) -> list[Path]:
        """The checkpoints loaded so far (one per environment network), or before any, those it would load."""
        return sorted(self._nets) or sorted({self._checkpoint_for(e) for e in ("shelf", "tote")})

    def _load(self, environment: str = "shelf"):
        path = self._checkpoint_for(environment)
        if path not in self._nets:
            ck = load_checkpoint(path, f"fcn-seg --data DIR --variant {self.variant}" + (
                f" --trunk {self.trunk}" if self.trunk != SCRATCH else ""))
            cfg = config_from(TrainConfig, ck["config"], path)
            if cfg.trunk != self.trunk:
                raise InputError(path, f"holds a network on the {cfg.trunk!r} trunk, not {self.name}'s {self.trunk!r}")
            with training.fitting(path):
                net = segmentation_net(cfg)
                net.load_state_dict(ck["state"])
            self._nets[path] = (net.eval(), cfg.scale)
        return self._nets[path]

    def probabilities(self, frame, obj_ids: list[int], environment: str = "shelf",
                      bin_to_world: np.ndarray | None = None) -> np.ndarray:
        """(1 + k) x H x W softmax over background and the scene's objects (the APC task lists them)."""
        import torch

        net, scale = self._load(environment)
        inputs = {"color": frame.color, "depth_m": frame.depth}
        if depth_input(self.variant) == "hha":
            from shelftote.hha import frame_hha

            inputs["hha"] = frame_hha(frame, np.eye(4) if bin_to_world is None else bin_to_world, environment)
        c, d = network_inputs(inputs, self.variant, scale)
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
        b2w = np.asarray(scene.extra.get("bin_to_world", np.eye(4)), dtype=np.float64)
        for fr in scene.frames:
            p = self.probabilities(fr, ids, scene.environment, b2w)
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


class FcnSegHha(FcnSeg):
    """FCN segmentation on the HHA depth encoding alone (the thesis's depth network)."""

    variant = "hha"


class FcnSegColorHha(FcnSeg):
    """FCN segmentation, color and HHA towers (the thesis's color+depth network)."""

    variant = "color+hha"


class FcnSegColorPretrained(FcnSeg):
    """FCN segmentation, color, on the frozen ImageNet-pretrained trunk (EfficientNet-Lite0; the thesis's FCN was
    ImageNet VGG-16), a trained decoder; input downsampled 2x."""

    trunk = PRETRAINED


class FcnSegColorDepthPretrained(FcnSeg):
    """FCN segmentation, color+depth, on frozen ImageNet-pretrained color and depth towers (EfficientNet-Lite0)."""

    variant = "color+depth"
    trunk = PRETRAINED
