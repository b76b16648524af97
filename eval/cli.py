"""`shelftote eval` and `shelftote score` (registered through the entry-point group `shelftote.commands`): argument
parsing only; each task's work is its module's, found in the task registry (eval/tasks.py)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from shelftote import argtypes, params


def score_main(argv: list[str]) -> int:
    from . import tasks
    from .report import json_safe

    p = argparse.ArgumentParser(prog="shelftote score", description="Score prediction files; prints one JSON "
                                "object (NaN as null).")
    sub = p.add_subparsers(dest="task", required=True)
    for name in tasks.names():
        task = tasks.get(name)
        params.add_arguments(sub.add_parser(name, help=task.title.replace("%", "%%")), task.ScoreParams)
    a = p.parse_args(argv)
    task = tasks.get(a.task)
    print(json.dumps(json_safe(task.score(params.of(task.ScoreParams, a)))))
    return 0


def eval_parser(task_names: list[str], task=None) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="shelftote eval", description="Run (--method) or score (--predictions) a "
                                "method on a benchmark; prints the thesis-shaped table; --out gets results.json, "
                                "the raw predictions and report.html.")
    p.add_argument("--task", required=True, choices=task_names)
    p.add_argument("--dataset", help=(task.dataset_help if task else "the task's dataset") +
                   "; default: the task's embedded mini benchmark where it has one")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--method", help="registered name, module:attr or path/to/file.py; several, comma separated, "
                                    "share one table (e.g. a method and its ablations)")
    g.add_argument("--predictions", help="a prediction file/folder in the documented format")
    params.add_arguments(p, params.EvalParams, skip=("dataset", "predictions"))
    p.add_argument("--out", help="output folder (one subfolder per method when there are several)")
    p.add_argument("--no-thesis", action="store_true", help="leave the thesis's rows out of the printed table "
                                                            "(report.html always has them)")
    p.add_argument("--width", type=argtypes.columns, default=100, help="terminal table width in columns")
    if task is not None:
        params.add_arguments(p, task.Params, skip=params.EVAL_COMMON)
    return p


def parse_eval_args(argv: list[str]):
    """(task object, the parsed arguments, the task's parameters) of `shelftote eval ARGV`, the dataset resolved
    to the task's default."""
    from . import tasks

    names = tasks.names()
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--task", choices=names)
    known, _ = pre.parse_known_args(argv)
    task = tasks.get(known.task) if known.task else None
    a = eval_parser(names, task).parse_args(argv)
    task = task or tasks.get(a.task)
    par = params.of(task.Params, a)
    if par.dataset is None:
        par.dataset = str(task.default_dataset(par))
    return task, a, par


def eval_main(argv: list[str]) -> int:
    from . import methods, report

    task, a, par = parse_eval_args(argv)
    specs = [m for m in a.method.split(",") if m] if a.method else [None]
    loaded = [methods.load(m, a.task) for m in specs] if a.method else [None]  # check them all before running any
    results = []
    for method in loaded:
        out = Path(a.out) if a.out else None
        if out and len(specs) > 1:
            out = out / method.name
        r = evaluate_one(task, par, method, out)
        results.append((r.method, r.result))
    report.print_tables(task, results, width=a.width, thesis=not a.no_thesis)
    if a.out:
        print(f"wrote {a.out}", file=sys.stderr)
    return 0


def evaluate_one(task, par, method, out):
    """Run one method (or score `par.predictions` when `method` is None) on `task` with its parameters `par` (a
    `task.Params`); results.json and report.html into `out` when given. Returns an `eval.api.Result`."""
    from shelftote.errors import InputError

    created = bool(out) and not out.exists()
    if out:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise InputError(out, f"cannot create the output folder ({e.strerror or e})") from None
    try:
        return _evaluate_into(task, par, method, out)
    except BaseException:
        if created and out.is_dir() and not any(out.iterdir()):  # made for this run and nothing in it yet
            out.rmdir()
        raise


def weights_used(method) -> list[str]:
    """The checkpoint files a method has loaded (its `weights()`, shelftote.protocol), so that results.json says
    whether the user's weights or a shipped reference model ran."""
    from shelftote import protocol

    paths = {Path(p) for p in protocol.optional(method, "weights")()}
    return sorted(str(p.resolve()) for p in paths if p.is_file())


def _threads() -> int:
    """The CPU threads the numbers were computed with (torch's, where a method used torch)."""
    import os

    torch = sys.modules.get("torch")
    return int(torch.get_num_threads()) if torch is not None else int(os.environ.get("OMP_NUM_THREADS") or
                                                                       os.cpu_count() or 1)


def _evaluate_into(task, a, method, out):
    """`a`: the task's parameters (a `task.Params`)."""
    from shelftote import machine
    from shelftote.hashing import file_sha256, tree_sha256

    from . import report, tasks
    from .api import Result

    label = method.name if method else Path(a.predictions).name
    t0 = time.perf_counter()
    from shelftote import protocol

    simulated = protocol.optional(task, "simulated")
    meta = {"task": task.name, "dataset": a.dataset if simulated else str(Path(a.dataset).resolve())}
    if not simulated:  # a simulated task's episodes are its environment's, not a split's
        meta["split"] = a.split
    meta["method"] = label
    if a.predictions:
        meta["predictions"] = a.predictions
    own = params.to_json(a, skip=params.EVAL_COMMON)
    if own:
        meta["params"] = own
    result = protocol.evaluate(task, a, method, out)
    if "dataset_sha256" in result:
        meta["dataset_sha256"] = result.pop("dataset_sha256")
    meta["wall_s"] = round(time.perf_counter() - t0, 3)
    weights = weights_used(method) if method is not None else []
    if weights:
        meta["weights"] = weights
        meta["weights_sha256"] = {w: file_sha256(w) for w in weights}
    if not simulated:  # what the numbers were measured on: every file of the dataset, images included
        content = tree_sha256(a.dataset)
        meta["dataset_content_sha256"] = content["sha256"]
        meta["dataset_files"], meta["dataset_bytes"] = content["files"], content["bytes"]
    meta["threads"] = _threads()
    meta["versions"] = tasks.versions()
    meta["machine"] = machine.describe()  # what the bytes of generated data and the floats depend on
    if out:
        report.write_json(out / "results.json", {"result": result, "config": meta})
        report.write_html(out / "report.html", task, result, label,
                          {k: v for k, v in meta.items() if k != "versions"}
                          | {"versions": ", ".join(f"{k} {v}" for k, v in meta["versions"].items()),
                             "machine": machine.summary(meta["machine"])})
    return Result(task.name, label, result, meta, out)
