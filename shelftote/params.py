"""Parameters declared once, as dataclasses: each field is one command-line option, with its default, its help
and the argument type that checks it (shelftote/argtypes.py). `add_arguments` makes a parser's options from the
fields, `of` builds the dataclass from what the parser read, so the CLI, the Python API (which passes through the
same parser) and results.json (`asdict`) name the same parameters the same way.

    @dataclass
    class Params(EvalParams):
        runs: int | None = option(None, "runs per case", parse=argtypes.count)
        drag: bool = option(False, "quadratic air drag")          # a bool field is a flag: --drag

A field `a_b` is the option `--a-b`; a bool field defaulting to False is a flag (`store_true`); `choices` and
`required` are argparse's; a number needs `parse` (a checking type of shelftote/argtypes.py), as every numeric
option does."""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field

from . import argtypes


def option(default=None, help: str = "", *, parse=None, choices=None, required: bool = False, metavar=None):
    """A dataclass field that is also a command-line option (`help` is required: every option says what it is)."""
    if not help:
        raise TypeError("an option needs its help text")
    return field(default=default, metadata={"help": help, "parse": parse, "choices": choices,
                                            "required": required, "metavar": metavar})


def flag_of(name: str) -> str:
    return "--" + name.replace("_", "-")


def add_arguments(parser, cls, skip=()) -> None:
    """One option of `parser` per field of the dataclass `cls` (those named in `skip` left out)."""
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        m = f.metadata
        if "help" not in m:
            raise TypeError(f"{cls.__name__}.{f.name} is not declared with params.option")
        if f.default is False and m["parse"] is None:
            parser.add_argument(flag_of(f.name), action="store_true", help=m["help"])
            continue
        if m["parse"] is None and m["choices"] is None and re.search(r"\b(int|float)\b", str(f.type)):
            raise TypeError(f"{cls.__name__}.{f.name} is a number without its checking type (parse=argtypes...)")
        kw = {"help": m["help"], "default": f.default}
        for k, v in (("type", m["parse"]), ("choices", m["choices"]), ("metavar", m["metavar"])):
            if v is not None:
                kw[k] = v
        if m["required"]:
            kw["required"] = True
            kw.pop("default")
        parser.add_argument(flag_of(f.name), **kw)


def of(cls, namespace):
    """The dataclass `cls` with the fields read from an argparse namespace."""
    return cls(**{f.name: getattr(namespace, f.name) for f in dataclasses.fields(cls)})


def names(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def to_json(params, skip=()) -> dict:
    """The fields of `params` as JSON values (results.json's `params`)."""
    return {k: v for k, v in dataclasses.asdict(params).items() if k not in skip}


@dataclass
class EvalParams:
    """What `shelftote eval` gives every task; a task's `Params` subclasses it with its own options. `predictions`
    is set where prediction files are scored instead of a method run."""

    dataset: str | None = option(None, "the task's dataset; default: the task's embedded mini benchmark where it "
                                       "has one")
    split: str = option("test", "which split of the dataset", parse=argtypes.split_name)
    predictions: str | None = option(None, "a prediction file/folder in the documented format")
    regenerate: bool = option(False, "regenerate the embedded mini benchmark first")


EVAL_COMMON = tuple(names(EvalParams))
