"""The Python API (`shelftote.evaluate`, `train`, `generate`) does what the CLI does: for every task, the same
results.json from the same inputs (small ones)."""

import json
import math
import os

import pytest

import shelftote
from shelftote.errors import InputError
from tests.conftest import shared_path
from tests.helpers import shelftote_cli


def _same(cli_out, api_out):
    """results.json of both, equal but for timings (NaN equal to NaN)."""
    a, b = (json.loads((d / "results.json").read_text()) for d in (cli_out, api_out))

    def norm(v):
        if isinstance(v, dict):
            return {k: norm(x) for k, x in v.items() if not ("wall_s" in k or "time_s" in k or k == "threads")}
        if isinstance(v, list):
            return [norm(x) for x in v]
        return "nan" if isinstance(v, float) and math.isnan(v) else v

    assert norm(a) == norm(b)


def _both(tmp_path, task, cli_args, api_kwargs, env=None):
    cli_out, api_out = tmp_path / "cli", tmp_path / "api"
    p = shelftote_cli("eval", "--task", task, *cli_args, "--out", cli_out, env=env)
    assert p.returncode == 0, p.stderr
    r = shelftote.evaluate(task, out=api_out, **api_kwargs)
    assert r.out == api_out and r.task == task
    _same(cli_out, api_out)
    from shelftote import machine

    assert r.config["machine"] == machine.describe()  # what the numbers' bytes depend on, beside the data's hash
    assert set(r.result["phase_time_s"]) == {"run", "match", "accumulate", "summarize"}
    return r


def test_segmentation(sample_scene, tmp_path):
    from shelftote.convert import convert_apc2016

    ds = tmp_path / "ds"
    convert_apc2016(sample_scene, ds, venue="competition")
    pred = ds / "predictions" / "apc2016-fcn"
    r = _both(tmp_path, "segmentation", ["--dataset", ds, "--predictions", pred], {"dataset": ds, "predictions": pred})
    assert r.result["table"]["all"]["f_score"] > 0


def test_pose_with_a_method_file_and_an_option(tmp_path, monkeypatch):
    from tests.test_eval_harness import METHOD_FILE, _tiny_dataset

    ds = _tiny_dataset(tmp_path)
    (tmp_path / "m.py").write_text(METHOD_FILE)
    monkeypatch.setenv("SHIFTED_GT_DATASET", str(ds))
    r = _both(tmp_path, "pose", ["--dataset", ds, "--method", tmp_path / "m.py", "--no-bop"],
              {"dataset": ds, "method": tmp_path / "m.py", "no_bop": True}, env=dict(os.environ))
    assert r.result["table"]["all"]["rot_acc"] == 100.0 and r.method == "shifted-gt"


def test_suction_with_a_method_object(tmp_path):
    """A method object in hand, not a registered name: the in-process way."""
    from tests.arc_fixtures import tiny_suction_tree

    root = tiny_suction_tree(tmp_path / "suction")
    from baselines.affordance_heuristics import SuctionBaseline

    r = _both(tmp_path, "suction", ["--dataset", root, "--method", "suction-baseline"],
              {"dataset": root, "method": SuctionBaseline()})
    assert r.method == "suction-baseline"
    with pytest.raises(InputError, match="not 'grasp'"):
        shelftote.evaluate("grasp", SuctionBaseline(), dataset=root)


def test_grasp(tmp_path):
    from tests.arc_fixtures import parallel_jaw_tree

    root = tmp_path / "parallel-jaw"
    parallel_jaw_tree(root, n=5)
    r = _both(tmp_path, "grasp", ["--dataset", root, "--method", "grasp-baseline"],
              {"dataset": root, "method": "grasp-baseline"})
    assert "top1" in r.result


def test_recognition(tmp_path):
    from shelftote.convert import convert_arc2017_image_matching
    from tests.arc_fixtures import matching_tree
    from tests.test_image_matching import HIST

    root = tmp_path / "image-matching"
    matching_tree(root)
    dest = tmp_path / "products"
    convert_arc2017_image_matching(root, dest)
    (tmp_path / "m.py").write_text(HIST)
    r = _both(tmp_path, "recognition", ["--dataset", dest, "--method", tmp_path / "m.py"],
              {"dataset": dest, "method": str(tmp_path / "m.py")})
    assert r.result["mixed"] == 100.0


def test_push_grasp_scores_a_log(tmp_path):
    from shelftote import vpg
    from tests.test_push_grasp import rows_of

    rows = rows_of([("test-10-obj-00", r, [("grasp", True)] * 4) for r in range(2)]
                   + [(f"test-10-obj-{k:02d}", 0, [("push", False), ("grasp", False)]) for k in range(1, 11)])
    vpg.write_actions_csv(tmp_path / "actions.csv", rows)
    data = shared_path("vpg2018")
    r = _both(tmp_path, "push-grasp", ["--dataset", data, "--predictions", tmp_path / "actions.csv"],
              {"dataset": data, "predictions": tmp_path / "actions.csv"})
    assert r.result["completion"] is not None


def test_throw_scores_a_log(tmp_path):
    from shelftote import tossing as T

    rows = [T.ThrowRow("balls", k, "ball", True, k % 12, k % 12 if k % 3 else -1, 3.0, 3.0) for k in range(6)]
    T.write_throws_csv(tmp_path / "throws.csv", rows)
    r = _both(tmp_path, "throw", ["--predictions", tmp_path / "throws.csv"], {"predictions": tmp_path / "throws.csv"})
    assert r.result["per_set"]["balls"]["throw_success"] == pytest.approx(100 * 4 / 6, abs=0.05)
    # the task's own parameters, as the Params dataclass holds them, are in results.json
    cfg = json.loads((tmp_path / "cli" / "results.json").read_text())["config"]
    assert cfg["params"] == {"objects": "balls,cubes,rods,hammers,seen,unseen", "boxes": "train", "steps": 1000,
                             "drag": False, "follow_through": "straight", "seed": 0} == r.config["params"]


def test_parameters_go_through_the_commands_parsers(tmp_path):
    with pytest.raises(InputError, match="unrecognized arguments: --no-such-option 3"):
        shelftote.evaluate("throw", predictions=tmp_path / "x.csv", no_such_option=3)
    with pytest.raises(InputError, match="--steps: must be at least 1, got 0"):
        shelftote.evaluate("throw", "physics-only", steps=0)
    assert shelftote.api.argv_of({"max_actions": 5, "no_bop": True, "drag": False, "objects": ["balls", "rods"],
                                  "x": None}) == ["--max-actions", "5", "--no-bop", "--objects", "balls,rods"]


def test_train_and_generate_are_reached_through_entry_points():
    import importlib.metadata as md

    names = {ep.name: ep.value for ep in md.entry_points(group="shelftote.api")}
    assert set(names) == {"evaluate", "train", "generate"}
    with pytest.raises(InputError, match="invalid choice: 'no-such-policy'"):
        shelftote.train("push-grasp", method="no-such-policy", steps=1)
    with pytest.raises(InputError, match="unknown generator"):
        shelftote.generate("no-such-generator")


def test_no_benchmark_runs_a_command_through_a_subprocess():
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "benchmarks"
    assert [p.name for p in sorted(bench.glob("*.py")) if "subprocess" in p.read_text()] == []
