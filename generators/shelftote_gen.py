"""The `shelftote` generator: Shelf&Tote scenes (shelf bins A-L and the tote) in the canonical format, and the
embedded mini benchmark."""

from __future__ import annotations

import argparse
import dataclasses
import functools
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shelftote import argtypes, bop
from shelftote.catalog import Catalog
from shelftote.errors import InputError
from shelftote.protocol import Generator

from . import executor
from .sensor import SensorConfig

VERSION = 7  # what each version changed: docs/generators.md, "Versions"
LEVELS = ("1-3", "4-5", "6+")


@dataclass(frozen=True)
class GenConfig:
    scenes: int = 10
    seed: int = 0
    split: str = "test"
    shelf_fraction: float = 0.5
    clutter: tuple[str, ...] = LEVELS  # cycled by scene index
    duplicate_p: float = 0.25
    lean_p: float = 0.5
    use_scans: bool = True  # the scanned products where the models folder has them, stand-ins for the rest
    models_dir: str | None = None  # None: the `apc2016-models` download, if there (models_folder)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    plan: tuple[tuple[str, str], ...] = ()  # explicit (environment, clutter) per index, overrides the above

    def scene_kind(self, index: int) -> tuple[str, str]:
        if self.plan:
            return tuple(self.plan[index % len(self.plan)])
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, index, 3]))
        env = "shelf" if rng.random() < self.shelf_fraction else "tote"
        return env, self.clutter[index % len(self.clutter)]

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["clutter"], d["plan"] = list(self.clutter), [list(p) for p in self.plan]
        return d


def config_from(path: str | None, overrides: dict) -> GenConfig:
    raw = executor.read_config(path, overrides)
    known = {f.name for f in dataclasses.fields(GenConfig)}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise InputError(path, f"unknown config key {unknown[0]!r} (known: {', '.join(sorted(known))})")
    sensor = raw.pop("sensor", {}) or {}
    sknown = {f.name for f in dataclasses.fields(SensorConfig)}
    if not isinstance(sensor, dict) or set(sensor) - sknown:
        raise InputError(path, f"sensor: unknown keys {sorted(set(sensor) - sknown)} (known: {', '.join(sorted(sknown))})")
    defaults = GenConfig()
    executor.check_types(path, defaults, {k: v for k, v in raw.items() if k != "sensor"})
    executor.check_types(path, SensorConfig(), sensor, "sensor.")
    for lv in raw.get("clutter", LEVELS):
        if lv not in LEVELS:
            raise InputError(path, f"clutter level {lv!r} is not one of {', '.join(LEVELS)}")
    if not argtypes.is_split_name(raw.get("split", defaults.split)):
        raise InputError(path, f"split must be a plain name (letters, digits, - and _), got {raw['split']!r}")
    if "plan" in raw:
        raw["plan"] = tuple(tuple(p) for p in raw["plan"])
    if "clutter" in raw:
        raw["clutter"] = tuple(raw["clutter"])
    cfg = GenConfig(**raw, sensor=SensorConfig(**sensor))
    if cfg.scenes < 0 or not 0 <= cfg.shelf_fraction <= 1:
        raise InputError(path, "scenes must be >= 0 and shelf_fraction in [0, 1]")
    return cfg


def models_folder(cfg: GenConfig) -> Path | None:
    """The models folder the scans (objects/NAME.ply) and bin scans (bins/) come from: `models_dir`, else the
    `apc2016-models` download in shelftote's data folder, if there; None without scans."""
    if not cfg.use_scans:
        return None
    if cfg.models_dir is not None:
        return Path(cfg.models_dir)
    from shelftote.paths import data_dir

    d = data_dir() / "apc2016-models"
    return d if (d / "objects").is_dir() else None


def _catalog(cfg: GenConfig) -> Catalog:
    return Catalog(models_folder(cfg))


