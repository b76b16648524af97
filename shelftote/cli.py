"""The `shelftote` command line. A thin layer: each subcommand imports its library code lazily, so
`shelftote --help` is instant and never loads SAPIEN, torch or open3d."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import argtypes
from .errors import InputError, exit_status


def _cmd_info(a) -> int:
    from .bop import Dataset

    s = Dataset(a.dataset).summary()
    if a.json:
        print(json.dumps(s))
        return 0
    print(f"{s['name']}  ({s['root']})")
    for split, c in s["splits"].items():
        print(f"  {split:>6}: {c['scenes']} scenes, {c['frames']} frames")
    print(f"  scenes {s['scenes']}, frames {s['frames']}, object instances {s['objects']}, "
          f"distinct objects {len(s['object_ids'])}, models {s['models']}")
    print("  environments: " + ", ".join(f"{k} {v}" for k, v in sorted(s["environments"].items())))
    print("  venues: " + ", ".join(f"{k} {v}" for k, v in sorted(s["venues"].items())))
    if s["posed"]:
        print(f"  ground truth: {s['posed']} of {s['objects']} object instances posed")
    else:
        why = s["ground_truth_note"] or "no object has a pose"
        print(f"  ground truth: none ({why}); pose evaluation needs it")
    return 0


def _cmd_convert(a) -> int:
    from . import convert

    if a.format == "apc2016":
        calib = False if a.no_calibration else (Path(a.calibration) if a.calibration else True)
        venue, names = a.venue, None
        if venue is None:
            from . import registry

            rec = registry.recognise(a.src, "apc2016")
            if rec is not None:  # a copy of a registered dataset: its own venue and scene names, as download does
                venue, names = rec.convert_options.get("venue"), rec.convert_options.get("scene_names")
                print(f"note: {a.src} holds the registered dataset {rec.name}: converted as `shelftote download "
                      f"{rec.name}` converts it (venue {venue}; " + ", ".join(f"{k} named {v}" for k, v in names.items())
                      + ")", file=sys.stderr)
        r = convert.convert_apc2016(a.src, a.dest, models_dir=a.models, venue=venue, calibration=calib,
                                    overwrite=a.overwrite, labels=a.labels, objects=a.objects, scene_names=names)
        gt = (f"{r['posed']} posed object instances from {r['labels']}" if r["labels"] else
              "no labels.mat found: no ground-truth poses")
        print(f"converted {r['scenes']} scenes, {r['frames']} frames, {r['objects']} objects ({gt}) -> {r['dest']}")
        if r["label_scenes_not_found"]:
            print(f"note: labels.mat names {len(r['label_scenes_not_found'])} scenes that were not converted, e.g. "
                  f"{r['label_scenes_not_found'][0]!r}", file=sys.stderr)
    elif a.format == "arc2017-image-matching":
        r = convert.convert_arc2017_image_matching(a.src, a.dest, val_fraction=a.val_fraction, overwrite=a.overwrite,
                                                   train_products_as_candidates=a.with_train_products)
        print(f"converted {r['classes']} classes ({r['known']} known, {r['novel']} novel), {r['train_images']} "
              f"training images, {r['episodes']} episodes ({r['val']} val, {r['test']} test) -> {r['dest']}")
    else:
        r = convert.convert_apc2016_predictions(a.src, a.dest, dataset=a.dataset)
        lo = r["left_out"]
        left = (f"; left out {lo['predictions']} predictions of {lo['scenes']} scenes not in {a.dataset}"
                if lo["scenes"] else "")
        print(f"converted {r['predictions']} predictions over {r['scenes']} scenes -> {r['out']}{left}")
    return 0


def heightmap_preview(color, height):
    """The color heightmap beside its heights (viridis, 0 to the 99th percentile of the objects' heights)."""
    import cv2
    import numpy as np

    top = float(np.percentile(height[height > 0], 99)) if (height > 0).any() else 0.1
    h = (np.clip(height / max(top, 1e-3), 0, 1) * 255).astype(np.uint8)
    return np.concatenate([color, cv2.applyColorMap(h, cv2.COLORMAP_VIRIDIS)[:, :, ::-1]], 1)


def _cmd_heightmap(a) -> int:
    import numpy as np

    from . import arc2017, images
    from .atomic import atomic_dir, refuse_clobbering_inputs
    from .heightmap import HeightmapSpec, heightmap

    out = Path(a.out)
    refuse_clobbering_inputs(out, [a.capture], "writing the heightmap")
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not a.overwrite:
        raise InputError(out, "exists and is not empty; pass --overwrite to replace it")
    views, bin_pos = arc2017.read_capture(a.capture)
    color, height = heightmap(views, HeightmapSpec.arc2017(bin_pos), fill_missing=a.fill_missing)
    if not (color.any() or height.any()):
        raise InputError(Path(a.capture) / "bin-position.txt", f"no point of the capture falls in the heightmap's "
                                                               f"workspace around the bin position {bin_pos.tolist()}")
    with atomic_dir(out, overwrite=True) as tmp:
        images.write_color(tmp / "heightmap.color.png", color)
        images.write_png(tmp / "heightmap.depth.png", images.encode_deci_mm(height))
        images.write_color(tmp / "heightmap.preview.png", heightmap_preview(color, height))
    h = height[height > 0]
    print(f"{out}: heightmap {height.shape[1]}x{height.shape[0]} at 2 mm, {len(h)} pixels above the bin floor"
          + (f", heights {np.percentile(h, 5) * 100:.1f}-{np.percentile(h, 95) * 100:.1f} cm (5-95 %)" if len(h) else ""))
    return 0


def _cmd_show(a) -> int:
    from . import images
    from .bop import Dataset
    from .show import draw_frame, load_models

    ds = Dataset(a.dataset)
    split = a.split or (ds.splits()[0] if ds.splits() else None)
    if split is None or a.scene not in ds.scene_ids(split):
        raise InputError(a.dataset, f"no scene {a.scene} in split {split!r} (have {ds.scene_ids(split) if split else []})")
    scene = ds.scene(split, a.scene)
    if a.predictions:
        _use_predicted_poses(scene, a.predictions, a.min_score)
    frames = {f.im_id: f for f in scene.frames}
    im = a.frame if a.frame is not None else sorted(frames)[len(frames) // 2]
    if im not in frames:
        raise InputError(a.dataset, f"scene {a.scene} has no frame {im} (frames {min(frames)}-{max(frames)})")
    if frames[im].color is None:
        raise InputError(ds.scene_dir(split, a.scene) / "rgb" / f"{im:06d}.png", "file not found (the frame to draw)")
    models = load_models(ds, [o.obj_id for o in scene.objects if o.obj_to_world is not None])
    img = draw_frame(scene, frames[im], models)
    out = Path(a.out or f"scene{a.scene:06d}_frame{im:06d}.png")
    images.write_color(out, img)
    print(out)
    return 0


def _use_predicted_poses(scene, path, min_score: float) -> None:
    """Replace the scene's object poses by the world-frame estimates of a pose CSV."""
    import numpy as np

    from .predictions import read_pose_csv
    from .scene import ObjectInstance
    from .transforms import make

    rows, _ = read_pose_csv(path)
    sel = (rows.scene_id == scene.scene_id) & (rows.im_id == -1) & rows.has_pose() & (rows.score > min_score)
    names = {o.obj_id: o.name for o in scene.objects}
    order = sorted(np.flatnonzero(sel), key=lambda i: -rows.score[i])
    scene.objects = [ObjectInstance(int(rows.obj_id[i]), names.get(int(rows.obj_id[i]), str(rows.obj_id[i])),
                                    make(rows.R[i], rows.t_m[i])) for i in order]
    for fr in scene.frames:  # draw the estimates, not the ground truth's labels and masks
        fr.label_source, fr.mask_sources = None, {}


def _cmd_doctor(a) -> int:
    from .doctor import report

    rows, ok = report(check_vulkan=not a.no_vulkan)
    w = max(len(r[0]) for r in rows)
    for what, st, detail in rows:
        print(f"{what:<{w}}  {st:<12} {detail}")
    return 0 if ok else 1


def _cmd_download(a) -> int:
    from . import download as dl

    dest = Path(a.dest) if a.dest else dl.default_dest()
    if a.list or not a.name:
        rows = dl.listing(dest)
        for r in rows:
            size = "generated" if r["generated"] else ("?" if r["size"] is None else f"{r['size'] / 1e6:.1f} MB")
            state = "" if r["present"] is None else ("present" if r["present"] else "absent")
            print(f"{r['name']:<24} {size:>10}  {state:<8} {r['integrity'] or '':<11} {r['license']:<36} {r['title']}")
        if any(r["integrity"] == "unverified" for r in rows):
            print("unverified: no published size or hash for some files; the first download records them and "
                  "later `shelftote verify` runs check against those")
        return 0
    try:
        root = dl.download(a.name, dl.Options(dest=dest, mirror=a.mirror, timeout_s=a.timeout, retries=a.retries))
    except dl.DownloadError as e:
        print(f"shelftote: {e}", file=sys.stderr)
        return 1
    # the path to use: the converted dataset where the record converts, else the files as they came
    use = next((root / sub for sub in ("canonical", "products", "extracted", "raw") if (root / sub).is_dir()), root)
    print(use)
    print(_download_summary(root), file=sys.stderr)
    return 0


def _download_summary(root: Path) -> str:
    """One line: what the download holds, from its manifest (files, bytes, integrity, what it converted to)."""
    try:
        m = json.loads((root / "manifest.json").read_text())
    except (OSError, ValueError):
        return f"{root.name}: downloaded to {root}"
    files = m.get("files", {})
    size = sum(f.get("size", 0) for f in files.values())
    published = sum(str(f.get("integrity", "")).startswith("published") for f in files.values())
    conv = m.get("converted") or {}
    made = ", ".join(f"{v} {k}" for k, v in conv.items() if k not in ("format", "path"))
    return (f"{m.get('name', root.name)}: {len(files)} file{'s' if len(files) != 1 else ''}, {size / 1e6:.1f} MB "
            f"({'all' if published == len(files) else f'{published} of {len(files)}'} checked against published hashes"
            f"{'' if published == len(files) else ', the others recorded now'}), "
            f"{m.get('source', '')} source" + (f"; converted to {conv.get('format')}: {made}" if conv else "") +
            f"; in {root}")


def _cmd_verify(a) -> int:
    from . import download as dl

    dest = Path(a.dest) if a.dest else dl.default_dest()
    problems = dl.verify(a.name, dest)
    for p in problems:
        print(p, file=sys.stderr)
    if not problems:
        print(f"{a.name}: all files verified")
    return 1 if problems else 0


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    p = argparse.ArgumentParser(prog="shelftote", description="APC 2016 Shelf&Tote and ARC 2017 benchmarks: "
                                "data, generators, exact metrics, baselines.")
    p.add_argument("--version", action="version", version=f"shelftote {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("info", help="summarise a canonical dataset")
    s.add_argument("dataset")
    s.add_argument("--json", action="store_true", help="one JSON object")
    s.set_defaults(fn=_cmd_info)

    s = sub.add_parser("convert", help="import an original layout into the canonical format")
    s.add_argument("format", choices=["apc2016", "apc2016-predictions", "arc2017-image-matching"],
                   help="apc2016: scene folder(s) -> dataset; apc2016-predictions: predictions.mat -> pose CSV; "
                        "arc2017-image-matching: the recognition set -> products layout and 1-vs-20 episodes")
    s.add_argument("src")
    s.add_argument("dest")
    s.add_argument("--models", help="models folder with objects/NAME.ply scans (else procedural stand-ins)")
    s.add_argument("--venue", choices=["office", "warehouse", "competition"], help="when the path does not say")
    s.add_argument("--calibration", help="a cam.poses file to apply (default: found beside the scenes)")
    s.add_argument("--no-calibration", action="store_true", help="keep the recorded camera poses")
    s.add_argument("--labels", help="apc2016: the benchmark's labels.mat (default: found at the benchmark root)")
    s.add_argument("--objects", help="apc2016: the benchmark's objects.mat (default: found at the benchmark root)")
    s.add_argument("--dataset", help="apc2016-predictions: map scene names to this dataset's scene ids (rows of "
                                     "scenes it does not hold are left out)")
    s.add_argument("--val-fraction", type=argtypes.share, default=0.2,
                   help="arc2017-image-matching: share of the test images that become validation episodes, where "
                        "the known-vs-novel threshold is chosen (0: none, as the original)")
    s.add_argument("--with-train-products", action="store_true",
                   help="arc2017-image-matching: show known candidates' training product images too (the original's "
                        "evaluateModel.m shows the test product images only)")
    s.add_argument("--overwrite", action="store_true")
    s.set_defaults(fn=_cmd_convert)

    s = sub.add_parser("heightmap", help="ARC 2017 heightmap from a capture folder")
    s.add_argument("capture", help="folder with input-K.*, background-K.*, camera-K.*, bin-position.txt")
    s.add_argument("out", help="output folder (heightmap.color.png, heightmap.depth.png in 1e-4 m, "
                               "heightmap.preview.png to look at)")
    s.add_argument("--fill-missing", action="store_true", help="fill holes seen by no camera at 3 cm")
    s.add_argument("--overwrite", action="store_true", help="replace an existing, non-empty output folder")
    s.set_defaults(fn=_cmd_heightmap)

    s = sub.add_parser("show", help="draw a frame with masks, model outlines and axes")
    s.add_argument("dataset")
    s.add_argument("scene", type=argtypes.nonneg)
    s.add_argument("--split", type=argtypes.split_name)
    s.add_argument("--frame", type=argtypes.nonneg)
    s.add_argument("--out")
    s.add_argument("--predictions", help="draw the world-frame poses of this pose CSV instead of the ground truth")
    s.add_argument("--min-score", type=argtypes.finite, default=0.0, help="with --predictions: skip estimates scoring lower")
    s.set_defaults(fn=_cmd_show)

    s = sub.add_parser("download", help="fetch, verify and convert a registered dataset")
    s.add_argument("name", nargs="?")
    s.add_argument("--list", action="store_true", help="names, sizes, licenses and what is present")
    s.add_argument("--dest", help="data folder (default $SHELFTOTE_DATA or ~/.local/share/shelftote)")
    s.add_argument("--mirror", help="fetch BASE/NAME/<file> instead (file:// or http(s)://); or SHELFTOTE_MIRROR")
    s.add_argument("--timeout", type=_positive(float), default=30.0, help="seconds without data before a retry")
    s.add_argument("--retries", type=_positive(int, zero=True), default=4)
    s.set_defaults(fn=_cmd_download)

    s = sub.add_parser("verify", help="re-check a downloaded dataset")
    s.add_argument("name")
    s.add_argument("--dest")
    s.set_defaults(fn=_cmd_verify)

    s = sub.add_parser("doctor", help="check the installation and the Vulkan device")
    s.add_argument("--no-vulkan", action="store_true", help="skip the SAPIEN render probe")
    s.set_defaults(fn=_cmd_doctor)

    for ep in _plugins():
        s = sub.add_parser(ep.name, help=PLUGIN_HELP.get(ep.name, f"(from {ep.value})"), add_help=False)
        s.add_argument("args", nargs=argparse.REMAINDER)
        s.set_defaults(fn=None, plugin=ep)
    return p


# Subcommands that live in other top-level packages (eval, baselines, annotate...) register as entry points of
# this group; the core never imports them by name. Their parsers are built by the plugin itself.
PLUGIN_GROUP = "shelftote.commands"
PLUGIN_HELP = {"score": "score prediction files (pose, segmentation, suction, grasp, recognition, push-grasp, throw)",
               "eval": "run or score a method on a benchmark; tables, JSON, HTML report",
               "methods": "list the registered methods",
               "annotate": "local web tools: 6D pose annotator and affordance painter",
               "train": "train a baseline: fcn-seg, suction-fcn, grasp-fcn, recognition, push-grasp, throw",
               "export-bop-results": "pose estimates as per-image rows named for bop_toolkit (METHOD_DATASET-SPLIT.csv)",
               "predict": "run a suction, grasp or recognition method on your own images"}


def _plugins():
    import importlib.metadata as md

    return sorted(md.entry_points(group=PLUGIN_GROUP), key=lambda ep: ep.name)


def _positive(kind, zero: bool = False):
    """An argparse type: a number > 0 (>= 0 with `zero`)."""
    import argparse

    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (v >= 0 if zero else v > 0) or v != v:
            raise argparse.ArgumentTypeError(f"must be {'>= 0' if zero else '> 0'}, got {text}")
        return v

    return parse


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        plugin = {ep.name: ep for ep in _plugins()}.get(argv[0]) if argv else None
        if plugin is not None:  # its own parser takes every argument after the name
            return int(plugin.load()(argv[1:]) or 0)
        args = build_parser().parse_args(argv)
        return int(args.fn(args) or 0)
    except (InputError, OSError, KeyboardInterrupt) as e:
        return exit_status("shelftote", e)


if __name__ == "__main__":
    sys.exit(main())
