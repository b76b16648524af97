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


def test_a_number_without_its_checking_type_is_refused():
    @dataclass
    class Bare:
        steps: int = params.option(10, "steps")

    with pytest.raises(TypeError, match="Bare.steps is a number without its checking type"):
        _parser(Bare)


def test_the_train_commands_options_are_their_dataclasses():
    """`shelftote train WHAT`'s options are the fields of its dataclass, each with help, parsed back into it."""
    from baselines import train_cli

    p = train_cli.parser()
    for what, (cls, _) in train_cli.COMMANDS.items():
        sub = p._subparsers._group_actions[0].choices[what]
        flags = {a.dest for a in sub._actions if a.dest != "help"}
        assert flags == set(params.names(cls)), what
        assert all(a.help for a in sub._actions), what
    what, a = train_cli._params(p.parse_args(["push-grasp", "--method", "vpg", "--steps", "5",
                                              "--heuristic-bootstrap"]))
    assert what == "push-grasp" and isinstance(a, train_cli.PushGraspTrain)
    assert a.steps == 5 and a.heuristic_bootstrap and a.objects == 10
    with pytest.raises(SystemExit):
        p.parse_args(["throw", "--method", "physics-only"])  # --steps is required
