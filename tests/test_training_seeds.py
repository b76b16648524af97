"""benchmarks/training_seeds.py's summary of a comparison over training seeds: per seed, mean and spread,
and the direction per seed and pooled over the seeds' runs, on hand-made results."""

import sys
from pathlib import Path

import pytest

from shelftote.errors import InputError

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import training_seeds as ts  # noqa: E402


def _r(completion, runs=33):
    return {"result": {"completion": completion, "runs": runs}, "steps": 2500}


def test_per_seed_spread_and_pooled_direction():
    results = {0: {"vpg": _r(100.0), "grasp-only": _r(0.0)},
               1: {"vpg": _r(50.0), "grasp-only": _r(60.0)}}
    table, lines = ts.summarise("push-grasp", results)
    per = table["completion of the challenging cases"]
    assert per["vpg"] == {0: (100.0, 33), 1: (50.0, 33)}
    text = "\n".join(lines)
    assert "| 0 | 100.0 (33 runs) | 0.0 (33 runs) | yes" in text
    assert "| 1 | 50.0 (33 runs) | 60.0 (33 runs) | no" in text
    assert "| mean ± sd (min-max) | 75.0 ± 35.4 (50.0-100.0) | 30.0 ± 42.4 (0.0-60.0) |" in text
    # pooled: 49.5 of 66 runs against 19.8 of 66
    assert "vpg above grasp-only: in 1 of 2 seeds; pooled yes (75.0 against 30.0 over 66 and 66 runs" in text


def test_throw_rates_are_over_throws_per_set():
    def t(rods, hammers):
        return {"result": {"per_set": {"rods": {"throw_success": rods, "grasps": 200},
                                       "hammers": {"throw_success": hammers, "grasps": 100}}}, "steps": 15000}

    table, lines = ts.summarise("throw", {0: {"residual-physics": t(90.0, 80.0), "physics-only": t(85.0, 82.0)}})
    assert table["throw success on rods"]["residual-physics"] == {0: (90.0, 200)}
    text = "\n".join(lines)
    assert "Throw success on hammers, 1 training seed:" in text and "in 0 of 1 seeds; pooled no" in text


def test_a_comparison_is_at_one_training_length():
    same = {0: {"vpg": _r(1.0), "grasp-only": _r(2.0)}, 1: {"vpg": _r(3.0), "grasp-only": _r(4.0)}}
    assert ts.training_length(same) == 2500
    mixed = {0: {"vpg": _r(1.0), "grasp-only": {**_r(2.0), "steps": 4000}}}
    with pytest.raises(InputError, match="seed 0 vpg 2500; seed 0 grasp-only 4000"):
        ts.training_length(mixed)


def test_a_table_row_names_its_training_length_where_lengths_differ():
    from evaluations import Trained

    t = Trained(steps={"a": 15000, "b": 4000}, env_version={"a": 2, "b": 1}, note={"a": "", "b": "40 mm cells"})
    assert t.label("a", 2) == "a (15000 steps)"
    assert t.label("b", 2) == "b (trained in environment version 1; 40 mm cells; 4000 steps)"
    same = Trained(steps={"a": 15000}, env_version={"a": 2}, note={"a": ""})
    assert same.label("a", 2) == "a"


def test_throwing_policies_are_compared_at_one_follow_through():
    def man(ft=None):
        return {"environment": {"version": 2, **({"follow_through": ft} if ft else {})}}

    assert ts.follow_through({0: {"a": man(), "b": man("straight")}}) == "straight"  # older manifests: straight
    assert ts.follow_through({0: {"a": man("turning"), "b": man("turning")}}) == "turning"
    with pytest.raises(InputError, match="seed 0 a turning; seed 0 b straight"):
        ts.follow_through({0: {"a": man("turning"), "b": man()}})


def test_a_residual_compares_over_seeds_with_one_landing_point():
    man = lambda landing=None: {"config": {} if landing is None else {"landing": landing}}  # noqa: E731
    assert ts.landing({0: {"residual-physics": man()}, 1: {"residual-physics": man("crossing")}},
                      "residual-physics") == "crossing"  # a manifest from before the option: crossing
    assert ts.landing({0: {"residual-physics": man("free-flight")}}, "residual-physics") == "free-flight"
    with pytest.raises(InputError, match="seed 0 crossing; seed 1 free-flight"):
        ts.landing({0: {"residual-physics": man()}, 1: {"residual-physics": man("free-flight")}}, "residual-physics")


def test_a_cached_evaluation_of_other_weights_is_refused(tmp_path):
    import json

    from evaluations import cached_eval

    from shelftote.hashing import file_sha256

    weights = tmp_path / "model.pt"
    weights.write_bytes(b"one policy")
    dest = tmp_path / "eval"
    dest.mkdir()
    saved = {"config": {"weights_sha256": {str(weights): file_sha256(weights)}}, "result": {"x": 1}}
    (dest / "results.json").write_text(json.dumps(saved))
    assert cached_eval(dest, "throw", "m", {}, weights=weights) == {"x": 1}
    weights.write_bytes(b"another policy, trained again into the same folder")
    with pytest.raises(InputError, match="other weights"):
        cached_eval(dest, "throw", "m", {}, weights=weights)


def test_a_throwing_policy_names_how_its_training_differs():
    from evaluations import training_note

    assert training_note({"config": {"throw": "residual", "cell_mm": 20}}) == ""
    assert training_note({"config": {"throw": "residual"}}) == "40 mm cells"  # from before the field existed
    assert training_note({"config": {"throw": "residual", "cell_mm": 20, "explore_throws": True,
                                     "landing": "free-flight"}}) == "throws explored; free-flight landings"
