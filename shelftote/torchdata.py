"""PyTorch datasets over shelftote's layouts, torchvision-style: `Dataset(root, split, transform,
target_transform)`, items read lazily (nothing is loaded at construction but file lists and scene metadata), so
that a DataLoader with workers streams even the 136,575-image training set.

Importing this module imports torch (the `models` extra); the rest of the core never imports it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import torch.utils.data

from . import apc2016
from .catalog import Catalog
from .errors import InputError


class SegmentationFrames(torch.utils.data.Dataset):
    """Frames with segmentation labels, from a canonical dataset (`shelftote convert`, `generators run
    shelftote`) or the APC 2016 self-supervised training set in its original layout
    (`<root>/<shelf|tote>/<object>/scene-NNNN/`).

    Item: `(inputs, label)`: inputs {"color": HxWx3 uint8 RGB, "depth_m": HxW float32 (0 = missing),
    "environment": "shelf" | "tote", and with `with_hha` "hha": HxWx3 uint8 (the training set's own HHA images;
    for canonical frames computed as the APC 2016 system did, `shelftote.hha`, after filling 1-pixel holes)};
    label HxW uint8 object ids (0 background, 255 unlabeled). `transform(inputs)` and `target_transform(label)`
    are applied when given. `split`: canonical datasets only (default: every split); `environment`: only shelf
    or tote frames. `objects[i]`: the object id of training-set item i (one object per scene), None for
    canonical frames."""

    def __init__(self, root: str | Path, split: str | None = None, environment: str | None = None,
                 with_hha: bool = False, transform: Callable | None = None,
                 target_transform: Callable | None = None):
        self.root, self.with_hha = Path(root), with_hha
        self.transform, self.target_transform = transform, target_transform
        self.catalog = Catalog()
        if environment not in (None, "shelf", "tote"):
            raise InputError(None, f"environment must be shelf or tote, got {environment!r}")
        if apc2016.is_training_layout(self.root):
            self.layout = "apc2016-training"
            self._frames = apc2016.training_frames(self.root, self.catalog, environment)
            self.objects = [self.catalog.id_of(f.object_name) for f in self._frames]
        else:
            from .bop import Dataset

            self.layout = "canonical"
            ds = Dataset(self.root)
            self._frames = []
            for s in ([split] if split else ds.splits()):
                for sid in ds.scene_ids(s):
                    sc = ds.scene(s, sid)
                    if environment and sc.environment != environment:
                        continue
                    b2w = np.asarray(sc.extra.get("bin_to_world", np.eye(4)), dtype=np.float64)
                    for fr in sc.frames:
                        if fr.label_source is not None:
                            self._frames.append((sc.environment, b2w, fr))
            self.objects = [None] * len(self._frames)
            if not self._frames:
                raise InputError(self.root, "no frames with label images" + (f" in split {split!r}" if split else ""))

    def __len__(self) -> int:
        return len(self._frames)

    def environment(self, i: int) -> str:
        f = self._frames[i]
        return f.environment if self.layout == "apc2016-training" else f[0]

    def raw(self, i: int) -> tuple[dict, np.ndarray]:
        """Item i before the transforms."""
        if self.layout == "apc2016-training":
            f = self._frames[i]
            d = apc2016.read_training_frame(f, self.catalog, self.with_hha)
            label = d.pop("label")
            d["environment"] = f.environment
            return d, label
        env, b2w, fr = self._frames[i]
        inputs = {"color": fr.color, "depth_m": fr.depth, "environment": env}
        if self.with_hha:
            from .hha import fill_holes, hha

            inputs["hha"] = hha(fill_holes(inputs["depth_m"]), fr.intrinsics, fr.cam_to_world, b2w, env)
        return inputs, fr.label

    def __getitem__(self, i: int):
        inputs, label = self.raw(i)
        if self.transform is not None:
            inputs = self.transform(inputs)
        if self.target_transform is not None:
            label = self.target_transform(label)
        return inputs, label

    def fingerprint(self) -> str:
        """sha256 of what identifies the data: the canonical metadata hash, or the training set's file list."""
        import hashlib

        if self.layout == "canonical":
            from .bop import Dataset

            return Dataset(self.root).metadata_hash()
        h = hashlib.sha256()
        for f in self._frames:
            h.update(f"{f.environment}/{f.object_name}/{f.scene_dir.name}/{f.frame}\n".encode())
        return h.hexdigest()
