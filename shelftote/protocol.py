"""The protocols every plug-in follows, declared in one place: `Method` (a model scored on a dataset), `Policy` (a
method that acts in an environment), `Task` (a benchmark's evaluation) and `Generator` (a data generator). Each is
an abstract base class whose abstract members a plug-in must have; the other members have defaults here, so the
harness never looks a member up by name with a default of its own (`optional` reads them).

A plug-in need not subclass these (a class with the members is accepted, as pycocotools and ManiSkill accept
duck-typed inputs); `check` runs where a plug-in is registered or loaded (`eval.methods.load`, `eval.tasks.get`,
`generators`'s loader) and names the first member missing in one line.

Where each kind is registered: methods in the entry-point group `shelftote.methods` (or a table of them in
`shelftote.method_tables`), tasks in `shelftote.tasks`, generators in `shelftote.generators`, environments in
`shelftote.environments`. docs/writing-a-method.md and docs/adding-a-task.md walk through them."""

from __future__ import annotations

import abc
import dataclasses
import inspect
import json
from pathlib import Path

from .errors import InputError

INTERACTIVE_TASKS = ("push-grasp", "throw")


class Method(abc.ABC):
    """A model scored on a dataset: `task` names the task it is for; `predict(...)`'s input and output are the
    task's (eval/methods.py lists them per task)."""

    task: str = ""
    name: str = ""  # default: the name it was loaded by
    oracle_segmentation: bool = False  # pose only: keep the label images (the "gt seg" ablation)

    @abc.abstractmethod
    def predict(self, *args):
        """The task's prediction for one input."""

    def weights(self) -> list[Path]:
        """The checkpoint files this method uses: those it has loaded, or before it loads any, those it would
        (`shelftote methods` shows them; results.json records the ones that ran)."""
        return []


class Policy(abc.ABC):
    """A method that acts (push-grasp, throw): `reset(info)` before each run, `act(obs)` -> action,
    `observe(transition)` after each action (so that it can learn at test time)."""

    task: str = ""
    name: str = ""

    @abc.abstractmethod
    def reset(self, info: dict) -> None: ...

    @abc.abstractmethod
    def act(self, obs: dict): ...

    @abc.abstractmethod
    def observe(self, transition: dict) -> None: ...

    def fingerprint(self) -> str | None:
        """A hash of what the policy is (its weights): a resumed evaluation checks it scores the same policy."""
        return None

    def weights(self) -> list[Path]:
        return []


class Task(abc.ABC):
    """A benchmark's evaluation, in explicit phases as pycocotools' cocoeval has them (evaluate, accumulate,
    summarize), driven by `evaluate` below:

    1. `run(params, method, out)`: the predictions to score: `method` run on the dataset (or its environment), its
       raw predictions written under `out` when given, or, with no method, `params.predictions` read and checked;
    2. `match(params, run)`: each prediction paired with the ground truth and its errors computed, one record per
       scored item (an estimate, an image, an episode, a test run): cocoeval's `evaluate`;
    3. `accumulate(params, matched)`: the records pooled by the table's breakdowns: cocoeval's `accumulate`;
    4. `summarize(params, accumulated)` -> results.json's `result`: cocoeval's `summarize`.

    What passes between the phases is the task's own (a dataclass, a dict, an iterator where the predictions are
    too large to hold at once: the affordance maps stream from `run` into `match`, so their time is `match`'s).
    `table` shapes the result like the thesis's table.

    Its parameters are two dataclasses (shelftote/params.py), from which `shelftote eval` and `shelftote score`
    make their options: `Params`, a subclass of `params.EvalParams` with the task's own options of `shelftote
    eval` (results.json records them), and `ScoreParams`, the options of `shelftote score NAME`."""

    name: str = ""
    title: str = ""
    dataset_help: str = "the task's dataset"
    simulated: bool = False  # episodes come from an environment, not a dataset split

    @property
    @abc.abstractmethod
    def Params(self) -> type:
        """The dataclass of `shelftote eval`'s options for this task (a subclass of params.EvalParams)."""

    @property
    @abc.abstractmethod
    def ScoreParams(self) -> type:
        """The dataclass of `shelftote score NAME`'s options."""

    @abc.abstractmethod
    def default_dataset(self, params) -> Path: ...

    @abc.abstractmethod
    def run(self, params, method, out): ...

    @abc.abstractmethod
    def match(self, params, run): ...

    @abc.abstractmethod
    def accumulate(self, params, matched): ...

    @abc.abstractmethod
    def summarize(self, params, accumulated) -> dict: ...

    @abc.abstractmethod
    def score(self, params) -> dict: ...

    @abc.abstractmethod
    def table(self, result: dict, label: str): ...

    def plots(self, result: dict, label: str) -> list:
        return []

    def html_extra(self, result: dict) -> str:
        return ""


