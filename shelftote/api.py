"""The Python API: `shelftote.evaluate`, `shelftote.train` and `shelftote.generate`, the same work as `shelftote
eval`, `shelftote train` and `generators run`, in the calling process and returning what they made instead of
printing it. Parameters are the commands' options by their Python names (`max_actions=20` for `--max-actions 20`,
`no_bop=True` for the flag `--no-bop`) and pass through the commands' own parsers, so both accept the same values.

The core imports none of the other packages: each function is found through the entry-point group
`shelftote.api`, as the CLI finds its subcommands through `shelftote.commands`.

    import shelftote
    r = shelftote.evaluate("push-grasp", "vpg", cases="challenging", runs=3, out="results/vpg")
    r.result["completion"]
    shelftote.train("push-grasp", method="vpg", steps=2500)
    shelftote.generate("affordance", scenes=20, out="aff")"""

from __future__ import annotations

import importlib.metadata as md

from .errors import InputError

GROUP = "shelftote.api"


def argv_of(params: dict) -> list[str]:
    """Command-line arguments of keyword parameters: `a_b=v` -> `--a-b v`; True -> the flag alone; False and None
    -> left out; a list or tuple -> comma separated."""
    argv = []
    for k, v in params.items():
        flag = "--" + k.replace("_", "-")
        if v is None or v is False:
            continue
        if v is True:
            argv.append(flag)
        elif isinstance(v, (list, tuple)):
            argv += [flag, ",".join(map(str, v))]
        else:
            argv += [flag, str(v)]
    return argv


def parsed(parse, argv: list[str]):
    """`parse(argv)` (a command's argument parsing), with argparse's refusal (which prints and exits) raised as
    one InputError line instead, as an API caller expects."""
    import contextlib
    import io

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return parse(argv)
    except SystemExit as e:
        if e.code in (0, None):
            raise
        lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
        msg = lines[-1].split("error: ", 1)[-1] if lines else f"invalid arguments {argv}"
        raise InputError(None, msg) from None


def _entry(name: str):
    eps = {ep.name: ep for ep in md.entry_points(group=GROUP)}
    if name not in eps:
        raise InputError(None, f"shelftote.{name} is not installed (the entry point {GROUP}:{name} is missing)")
    return eps[name].load()


def evaluate(task: str, method=None, **params):
    """`shelftote eval --task TASK --method METHOD ...` -> `eval.api.Result` (result, config, out). `method`: a
    registered name, `module:attr`, a `.py` file, or a method object; `predictions=` scores files instead."""
    return _entry("evaluate")(task, method, **params)


def train(what: str, **params) -> dict:
    """`shelftote train WHAT ...` -> its summary (out, wall_s, and what was trained)."""
    return _entry("train")(what, **params)


def generate(name: str, **params):
    """`generators run NAME ...` -> the output folder."""
    return _entry("generate")(name, **params)
