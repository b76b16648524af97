"""The method protocol and registry.

A method is a class with a `task` attribute and a `predict` method (`act` for push-grasp and throw); `name` is
optional. One class per task:

- `task = "pose"`: `predict(scene: shelftote.scene.Scene, models: dict[int, (vertices_m, faces)])` ->
  list of `(obj_id, obj_to_world 4x4 in meters, score)`, one per object instance it finds (world frame).
- `task = "segmentation"`: `predict(scene)` -> `(confidences, thresholds)`: confidences
  `{im_id: {obj_id: HxW float in [0, 1]}}` for the scene's objects, thresholds `{obj_id: float}`
  (a pixel belongs to the object where confidence > threshold, the APC 2016 protocol).
- `task = "suction"`: `predict(sample)` -> HxW float in [0, 1]; `sample` has `color`, `depth_m`, `bg_color`,
  `bg_depth_m`, `intrinsics`.
- `task = "grasp"`: `predict(sample)` -> 16xHxW float in [0, 1] (rotation r = r * 22.5 degrees); `sample`
  has `color` and `height_m` (a heightmap).
- `task = "recognition"`: `predict(episode)` -> `(scores, novelty)`: one score per candidate (higher = more
  similar) and a novelty score (higher = more likely an object not seen in training); `episode` has
  `query` (HxWx3), `candidates` (per candidate, a list of its HxWx3 product images: several views) and
  `candidate_ids` (the candidates' object ids, as a picking system knows which products it was trained on).
  Only val and test episodes are run; train episodes are for `shelftote train recognition`.
- `task = "push-grasp"` (a policy that acts, eval/task_push_grasp.py): `reset(case)` before each run (`case`:
  {"name", "n_objects", "run", "seed"}); `act(obs)` -> `(primitive, rotation, y, x)`: primitive 0 push or 1 grasp,
  rotation 0-15 (r x 22.5 degrees in the workspace's x-y plane), (y, x) a pixel of the 224 x 224 heightmap `obs`
  ({"color": uint8 RGB, "depth": float32 heights in m}); `observe(transition)` after each action, with "obs",
  "action", "reward", "next_obs", "done", "grasp_success", "changed" (so that a method can learn at test time).
- `task = "throw"` (eval/task_throw.py): `reset(info)` before each object set (`info`: {"objects", "boxes",
  "seed"}); `act(obs)` -> `(rotation, y, x, release_speed)`: a top-down grasp at pixel (y, x) of the 140 x 180
  heightmap at rotation r x 22.5 degrees, then a throw at `release_speed` m/s (45 degrees up, towards
  `obs["target"]`, the target box's opening); `obs` has "color", "depth", "target_box", "target";
  `observe(transition)` after each step ({"obs", "action", "next_obs", "info"}).

Methods are found by `--method` as: a name registered in the entry-point group `shelftote.methods`, or in
a table of methods named in `shelftote.method_tables` (a benchmark's policies: `baselines.vpg.POLICIES`,
`baselines.tossing.POLICIES`; `shelftote methods` lists them all), `module:attr`, or `path/to/file.py` (the file's `METHOD`, or its only class
with a `task`). The class is instantiated without arguments.
"""

from __future__ import annotations

import importlib
import importlib.metadata as md
import importlib.util
import inspect
from pathlib import Path

from shelftote import protocol
from shelftote.errors import InputError

GROUP = "shelftote.methods"
TABLES = "shelftote.method_tables"  # an entry names a {name: class} table of methods (a benchmark's policies)


class _TableEntry:
    """A method listed in a registered table, loaded like an entry point."""

    def __init__(self, name: str, cls):
        self.name, self._cls = name, cls

    def load(self):
        return self._cls


def registered() -> dict[str, md.EntryPoint | _TableEntry]:
    """Every registered method by name: the entries of `shelftote.methods`, and the methods of each table named
    in `shelftote.method_tables` (a table that fails to load is left out; `shelftote methods` says why)."""
    return _registry()[0]


def _registry() -> tuple[dict, dict[str, str]]:
    """(every registered method by name, {table entry: why} for the method tables that fail to load)."""
    reg: dict = {ep.name: ep for ep in md.entry_points(group=GROUP)}
    broken = {}
    for ep in md.entry_points(group=TABLES):
        try:
            table = ep.load()
        except Exception as e:  # noqa: BLE001  (a broken plug-in should not hide the others)
            broken[ep.name] = f"{type(e).__name__}: {e}"
            continue
        for name, cls in table.items():
            reg.setdefault(name, _TableEntry(name, cls))
    return reg, broken