PHASES = ("run", "match", "accumulate", "summarize")


def evaluate(task, params, method, out) -> dict:
    """`task`'s phases in order (run, match, accumulate, summarize); the result gains `phase_time_s`, the seconds
    each took."""
    import time

    times, value = {}, None
    for i, phase in enumerate(PHASES):
        t0 = time.perf_counter()
        fn = getattr(task, phase)
        value = fn(params, method, out) if i == 0 else fn(params, value)
        times[phase] = time.perf_counter() - t0
    if not isinstance(value, dict):
        raise TypeError(f"task {task.name!r}: summarize must return the result dict, got {type(value).__name__}")
    value["phase_time_s"] = times
    return value


class Generator(abc.ABC):
    """A data generator: `describe()` says what it makes and its options; `parse(argv)` checks the arguments and
    the config and returns the generation to run (a callable returning the summary `generators run` prints as
    one JSON line), so that bad input is refused before anything heavy (a render probe, a SAPIEN scene) starts."""

    summary: str = ""
    needs_render: bool = True  # check for a Vulkan device before running

    @staticmethod
    @abc.abstractmethod
    def describe() -> str: ...

    @staticmethod
    @abc.abstractmethod
    def parse(argv: list[str]): ...

    @classmethod
    def run(cls, argv: list[str]) -> dict:
        return cls.parse(argv)()

    @classmethod
    def main(cls, argv: list[str]) -> int:
        print(json.dumps(cls.run(argv)))
        return 0


def required(protocol: type) -> list[str]:
    """The members a plug-in of `protocol` must have."""
    return sorted(getattr(protocol, "__abstractmethods__", ()))


def check(obj, protocol: type, what: str) -> None:
    """One line naming `what` and the first member of `protocol` it lacks (or has but not callable)."""
    for member in required(protocol):
        v = getattr(obj, member, None)
        if v is None or not callable(v):
            raise InputError(None, f"{what}: {'not callable: ' if v is not None else 'missing '}{member} "
                                   f"(a {protocol.__name__} has {', '.join(required(protocol))}; shelftote/protocol.py)")
    if protocol in (Method, Policy) and not isinstance(getattr(obj, "task", None), str):
        raise InputError(None, f"{what}: missing task (the name of the task it is for)")
    if protocol is Task:
        from . import params

        for member, base in (("Params", params.EvalParams), ("ScoreParams", object)):
            cls = getattr(obj, member)
            if not (isinstance(cls, type) and dataclasses.is_dataclass(cls) and issubclass(cls, base)):
                raise InputError(None, f"{what}: {member} is not a dataclass"
                                       + (" subclassing shelftote.params.EvalParams" if base is not object else ""))


def protocol_of(task: str) -> type:
    """The protocol a method for `task` follows."""
    return Policy if task in INTERACTIVE_TASKS else Method


def optional(obj, member: str):
    """`obj.member`, or its declared default where `obj` does not subclass the protocol and lacks it."""
    if hasattr(obj, member):
        return getattr(obj, member)
    for protocol in (Method, Policy, Task, Generator):
        if member in vars(protocol):
            v = vars(protocol)[member]
            if inspect.isfunction(v):
                return v.__get__(obj)  # the default method, bound to obj
            return v
    raise AttributeError(member)
