"""Affordance FCNs of the ARC 2017 system (Table 3.1 "ConvNet"), trained from scratch on ARC-layout labels
(`generators run affordance`, or the real ARC 2017 sets).

- `suction-fcn`: an RGB-D image in, a per-pixel suction affordance out. Two towers, color and depth cloned into
  three channels, merged by convolutions and decoded with bilinear upsampling (the network of `fcn-seg`,
  `baselines.fcn_seg.fcn_net`, with two classes: negative, positive). Inputs are downsampled 4x (160x120); the
  output is upsampled bilinearly back to 640x480.
- `grasp-fcn`: the heightmap (color, and height cloned into three channels) rotated into 16 angles
  (shelftote.heightmap.rotations), each rotation through one shared network that predicts horizontal grasps
  only, the thesis's final design. `grasp-fcn-per-angle` is the ablation the thesis found sample-inefficient:
  one network per angle, each trained only on its angle's labels.

Training (`shelftote train suction-fcn|grasp-fcn`): cross entropy on labelled pixels only (label 255 ignored),
classes weighted by the inverse square root of their frequency. Labels are pooled to the network's resolution:
a low-resolution pixel is positive if any full-resolution pixel under it is, else negative if any is, else
ignored. The thesis fine-tuned ImageNet ResNet-101 towers; no pretrained weights can be downloaded here, so
these networks are small and trained from scratch, sized for 2 CPU cores."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from shelftote.constants import AFFORDANCE_NEGATIVE as NEGATIVE, AFFORDANCE_POSITIVE as POSITIVE
from shelftote.constants import N_ROTATIONS as N_ROT
from shelftote.errors import InputError
from shelftote.heightmap import rotations

from .fcn_seg import fcn_net, prepare, trunk_fcn
from .training import (checkpoint_for, class_weights, config_from, fit_pixelwise_data, fitting, load_checkpoint,
                       save_checkpoint)
from .trunks import PRETRAINED, SCRATCH, suffix

HEIGHT_UNIT_M = 0.3  # heightmaps are capped at 30 cm


@dataclass(frozen=True)
class AffordanceTrainConfig:
    kind: str = "suction"  # suction | grasp
    epochs: int = 20
    batch: int = 8
    lr: float = 2e-3
    seed: int = 0
    width: int = 32
    scale: int = 4  # input downsampling: 4 for 640x480 images, 2 for 224x320 heightmaps
    per_angle: bool = False  # grasp only: one network per rotation (the ablation)
    workers: int = 0  # DataLoader worker processes (the batches do not depend on their number)
    trunk: str = SCRATCH  # or a name in baselines.trunks.TRUNKS: frozen ImageNet towers, a trained decoder


def affordance_net(cfg: AffordanceTrainConfig):
    """The untrained network of a configuration: `fcn_net`'s two towers from scratch, or on a frozen trunk."""
    if cfg.trunk == SCRATCH:
        return fcn_net("color+depth", cfg.width, 2)
    return trunk_fcn(cfg.trunk, cfg.width, 2)


def method_name(cfg: AffordanceTrainConfig) -> str:
    """The method (and checkpoint folder) a configuration trains."""
    base = {"suction": "suction-fcn", "grasp": "grasp-fcn-per-angle" if cfg.per_angle else "grasp-fcn"}[cfg.kind]
    return base + suffix(cfg.trunk)


def pool_labels(label: np.ndarray, scale: int) -> np.ndarray:
    """Full-resolution 0 / 128 / 255 labels -> int64 at 1/scale: 1 where any pixel under it is positive, else 0
    where any is negative, else -100 (ignored)."""
    H, W = label.shape
    h, w = H // scale, W // scale
    blocks = label[: h * scale, : w * scale].reshape(h, scale, w, scale)
    pos = (blocks == POSITIVE).any(axis=(1, 3))
    neg = (blocks == NEGATIVE).any(axis=(1, 3))
    out = np.full((h, w), -100, np.int64)
    out[neg] = 0
    out[pos] = 1
    return out


def heightmap_inputs(color: np.ndarray, height_m: np.ndarray, scale: int):
    """16 rotations of the heightmap as network inputs: (16x3xhxw color, 16x1xhxw height / 0.3 m)."""
    import torch

    rc, rh = rotations(color), rotations(height_m.astype(np.float32))
    cs, hs = zip(*(prepare(rc[r], rh[r], scale, HEIGHT_UNIT_M) for r in range(N_ROT)))
    return torch.stack(cs), torch.stack(hs)


