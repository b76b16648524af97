"""The data model: frames, object instances, scenes. Meters and radians; 4x4 float64 transforms.

Images load lazily: a frame holds, for each image, either an array or a zero-argument loader, and reads it
on access (nothing is cached, so iterating a large dataset keeps memory flat).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Union

import numpy as np

from .camera import Intrinsics
from .transforms import inv

Source = Union[np.ndarray, Callable[[], np.ndarray], None]
ENVIRONMENTS = ("shelf", "tote")
VENUES = ("office", "warehouse", "competition", "synthetic")


def _load(src: Source) -> np.ndarray | None:
    if src is None or isinstance(src, np.ndarray):
        return src
    return src()


@dataclass
class Frame:
    """One RGB-D view. `depth` is float32 meters (0 = missing); `label` is HxW uint8 object ids
    (0 background, 255 unlabeled) where the dataset has segmentation labels."""

    im_id: int
    intrinsics: Intrinsics
    cam_to_world: np.ndarray
    color_source: Source = None
    depth_source: Source = None
    label_source: Source = None
    mask_sources: dict[int, tuple[Source, Source]] = field(default_factory=dict)  # gt_index -> (full, visible)
    # generated data: the true camera pose where `cam_to_world` is the recorded (perturbed) one, and the
    # noise-free depth where `depth` went through the sensor model
    cam_to_world_true: np.ndarray | None = None
    depth_clean_source: Source = None
    # an 8-bit RGB PNG file holding exactly `color` (an imported scene's own file): writers copy it byte for
    # byte instead of encoding the image again
    color_png: str | None = None
    # the depth as uint16 deci-millimetres (depth_m = value / 10000), where the source stores it so: writers
    # encode it without the round trip through meters
    depth_deci_mm_source: Source = None

    @property
    def color(self) -> np.ndarray | None:
        return _load(self.color_source)

    @property
    def depth(self) -> np.ndarray | None:
        return _load(self.depth_source)

    @property
    def depth_deci_mm(self) -> np.ndarray | None:
        """The depth as the source stores it, uint16 deci-millimetres, where it has that form; else None."""
        return _load(self.depth_deci_mm_source)

    @property
    def depth_clean(self) -> np.ndarray | None:
        return _load(self.depth_clean_source)

    @property
    def true_cam_to_world(self) -> np.ndarray:
        """The pose the image was taken from (the recorded one where no separate truth is known)."""
        return self.cam_to_world if self.cam_to_world_true is None else self.cam_to_world_true

    @property
    def label(self) -> np.ndarray | None:
        return _load(self.label_source)

    def mask(self, gt_index: int, visible: bool = True) -> np.ndarray | None:
        """Boolean HxW mask of instance `gt_index` (visible part, or the full silhouette)."""
        full, vis = self.mask_sources.get(gt_index, (None, None))
        m = _load(vis if visible else full)
        return None if m is None else m if m.dtype == bool else m > 0

    @property
    def world_to_cam(self) -> np.ndarray:
        return inv(self.cam_to_world)


@dataclass
class ObjectInstance:
    """An object placed in a scene. `obj_to_world` is None where the pose is unknown (real scenes with
    segmentation labels only); `occlusion` is the fraction in [0, 1] hidden, averaged over the views
    that see it, or None."""

    obj_id: int
    name: str
    obj_to_world: np.ndarray | None = None
    occlusion: float | None = None


@dataclass
class Scene:
    """A multi-view capture of one shelf bin or the tote.

    `extra` holds what scene_info.json records beyond the BOP fields and this record's own, written back as it is
    (bop.write_scene). The keys shelftote itself writes or reads: `bin_to_world` (4x4, the bin's or tote's frame),
    `workspace` ({"min", "max"}: the bin's box in the world frame, m), `background_model` (the bin / tote scan,
    relative to the dataset), `background_points` (that scan's points in the world frame; added in memory by the
    pose task, never written), `clutter_level`, `color_exposure` ({"gain"}: the generator's exposure) and
    `selfsup` ({"object", "environment"}). It stays a mapping, not typed fields, because converted and generated
    scenes carry different subsets and a user's own converter may add keys that must survive a round trip."""

    scene_id: int
    environment: str
    bin_id: str
    venue: str
    objects: list[ObjectInstance]
    frames: list[Frame]
    name: str = ""
    split: str = "test"
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.environment not in ENVIRONMENTS:
            raise ValueError(f"environment must be one of {ENVIRONMENTS}, got {self.environment!r}")
        if self.venue not in VENUES:
            raise ValueError(f"venue must be one of {VENUES}, got {self.venue!r}")

    @property
    def clutter(self) -> int:
        """Number of objects in the scene (the original benchmark's clutter level)."""
        return len(self.objects)

    def posed_objects(self) -> list[tuple[int, ObjectInstance]]:
        """(gt_index, instance) for the instances with a known pose, in `scene_gt.json` order."""
        posed = [o for o in self.objects if o.obj_to_world is not None]
        return list(enumerate(posed))
