"""The evaluation from Python: `shelftote.evaluate(task, method, **params)` (this module's `evaluate`, reached
through the entry-point group `shelftote.api`; shelftote/api.py says how parameters map to options), what
`shelftote eval` and every benchmark script call. The API and the CLI accept the same values and give the same
results.json. `method` is a registered name, `module:attr`, a `.py` file, or a method object itself (an
instance with `task` and `predict` or `act`: the in-process way to evaluate a model in hand)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass
class Result:
    """One evaluation: results.json's `result` and `config`, and where they were written (None: not written)."""

    task: str
    method: str
    result: dict
    config: dict
    out: Path | None = None


def evaluate(task: str, method=None, *, predictions: str | Path | None = None, out: str | Path | None = None,
             **params) -> Result:
    """Run `method` on `task` (or score the prediction files `predictions`), as `shelftote eval` does; results.json
    and report.html into `out` when given."""
    from shelftote.api import argv_of

    from . import methods
    from .cli import evaluate_one, parse_eval_args

    obj = None if method is None or isinstance(method, (str, Path)) else method
    spec = None if method is None else "<object>" if obj is not None else str(method)
    argv = ["--task", task] + argv_of({"method": spec, "predictions": predictions, "out": out, **params})
    from shelftote.api import parsed

    task_obj, _, par = parsed(parse_eval_args, argv)
    if obj is not None:
        if getattr(obj, "task", None) != task:
            from shelftote.errors import InputError

            raise InputError(None, f"method {type(obj).__name__} is for task {getattr(obj, 'task', None)!r}, not {task!r}")
        from shelftote import protocol

        protocol.check(obj, protocol.protocol_of(task), f"method {type(obj).__name__}")
        if not getattr(obj, "name", None):
            obj.name = type(obj).__name__
        loaded = obj
    else:
        loaded = methods.load(spec, task) if spec else None
    return evaluate_one(task_obj, par, loaded, Path(out) if out else None)