class TrainingItems:
    """The training items of an ARC-layout set as a torch Dataset of (color, depth, label) tensors at the
    network's resolution, read lazily from `shelftote.torchdata.SuctionImages` (one item per image) or
    `GraspHeightmaps` (one item per heightmap and rotation with any label; only that rotation is computed).
    Only the labels are read at construction (for the item list and the class weights)."""

    def __init__(self, root: Path, cfg: AffordanceTrainConfig):
        import torch

        from shelftote.torchdata import GraspHeightmaps, SuctionImages

        self.cfg = cfg
        self.items: list[tuple[int, int]] = []  # (image, rotation; -1 for suction)
        labels = []
        if cfg.kind == "suction":
            self.source = SuctionImages(root, "train")
            for i in range(len(self.source)):
                labels.append(torch.from_numpy(pool_labels(self.source.label(i), cfg.scale)))
                self.items.append((i, -1))
        else:
            self.source = GraspHeightmaps(root, "train")
            for i in range(len(self.source)):
                for r, lab in enumerate(self.source.labels(i)):
                    y = pool_labels(lab, cfg.scale)
                    if (y >= 0).any():
                        labels.append(torch.from_numpy(y))
                        self.items.append((i, r))
            if not labels:
                raise InputError(root, "no labelled grasp rotations in the train split")
        self.names = self.source.names
        self.Y = torch.stack(labels)
        self.rotation = np.array([r for _, r in self.items])

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, k: int):
        from shelftote import arc2017
        from shelftote.heightmap import rotate

        i, r = self.items[k]
        root, name = self.source.root, self.names[i]
        if r < 0:
            inputs = arc2017.suction_sample(root, name)[0]
            c, d = prepare(inputs["color"], inputs["depth_m"], self.cfg.scale)
        else:
            inputs = arc2017.grasp_sample(root, name)[0]
            c, d = prepare(rotate(inputs["color"], r), rotate(inputs["height_m"].astype(np.float32), r),
                           self.cfg.scale, HEIGHT_UNIT_M)
        return c, d, self.Y[k]


def train(data: str | Path, out: str | Path, cfg: AffordanceTrainConfig, log=print) -> dict:
    """Train on the train split of an ARC-layout folder (suction/ or parallel-jaw/); writes model.pt and
    manifest.json to `out`. Deterministic for a seed and data on one machine."""
    import hashlib

    import torch

    if cfg.kind not in ("suction", "grasp"):
        raise InputError(None, f"kind must be suction or grasp, got {cfg.kind!r}")
    root = Path(data)
    t0 = time.perf_counter()
    torch.manual_seed(cfg.seed)
    data_items = TrainingItems(root, cfg)
    names, Y, rots = data_items.names, data_items.Y, data_items.rotation
    log(f"{len(names)} {'images' if cfg.kind == 'suction' else 'heightmaps'}, {len(Y)} training items, "
        f"{int((Y == 1).sum())} positive and {int((Y == 0).sum())} negative labelled pixels")
    if not (Y == 1).any() or not (Y == 0).any():
        raise InputError(root, "the train split needs both positive (128) and negative (0) labels")
    common = dict(epochs=cfg.epochs, batch=cfg.batch, lr=cfg.lr, seed=cfg.seed, log=log, workers=cfg.workers)
    if cfg.per_angle:
        states, history = [], []
        for r in range(N_ROT):
            net = affordance_net(cfg)
            sel = np.nonzero(rots == r)[0]
            if len(sel) == 0 or not (Y[sel] == 1).any():
                log(f"rotation {r}: no positive labels; its network stays untrained")
                states.append(net.state_dict())
                history.append([])
                continue
            subset = torch.utils.data.Subset(data_items, sel.tolist())
            history.append(fit_pixelwise_data(net, subset, class_weights(Y[sel], 2), **common,
                                              label=f"rotation {r}: "))
            states.append(net.state_dict())
        state = {f"{r}.{k}": v for r, s in enumerate(states) for k, v in s.items()}
    else:
        net = affordance_net(cfg)
        history = fit_pixelwise_data(net, data_items, class_weights(Y, 2), **common, vflip=True)
        state = net.state_dict()
    digest = hashlib.sha256("\n".join(names).encode())  # every file of the training images, in a fixed order
    for sub in sorted(p for p in root.iterdir() if p.is_dir()):
        for n in names:
            for p in sorted(sub.glob(f"{n}*")):
                digest.update(p.read_bytes())
    from .trunks import manifest_record

    manifest_extra = manifest_record(cfg.trunk)  # which ImageNet weights the decoder was trained on
    return save_checkpoint(out, method_name(cfg), asdict(cfg), state,
                           {"data": str(root.resolve()), "data_sha256": digest.hexdigest(), "images": len(names),
                            "items": len(Y), "wall_s": round(time.perf_counter() - t0, 1), "loss": history,
                            **manifest_extra})


