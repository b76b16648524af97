"""PyTorch datasets over shelftote's layouts, torchvision-style: `Dataset(root, split, transform,
target_transform)`: Shelf&Tote frames with labels (`SegmentationFrames`), ARC 2017 suction images
(`SuctionImages`) and parallel-jaw heightmaps (`GraspHeightmaps`), recognition episodes
(`RecognitionEpisodes`). Items are read lazily (nothing is loaded at construction but file lists and scene
metadata), so that a DataLoader with workers streams even the 136,575-image training set.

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


class _Transformed(torch.utils.data.Dataset):
    """`raw(i)` -> (inputs, target), with torchvision's `transform` / `target_transform` applied in
    `__getitem__`."""

    transform: Callable | None = None
    target_transform: Callable | None = None

    def raw(self, i: int):
        raise NotImplementedError

    def __getitem__(self, i: int):
        inputs, target = self.raw(i)
        if self.transform is not None:
            inputs = self.transform(inputs)
        if self.target_transform is not None:
            target = self.target_transform(target)
        return inputs, target


class SegmentationFrames(_Transformed):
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
            from .hha import frame_hha

            inputs["hha"] = frame_hha(fr, b2w, env)
        return inputs, fr.label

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


class _ArcSplit(_Transformed):
    """The images of one split of an ARC 2017 affordance folder (by its `train-split.txt` / `test-split.txt`,
    as `shelftote.arc2017.split_names` reads them); `names[i]`: the image name of item i."""

    kind = ""  # "suction" or "grasp"

    def __init__(self, root: str | Path, split: str = "train", transform: Callable | None = None,
                 target_transform: Callable | None = None):
        from . import arc2017

        self.root, self.split = Path(root), split
        self.transform, self.target_transform = transform, target_transform
        self.names = arc2017.split_names(self.root, self.kind, split)
        if not self.names:
            raise InputError(self.root / f"{split}-split.txt", f"the {split} split of this {self.kind} set is empty")

    def __len__(self) -> int:
        return len(self.names)


class SuctionImages(_ArcSplit):
    """The images of an ARC 2017 suction set (the original `suction-based-grasping-dataset` layout, or
    `generators run affordance`'s `suction/`).

    Item: `(inputs, label)`: inputs {"color": HxWx3 uint8 RGB, "depth_m": HxW float32, "bg_color",
    "bg_depth_m" (the empty-bin capture), "intrinsics" (the 3x3 camera matrix), "image_size" ([width, height])};
    label HxW uint8 (128 good, 0 bad, 255 unlabeled)."""

    kind = "suction"

    def raw(self, i: int):
        from . import arc2017

        inputs, labels = arc2017.suction_sample(self.root, self.names[i])
        intr = inputs["intrinsics"]  # as arrays, so that default_collate batches it
        inputs["intrinsics"] = np.asarray(intr.K, dtype=np.float64)
        inputs["image_size"] = np.array([intr.width, intr.height], dtype=np.int64)
        return inputs, labels()

    def label(self, i: int) -> np.ndarray:
        """Item i's label alone (no image is read)."""
        from . import images

        return images.read_affordance_label(self.root / "label" / f"{self.names[i]}.png")


class GraspHeightmaps(_ArcSplit):
    """The heightmaps of an ARC 2017 parallel-jaw set (the original `parallel-jaw-grasping-dataset` layout, or
    `generators run affordance`'s `parallel-jaw/`).

    Item: `(inputs, labels)`: inputs {"color": HxWx3 uint8, "height_m": HxW float32}; labels 16xHxW uint8, one
    map per rotation in the frames of `heightmap.rotate(., r)` (from the grasp endpoint files on the original's
    grid, or the 16 label PNGs)."""

    kind = "grasp"

    def raw(self, i: int):
        from . import arc2017

        inputs, labels = arc2017.grasp_sample(self.root, self.names[i])
        return inputs, labels.maps()

    def labels(self, i: int) -> np.ndarray:
        """Item i's 16 label maps alone (only the heightmap's PNG header is read besides them)."""
        from . import arc2017, images

        p = self.root / "heightmap-color" / f"{self.names[i]}.png"
        hdr = images.png_header(p) if p.is_file() else None
        if hdr is None:
            raise InputError(p, "not a PNG file" if p.is_file() else "file not found")
        return arc2017.GraspLabels(self.root / "label", self.names[i], (hdr[1], hdr[0])).maps()


class RecognitionEpisodes(_Transformed):
    """The 1-vs-N episodes of a recognition set (`shelftote convert arc2017-image-matching`, or `generators run
    products`): `split` val or test, in file order.

    Item: `(inputs, answer_index)`: inputs {"query": HxWx3 uint8 RGB (the observed image), "candidate_ids":
    [obj ids], "candidates": per candidate, the list of its product images (HxWx3 uint8)} — what a recognition
    method's `predict` receives; answer_index: the position of the query's object among the candidates. `split`:
    any split of `episodes.json` (train, val, test). Batches collate where the episodes have the same
    structure (a generated set: every candidate with the same number of product images of one size); the ARC set's
    candidates have different numbers and sizes of product images, so there use batch_size=None or a collate_fn.
    `episodes[i]`: item i's entry of `episodes.json`."""

    def __init__(self, root: str | Path, split: str = "test", transform: Callable | None = None,
                 target_transform: Callable | None = None):
        from .episodes import read_episodes

        self.root, self.split = Path(root), split
        self.transform, self.target_transform = transform, target_transform
        episodes = read_episodes(self.root / "episodes.json")
        self.episodes = [e for e in episodes if e["split"] == split]
        if not self.episodes:
            have = sorted({e["split"] for e in episodes})
            raise InputError(self.root / "episodes.json", f"no {split} episodes (its splits: {', '.join(have)})")

    def __len__(self) -> int:
        return len(self.episodes)

    def raw(self, i: int):
        from . import images

        e = self.episodes[i]
        read = lambda rel: images.read_color(self.root / rel)  # noqa: E731
        cands = [[read(c)] if isinstance(c, str) else [read(x) for x in c] for c in e["candidate_images"]]
        return {"query": read(e["query_image"]), "candidate_ids": list(e["candidates"]),
                "candidates": cands}, int(e["answer_index"])


def to_tensors(inputs):
    """A transform: the images of an item's inputs as float32 torch tensors, channels first: colour (HxWx3 uint8:
    `color`, `bg_color`, `hha`, `query`, product images) as 3xHxW in [0, 1]; depth and height (`depth_m`,
    `bg_depth_m`, `height_m`) as 1xHxW meters; other arrays (the camera matrix) as tensors of their own shape;
    anything else as it is. `SegmentationFrames(root, transform=to_tensors)`."""
    if isinstance(inputs, dict):
        return {k: _map(v) if k in _MAPS else to_tensors(v) for k, v in inputs.items()}
    if isinstance(inputs, list):
        return [to_tensors(v) for v in inputs]
    if isinstance(inputs, np.ndarray):
        if inputs.ndim == 3 and inputs.shape[2] == 3 and inputs.dtype == np.uint8:
            return torch.from_numpy(np.ascontiguousarray(inputs.transpose(2, 0, 1))).float() / 255.0
        return torch.from_numpy(np.ascontiguousarray(inputs))
    return inputs


_MAPS = ("depth_m", "bg_depth_m", "height_m")


def _map(a: np.ndarray):
    return torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32))[None]