def render_one(cfg: GenConfig, index: int):
    """Scene `index` of this config, in memory (a pure function of both)."""
    from .shelf_scene import load_assets, render_scene, sample_layout

    catalog = _catalog(cfg)
    env, clutter = cfg.scene_kind(index)
    layout = sample_layout(index, cfg.seed, env, clutter, catalog, cfg.duplicate_p, cfg.lean_p)
    assets = load_assets([p.obj_id for p in layout.placements], catalog, cfg.use_scans)
    scene = render_scene(layout, index, cfg.seed, catalog, assets, cfg.sensor, split=cfg.split)
    scene.extra["clutter_level"] = clutter
    return scene


_RENDERERS: dict = {}  # per process: the dataset's models, for scene_gt_info (BOP's definitions)


def dataset_renderer(out: Path):
    key = str(Path(out).resolve())
    if key not in _RENDERERS:
        _RENDERERS[key] = bop.model_renderer(Path(out) / "models")
    return _RENDERERS[key]


def write_one(cfg: GenConfig, out: Path, index: int, scene) -> None:
    renderer = dataset_renderer(out)
    executor.write_scene_atomically(out, cfg.split, index, lambda tmp: bop.write_scene(tmp, scene, renderer=renderer))


def generate_one(cfg: GenConfig, out: Path, index: int) -> None:
    """The job: scene `index` of this config, rendered and written atomically into `out`."""
    write_one(cfg, out, index, render_one(cfg, index))


def init_worker() -> None:
    from .warm import keep_warm

    keep_warm()


def write_backgrounds(folder: Path) -> None:
    """The empty shelf bins' and the tote's inner surfaces as point clouds (PLY, bin frame, meters): the
    background scans `scene_info.json` names (`background_model`)."""
    import trimesh

    from shelftote.atomic import atomic_file

    from . import bins

    folder.mkdir(parents=True, exist_ok=True)
    for env, ids in (("shelf", sorted(bins.BIN_SIZE_M)), ("tote", ["tote"])):
        for bin_id in ids:
            path = folder / bins.background_name(env, bin_id)
            if not path.is_file():
                with atomic_file(path, "wb") as f:
                    f.write(trimesh.PointCloud(bins.background_points(env, bin_id)).export(file_type="ply"))


def generate(cfg: GenConfig, out: str | Path, workers: int = 1, backend: str = "local",
             ray_address: str | None = None, overwrite: bool = False) -> dict:
    """Generate (or resume) `cfg.scenes` scenes into `out`. Returns counts and timing."""
    out = Path(out)
    from shelftote.convert import write_models

    models = models_folder(cfg)
    if models is not None and not (models / "objects").is_dir():
        raise InputError(models, "models_dir holds no objects/ folder of scans (NAME.ply)")
    run_info = {"generator": "shelftote", "version": VERSION, "config": cfg.to_json(),
                "models": None if models is None else str(models.resolve())}
    executor.prepare(out, run_info, overwrite)
    if cfg.use_scans and models is None:
        print("generators run shelftote: no scans found (`shelftote download apc2016-models`, or models_dir in "
              "the config): every product is a procedural stand-in", file=sys.stderr)
    catalog = _catalog(cfg)
    if not (out / "models" / "models_info.json").is_file():
        write_models(out / "models", catalog, list(range(1, len(catalog) + 1)))
    write_backgrounds(out / "models" / "bins")
    bop.write_dataset_info(out, f"shelftote-synthetic-seed{cfg.seed}", [cfg.split],
                           {"source": {"generator": "shelftote", "version": VERSION}, "objects": catalog.names()})
    todo = [i for i in range(cfg.scenes) if not executor.scene_done(out, cfg.split, i)]
    if workers <= 1 and backend == "local":
        # in one process, scene k is written by a background thread while scene k+1 renders
        wall = executor.run_pipelined(functools.partial(render_one, cfg), functools.partial(write_one, cfg, out),
                                      todo, initializer=init_worker)
    else:
        wall = executor.run(functools.partial(generate_one, cfg, out), todo, workers, backend, ray_address,
                            initializer=init_worker)
    bop.write_bop_extras(out)
    return {"scenes": cfg.scenes, "generated": len(todo), "skipped": cfg.scenes - len(todo), "wall_s": wall,
            "out": str(out)}