def _load_nets(checkpoint: Path, hint: str) -> tuple[dict, list]:
    ck = load_checkpoint(checkpoint, hint)
    cfg = config_from(AffordanceTrainConfig, ck["config"], checkpoint)
    with fitting(checkpoint):
        if cfg.per_angle:
            nets = []
            for r in range(N_ROT):
                net = affordance_net(cfg)
                net.load_state_dict({k.split(".", 1)[1]: v for k, v in ck["state"].items()
                                     if k.split(".", 1)[0] == str(r)})
                nets.append(net.eval())
        else:
            net = affordance_net(cfg)
            net.load_state_dict(ck["state"])
            nets = [net.eval()]
    return cfg, nets


class _AffordanceNet:
    """A trained affordance network as an eval method: loads its checkpoint on first use."""

    name = ""
    train_hint = ""  # the `shelftote train` arguments that make its checkpoint

    def __init__(self, checkpoint: str | Path | None = None):
        self.checkpoint = Path(checkpoint) if checkpoint else checkpoint_for(self.name)
        self._nets = None

    def weights(self) -> list[Path]:
        return [self.checkpoint]

    def _loaded(self) -> tuple[dict, list]:
        if self._nets is None:
            self._cfg, self._nets = _load_nets(self.checkpoint, self.train_hint)
        return self._cfg, self._nets

    @staticmethod
    def _positive(logits, shape) -> np.ndarray:
        """N x 2 x h x w logits -> N x H x W positive-class probability, bilinearly upsampled to `shape`."""
        import torch

        p = torch.softmax(logits, 1)[:, 1:2]
        return torch.nn.functional.interpolate(p, size=tuple(shape), mode="bilinear", align_corners=False)[:, 0].numpy()


class SuctionFcn(_AffordanceNet):
    """Suction FCN (Table 3.1 'ConvNet'): color and depth towers, bilinear upsampling."""

    task = "suction"
    name = "suction-fcn"
    train_hint = "suction-fcn --data DIR/suction"

    def predict(self, sample) -> np.ndarray:
        import torch

        cfg, nets = self._loaded()
        c, d = prepare(sample["color"], sample["depth_m"], cfg.scale)
        with torch.no_grad():
            return self._positive(nets[0](c[None], d[None]), sample["color"].shape[:2])[0]


class GraspFcn(_AffordanceNet):
    """Grasp FCN (Table 3.1 'ConvNet'): 16 rotated heightmaps through one shared network, horizontal grasps."""

    task = "grasp"
    name = "grasp-fcn"
    train_hint = "grasp-fcn --data DIR/parallel-jaw"

    def predict(self, sample) -> np.ndarray:
        import torch

        cfg, nets = self._loaded()
        C, D = heightmap_inputs(sample["color"], sample["height_m"], cfg.scale)
        with torch.no_grad():
            if len(nets) == 1:
                logits = nets[0](C, D)
            else:  # one network per rotation
                logits = torch.cat([net(C[r:r + 1], D[r:r + 1]) for r, net in enumerate(nets)])
            return self._positive(logits, sample["height_m"].shape)


class GraspFcnPerAngle(GraspFcn):
    """Grasp FCN ablation: one network per rotation, each trained on its angle's labels only."""

    name = "grasp-fcn-per-angle"
    train_hint = "grasp-fcn --per-angle --data DIR/parallel-jaw"


class SuctionFcnPretrained(SuctionFcn):
    """Suction FCN on frozen ImageNet-pretrained towers (EfficientNet-Lite0; the thesis's were ResNet-101), a
    trained decoder; input downsampled 2x."""

    name = "suction-fcn-pretrained"
    train_hint = f"suction-fcn --trunk {PRETRAINED} --data DIR/suction"


class GraspFcnPretrained(GraspFcn):
    """Grasp FCN on frozen ImageNet-pretrained towers (EfficientNet-Lite0), 16 rotations, a trained decoder."""

    name = "grasp-fcn-pretrained"
    train_hint = f"grasp-fcn --trunk {PRETRAINED} --data DIR/parallel-jaw"