def _from_file(path: Path):
    spec = importlib.util.spec_from_file_location(f"shelftote_method_{path.stem}", path)
    if spec is None or spec.loader is None:
        raise InputError(path, "cannot be imported as a Python module")
    mod = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(mod)
    except Exception as e:  # the user's file: report, don't crash
        raise InputError(path, f"importing it failed: {type(e).__name__}: {e}") from None
    if hasattr(mod, "METHOD"):
        return mod.METHOD
    classes = [c for _, c in inspect.getmembers(mod, inspect.isclass)
               if c.__module__ == mod.__name__ and hasattr(c, "task") and (hasattr(c, "predict") or hasattr(c, "act"))]
    if len(classes) != 1:
        raise InputError(path, f"expected METHOD or exactly one class with task and predict (or act), found {len(classes)}")
    return classes[0]


def load(spec: str, task: str):
    """Instantiate the method named by `spec` and check that it is for `task`."""
    if spec.endswith(".py"):
        obj = _from_file(Path(spec))
    elif ":" in spec:
        mod_name, attr = spec.split(":", 1)
        try:
            obj = getattr(importlib.import_module(mod_name), attr)
        except (ImportError, AttributeError) as e:
            raise InputError(None, f"--method {spec}: {e}") from None
    else:
        reg = registered()
        if spec not in reg:
            raise InputError(None, f"unknown method {spec!r}; registered: {', '.join(sorted(reg)) or 'none'} "
                                   "(or give module:attr or path/to/file.py)")
        obj = reg[spec].load()
    try:
        method = obj() if inspect.isclass(obj) else obj
    except Exception as e:  # the user's class: report, don't crash
        raise InputError(None, f"--method {spec}: creating it failed: {type(e).__name__}: {e}") from None
    if getattr(method, "task", None) != task:
        raise InputError(None, f"method {spec!r} is for task {getattr(method, 'task', None)!r}, not {task!r}")
    protocol.check(method, protocol.protocol_of(task), f"method {spec!r}")
    if not getattr(method, "name", None):
        method.name = spec
    return method


def call(method, what: str, where: str, *args):
    """`method.what(*args)`; anything the user's method raises becomes one line naming the method and `where`
    (the scene, image, episode, case, run or step), not a traceback (SHELFTOTE_DEBUG=1 keeps the traceback)."""
    import os

    try:
        return getattr(method, what)(*args)
    except InputError:
        raise
    except Exception as e:
        if os.environ.get("SHELFTOTE_DEBUG", "") not in ("", "0"):
            raise
        raise InputError(None, f"method {method.name!r}, {where}: {what} failed: {type(e).__name__}: {e}") from None


def methods_main(argv: list[str]) -> int:
    reg, broken = _registry()
    if not reg:
        print("no methods registered")
    w = max([22, *(len(n) for n in reg), *(len(e) + 8 for e in broken)])  # the name column fits the longest
    for entry, why in broken.items():
        print(f"{'(' + entry + ' table)':<{w}} {'?':<13} (fails to load: {why})")
    for name in sorted(reg):
        try:
            cls = reg[name].load()
            task = getattr(cls, "task", "?")
            doc = (inspect.getdoc(cls) or "").splitlines()[0:1]
            weights = _weights_line(cls)
        except Exception as e:  # noqa: BLE001  (a broken plugin should not hide the others)
            task, doc, weights = "?", [f"(fails to load: {e})"], ""
        print(f"{name:<{w}} {task:<13} {doc[0] if doc else ''}")
        if weights:
            print(f"{'':<{w + 14}} weights: {weights}")
    return 0


def _weights_line(cls) -> str:
    """Which weights a method would load: the user's own, the shipped reference model, or none yet."""
    from pathlib import Path

    from shelftote import protocol

    try:
        paths = [Path(p) for p in protocol.optional(cls(), "weights")()]
    except Exception:  # noqa: BLE001  (constructing it failed: say nothing rather than stop the listing)
        return ""
    ref = Path(__file__).resolve().parents[1] / "baselines" / "reference_models"
    out = []
    for p in paths:
        if not p.is_file():
            out.append(f"none yet ({p}; `shelftote train`)")
        elif ref in p.resolve().parents:
            out.append(f"the shipped reference model {p.parent.name}")
        else:
            out.append(f"yours, {p}")
    return "; ".join(out)
