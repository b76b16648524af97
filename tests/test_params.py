"""Parameters declared once (shelftote/params.py): every task's options of `shelftote eval` and `shelftote score`
are made from its dataclasses, parsed back into them, and recorded in results.json."""

import argparse
import dataclasses
from dataclasses import dataclass

import pytest

from shelftote import argtypes, params


@dataclass
class Example(params.EvalParams):
    runs: int | None = params.option(None, "runs per case", parse=argtypes.count)
    cases: str = params.option("challenging", "which cases", choices=("challenging", "random-10"))
    drag: bool = params.option(False, "air drag")


def _parser(cls=Example, skip=()):
    p = argparse.ArgumentParser(exit_on_error=False)
    params.add_arguments(p, cls, skip)
    return p


def test_fields_become_options_and_come_back():
    a = _parser().parse_args(["--runs", "3", "--drag", "--dataset", "d"])
    got = params.of(Example, a)
    assert got == Example(dataset="d", runs=3, drag=True)
    assert params.to_json(got, skip=params.EVAL_COMMON) == {"runs": 3, "cases": "challenging", "drag": True}


def test_the_option_types_check_the_values(capsys):
    for argv in (["--runs", "0"], ["--cases", "nope"], ["--split", "../x"]):
        with pytest.raises((SystemExit, argparse.ArgumentError)):
            _parser().parse_args(argv)


def test_an_option_needs_help_and_a_field_needs_option():
    with pytest.raises(TypeError, match="help"):
        params.option(1)

    @dataclass
    class Bare:
        n: int = 1

    with pytest.raises(TypeError, match="Bare.n is not declared with params.option"):
        _parser(Bare)


def test_every_task_declares_its_options_with_help():
    from eval import tasks

    for name in tasks.names():
        task = tasks.get(name)
        assert issubclass(task.Params, params.EvalParams)
        for cls in (task.Params, task.ScoreParams):
            for f in dataclasses.fields(cls):
                assert f.metadata.get("help"), (name, cls.__name__, f.name)


def test_the_eval_command_is_made_from_the_task_parameters():
    from eval import cli, tasks

    for name in tasks.names():
        task = tasks.get(name)
        flags = {s for a in cli.eval_parser(tasks.names(), task)._actions for s in a.option_strings}
        assert {params.flag_of(n) for n in params.names(task.Params)} <= flags, name
