"""The plug-in protocols (shelftote/protocol.py): a task, method, policy or generator that lacks a declared member
is refused where it is loaded, in one line naming it and the member."""

import pytest

from shelftote import protocol
from shelftote.errors import InputError


def test_a_method_without_predict_is_refused_at_loading(tmp_path):
    from eval import methods

    (tmp_path / "m.py").write_text("class Half:\n    task = 'pose'\n\nMETHOD = Half\n")
    with pytest.raises(InputError) as e:
        methods.load(str(tmp_path / "m.py"), "pose")
    assert "missing predict" in str(e.value) and "\n" not in str(e.value)


def test_a_policy_without_observe_is_refused_at_loading(tmp_path):
    from eval import methods

    (tmp_path / "p.py").write_text("class Half:\n    task = 'push-grasp'\n    def reset(self, c): pass\n"
                                   "    def act(self, o): return (1, 0, 0, 0)\n")
    with pytest.raises(InputError, match="missing observe"):
        methods.load(str(tmp_path / "p.py"), "push-grasp")


def test_a_method_object_is_checked_by_the_api():
    import shelftote

    class NoPredict:
        task = "suction"

    with pytest.raises(InputError, match="missing predict"):
        shelftote.evaluate("suction", NoPredict(), dataset=".")


def _task(**members):
    from dataclasses import dataclass

    from shelftote.params import EvalParams

    @dataclass
    class P(EvalParams):
        pass

    @dataclass
    class S:
        pass

    body = {"name": "x", "title": "x", "Params": P, "ScoreParams": S, "default_dataset": lambda self, p: None,
            "run": lambda self, p, m, o: ["run"], "match": lambda self, p, r: r + ["match"],
            "accumulate": lambda self, p, r: r + ["accumulate"], "summarize": lambda self, p, r: {"seen": r},
            "score": lambda self, p: {}, "table": lambda self, r, label: ([], [])}
    body.update(members)
    return type("T", (), {k: v for k, v in body.items() if v is not None})()


def test_a_task_without_a_phase_is_refused():
    protocol.check(_task(), protocol.Task, "task 'x'")  # the whole task passes
    with pytest.raises(InputError, match="task 'x': missing score"):
        protocol.check(_task(score=None), protocol.Task, "task 'x'")
    for phase in protocol.PHASES:
        with pytest.raises(InputError, match=f"task 'x': missing {phase}"):
            protocol.check(_task(**{phase: None}), protocol.Task, "task 'x'")


def test_the_phases_run_in_order_each_timed():
    r = protocol.evaluate(_task(), None, None, None)
    assert r["seen"] == ["run", "match", "accumulate"]
    assert list(r["phase_time_s"]) == ["run", "match", "accumulate", "summarize"]
    with pytest.raises(TypeError, match="summarize must return the result dict"):
        protocol.evaluate(_task(summarize=lambda self, p, r: r), None, None, None)


def test_a_task_without_its_parameters_is_refused():
    from dataclasses import dataclass

    with pytest.raises(InputError, match="task 'x': missing Params"):
        protocol.check(_task(Params=None), protocol.Task, "task 'x'")

    @dataclass
    class NotEval:
        runs: int = 1

    with pytest.raises(InputError, match="Params is not a dataclass subclassing shelftote.params.EvalParams"):
        protocol.check(_task(Params=NotEval), protocol.Task, "task 'x'")
    with pytest.raises(InputError, match="ScoreParams is not a dataclass"):
        protocol.check(_task(ScoreParams=dict), protocol.Task, "task 'x'")


def test_every_registered_plug_in_follows_its_protocol():
    from eval import methods, tasks
    from generators import cli as gcli

    for name in tasks.names():
        tasks.get(name)  # checks
    for name in gcli.registry():
        gcli._load(name)
    reg = methods.registered()
    for name, ep in reg.items():
        cls = ep.load()
        protocol.check(cls, protocol.protocol_of(cls.task), name)


def test_declared_defaults_serve_plug_ins_that_do_not_subclass():
    class Bare:
        task = "throw"

    assert protocol.optional(Bare(), "fingerprint")() is None
    assert protocol.optional(Bare(), "weights")() == []
    assert protocol.optional(Bare(), "oracle_segmentation") is False
    assert protocol.optional(object(), "simulated") is False
    assert protocol.required(protocol.Policy) == ["act", "observe", "reset"]


def test_methods_names_the_weights_each_would_load(capsys, monkeypatch, tmp_path):
    from eval import methods

    monkeypatch.setenv("SHELFTOTE_MODELS", str(tmp_path))
    monkeypatch.setenv("SHELFTOTE_NO_REFERENCE_MODELS", "0")  # the suite turns the fallback off; here it is on
    methods.methods_main([])
    out = capsys.readouterr().out
    lines = out.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("vpg "))
    assert "weights: the shipped reference model vpg" in lines[at + 1]
    at = next(i for i, ln in enumerate(lines) if ln.startswith("pose-icp "))
    assert "fcn-seg-color" in lines[at + 1]
    monkeypatch.setenv("SHELFTOTE_NO_REFERENCE_MODELS", "1")
    methods.methods_main([])
    lines = capsys.readouterr().out.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("vpg "))
    assert "none yet" in lines[at + 1] and "shelftote train" in lines[at + 1]
