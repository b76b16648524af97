"""benchmarks/push_grasp_tables.py on made evaluations (--no-eval): its tables say how the runs ended and how
many blocks they left outside the workspace, its direction checks name both rates and their standard errors
(equal rates read "tied"), and it leaves the learning-curve figure alone when a trained policy has no training
log."""

import json
import os
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
FIGURE = BENCH / "figures" / "push-grasp-learning-curves.png"


def _policy(models: Path, name: str, frame_scale: int = 1) -> None:
    (models / name).mkdir(parents=True)
    (models / name / "manifest.json").write_text(json.dumps({
        "method": name, "steps": 2500, "environment": {"version": 2},
        "config": {"learning": "reinforcement", "frame_scale": frame_scale}}))


def _evaluation(out: Path, name: str, completed: int, runs: int, ended: dict, outside: list | None = None) -> None:
    """A made evaluation; `outside`: per run, the blocks it left outside the workspace (30 blocks a run, each
    unfinished run picking 20)."""
    rate = 100.0 * completed / runs
    result = {"runs": runs, "runs_per_case": 3, "completion": rate, "grasp_success": 50.0,
              "action_efficiency": 40.0, "ended": ended,
              "case_means": {"completion": rate, "grasp_success": 50.0, "action_efficiency": 40.0}}
    if outside is not None:
        result["per_run"] = [{"objects": 30, "successes": 30 if k < completed else 20, "objects_outside": n}
                             for k, n in enumerate(outside)]
        result["objects_outside_at_end"] = sum(outside)
    (out / name).mkdir(parents=True)
    (out / name / "results.json").write_text(json.dumps({"result": result}))


def test_tables_from_made_evaluations(tmp_path):
    models, out = tmp_path / "models", tmp_path / "out"
    _policy(models, "vpg")
    _policy(models, "grasp-only")
    _policy(models, "pg-reactive", frame_scale=2)
    _evaluation(out, "vpg-challenging", 30, 33, {"completed": 30, "no change": 2, "action cap": 1, "other": 0})
    _evaluation(out, "grasp-only-challenging", 3, 33, {"completed": 3, "no change": 30, "action cap": 0,
                                                       "other": 0})
    _evaluation(out, "pg-reactive-challenging", 10, 33, {"completed": 10, "no change": 23, "action cap": 0,
                                                         "other": 0})
    _evaluation(out, "vpg-random-30", 1, 3, {"completed": 1, "no change": 2, "action cap": 0, "other": 0},
                outside=[0, 4, 3])
    _evaluation(out, "pg-reactive-random-30", 1, 3, {"completed": 1, "no change": 2, "action cap": 0, "other": 0})
    before = FIGURE.stat().st_mtime_ns if FIGURE.exists() else None
    env = {**os.environ, "SHELFTOTE_MODELS": str(models)}
    p = subprocess.run([sys.executable, str(BENCH / "push_grasp_tables.py"), str(out), "--runs", "3", "--runs30",
                        "3", "--no-eval"], capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    summary, text = p.stdout.split("\n", 1)
    summary = json.loads(summary)
    assert summary["challenging"]["grasp-only"]["ended"]["no change"] == 30
    assert summary["not_evaluated"] == ["grasp-only on random-30"]
    assert ("| runs ended: completed / no change / action cap / other; blocks left outside the workspace | thesis |"
            in text)
    assert "| 33.3 | 50.0 | 40.0 | 1 / 2 / 0 / 0; 7 of 20 blocks left outside | 100.0 / 67.7 / 60.9 |" in text
    assert "| 33.3 | 50.0 | 40.0 | 1 / 2 / 0 / 0 | 54.5 / 59.4 / 47.7 |" in text  # made before outside was counted
    assert "| vpg | 90.9 | 50.0 | 40.0 | 90.9 | 50.0 | 40.0 | 30 / 2 / 1 / 0 | 82.7 / 77.2 / 60.1 |" in text
    assert "| pg-reactive (heightmap 2x downscaled) | 30.3 |" in text
    assert ("VPG above grasp-only on completion: yes (90.9 against 9.1 over 33 and 33 runs, 11.6 standard errors)"
            in text)
    assert "VPG above P+G reactive on completion: yes (90.9 against 30.3" in text
    # equal rates: neither is above the other, and the line says so rather than "no"
    assert ("VPG above P+G reactive on completion of 30 random blocks: tied (33.3 against 33.3 over 3 and 3 runs, "
            "0.0 standard errors)" in text)
    assert "grasp-only on completion of 30 random blocks" not in text  # that pair is not evaluated
    assert ("not redrawn by this run: no training log (training.csv, or a reference model's training.csv.gz) "
            "beside grasp-only, pg-reactive, vpg" in text)
    assert (FIGURE.stat().st_mtime_ns if FIGURE.exists() else None) == before