# the mini benchmark is the same on every machine: procedural products (no download needed)
MINIBENCH = GenConfig(scenes=6, seed=2016, split="test", use_scans=False,
                      plan=(("shelf", "1-3"), ("shelf", "4-5"), ("shelf", "6+"),
                            ("tote", "1-3"), ("tote", "4-5"), ("tote", "6+")))


class ShelfToteGenerator(Generator):
    """Shelf&Tote scenes: shelf bins and the tote, 15 / 18 RGB-D views, poses, masks, occlusion."""

    summary = "Shelf&Tote multi-view RGB-D scenes with 6D poses, masks and occlusion (canonical format)"
    needs_render = True
    version = VERSION

    @staticmethod
    def describe() -> str:
        return (f"shelftote: {ShelfToteGenerator.summary}.\n\nThe config (YAML for --config; these are the defaults):"
                f"\n\n{executor.config_yaml(GenConfig())}\nOutput: a canonical dataset (BOP scenewise + "
                "scene_info.json), one folder per scene index, manifest/ with file hashes; re-running the same command "
                "resumes.")

    @staticmethod
    def parse(argv: list[str]):
        """The arguments and config checked; returns the generation to run (nothing rendered yet)."""
        p = argparse.ArgumentParser(prog="generators run shelftote")
        p.add_argument("--scenes", type=argtypes.count, help="scenes to generate (default: the config's)")
        p.add_argument("--seed", type=argtypes.seed, help="same seed, same bytes (default: the config's)")
        executor.add_run_options(p)
        p.add_argument("--config", help="YAML file with config keys (see `generators describe shelftote`)")
        p.add_argument("--split", type=argtypes.split_name, help="split the scenes go to (default: the config's)")
        a = p.parse_args(argv)
        cfg = config_from(a.config, {"scenes": a.scenes, "seed": a.seed, "split": a.split})
        return functools.partial(generate, cfg, a.out, a.workers, a.backend, a.ray_address, a.overwrite)

    @staticmethod
    def make_minibench(dest: Path) -> None:
        """Generate the mini benchmark into `dest` in a child process (SAPIEN stays out of the caller)."""
        import subprocess
        import sys

        from shelftote.doctor import VULKAN_HELP, vulkan_status

        ok, detail = vulkan_status()
        if not ok:
            raise InputError(None, f"the mini benchmark is rendered with SAPIEN, which found no Vulkan device "
                                   f"({detail}); {VULKAN_HELP}; or pass --dataset")
        print(f"generating the embedded mini benchmark into {dest} (about half a minute)", file=sys.stderr)
        p = subprocess.run([sys.executable, "-m", "generators.shelftote_gen", "--minibench", str(dest)])
        if p.returncode != 0:
            raise InputError(dest, f"mini benchmark generation failed (exit {p.returncode})")


def _minibench_main(dest: str) -> int:
    import os
    import shutil
    import sys

    # generated beside `dest` (resumable) and renamed into place when complete: a killed run never leaves a
    # mini benchmark that looks finished; an older one at `dest` is replaced only then
    dest = Path(dest)
    partial = dest.with_name(dest.name + ".partial")
    r = generate(MINIBENCH, partial, workers=1)
    if dest.exists():
        shutil.rmtree(dest)
    partial.rename(dest)
    print(f"mini benchmark: {r['scenes']} scenes in {r['wall_s']:.0f} s -> {dest}", file=sys.stderr)
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    import sys

    if len(sys.argv) == 3 and sys.argv[1] == "--minibench":
        _minibench_main(sys.argv[2])
    print("usage: python -m generators.shelftote_gen --minibench DEST", file=sys.stderr)
    sys.exit(2)
