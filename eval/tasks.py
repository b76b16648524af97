"""The evaluation's tasks, one module each, found through one registry: the entry-point group `shelftote.tasks`
(pyproject.toml), so that a new benchmark adds a module and a line there, not a branch in the CLI.

A task follows `shelftote.protocol.Task` (checked when it is loaded):

- `name`, `title` (its table's title), `dataset_help`;
- `Params` and `ScoreParams`: dataclasses of its options of `shelftote eval` (a subclass of
  shelftote.params.EvalParams) and of `shelftote score TASK`, from which the CLI makes its options;
- `default_dataset(params)`: the dataset when `--dataset` is not given (the embedded mini benchmark), or raise
  InputError;
- `run(params, method, out)`, `match(params, run)`, `accumulate(params, matched)`, `summarize(params,
  accumulated)` -> result dict: the phases that `shelftote.protocol.evaluate` runs in order (cocoeval's
  evaluate, accumulate and summarize after the run); `run` writes the raw predictions under `out` when given;
- `score(params)` -> dict: `shelftote score TASK` on prediction files;
- `table(result, label)` -> (column titles, [(row name, values)]): our rows, then the thesis's, named
  "thesis: ...";
- `plots(result, label)` -> [(caption, base64 PNG)] and `html_extra(result)` -> HTML for report.html.

Methods name the task they are for (`task = "pose"`, eval/methods.py)."""

from __future__ import annotations

import importlib.metadata as md

from shelftote import protocol
from shelftote.errors import InputError

GROUP = "shelftote.tasks"


def registered() -> dict[str, md.EntryPoint]:
    return {ep.name: ep for ep in md.entry_points(group=GROUP)}


def names() -> list[str]:
    return sorted(registered())


def get(name: str):
    reg = registered()
    if name not in reg:
        raise InputError(None, f"unknown task {name!r}; tasks: {', '.join(sorted(reg)) or 'none'}")
    try:
        cls = reg[name].load()
    except ImportError as e:
        raise InputError(None, f"task {name!r} cannot be loaded ({e}); is its extra installed?") from None
    task = cls()
    protocol.check(task, protocol.Task, f"task {name!r} ({reg[name].value})")
    return task


def versions() -> dict:
    """Versions of Python and the packages a result depends on, for results.json."""
    import platform

    out = {"python": platform.python_version()}
    for p in ("shelftote", "numpy", "scipy", "opencv-python-headless", "open3d", "torch", "sapien", "mani-skill",
              "gymnasium", "coacd", "pycocotools"):
        try:
            out[p] = md.version(p)
        except md.PackageNotFoundError:
            pass
    return out
