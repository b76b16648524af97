"""benchmarks/throw_tables.py on made evaluations (--no-eval): its rows name a policy's training length where
the policies were not trained equally long, the thesis's rows stand beside ours, its direction checks
(residual-physics against physics-only and against regression) name both rates, their throws and standard
errors, the evaluations not made are named, the release speeds by row of boxes come from the throws.csv an
evaluation kept, a policy trained with --explore-throws is named so, and it leaves the learning-curve figure alone
when a trained policy has no training log (a shipped model's training.csv.gz is one)."""

import json
import os
import subprocess
import sys
from pathlib import Path

from baselines.trial_and_error import write_curve_log

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
FIGURE = BENCH / "figures" / "throw-learning-curves.png"
SETS = ("balls", "cubes", "rods", "hammers", "seen", "unseen")


def _policy(models: Path, name: str, steps: int, **config) -> None:
    (models / name).mkdir(parents=True)
    (models / name / "manifest.json").write_text(json.dumps({
        "method": name, "steps": steps, "environment": {"version": 2},
        "config": {"throw": name, "cell_mm": 20, **config}}))


def _summary(steps: int, grasps: int, hits: int) -> dict:
    return {"steps": steps, "grasps": grasps, "throws_in_box": hits, "grasp_success": 100.0 * grasps / steps,
            "throw_success": 100.0 * hits / grasps, "mpph": None}


def _evaluation(out: Path, name: str, hits: dict, sets=SETS) -> None:
    """A made evaluation of 100 steps per set, 80 of them grasped; `hits[set]`: throws in the box (else 60)."""
    per = {s: _summary(100, 80, hits.get(s, 60)) for s in sets}
    total = _summary(100 * len(sets), 80 * len(sets), sum(v["throws_in_box"] for v in per.values()))
    (out / name).mkdir(parents=True)
    (out / name / "results.json").write_text(json.dumps({"result": {"per_set": per, "overall": total}}))


def test_tables_from_made_evaluations(tmp_path):
    models, out = tmp_path / "models", tmp_path / "out"
    _policy(models, "physics-only", 15000)
    _policy(models, "residual-physics", 15000)
    _policy(models, "regression", 4000)
    _policy(models, "residual-physics-width", 15000, explore_throws=True)
    # a shipped reference model's log: its curves' columns only, gzipped
    (models / "regression" / "training.csv").write_text(
        "step,rotation,grasp_success,throw_success\n0,3,1,0\n1,5,0,0\n2,1,1,1\n")
    write_curve_log(models / "regression" / "training.csv", models / "regression" / "training.csv.gz",
                    ("grasp_success", "throw_success"))
    (models / "regression" / "training.csv").unlink()
    _evaluation(out, "physics-only-train", {"rods": 60, "hammers": 50})
    _evaluation(out, "residual-physics-train", {"rods": 70, "hammers": 50})
    _evaluation(out, "regression-train", {"seen": 20})
    _evaluation(out, "residual-physics-width-train", {"hammers": 40})
    _evaluation(out, "physics-only-unseen-boxes", {"seen": 40}, sets=("seen",))
    from shelftote import tossing as T

    throws = []  # regression throws 1.5 m/s at every box; its first two steps' grasps fail
    for k in range(12):
        tgt = T.target_point("train", k)
        v_hat = T.ballistic_speed(T.release_point(tgt), tgt)
        throws.append(T.ThrowRow("seen", k, "ball" if k > 1 else "", k > 1, k, -1, 1.5 if k > 1 else float("nan"),
                                 v_hat))
    T.write_throws_csv(out / "regression-train" / "throws.csv", throws)
    before = FIGURE.stat().st_mtime_ns if FIGURE.exists() else None
    env = {**os.environ, "SHELFTOTE_MODELS": str(models)}
    p = subprocess.run([sys.executable, str(BENCH / "throw_tables.py"), str(out), "--steps", "100", "--no-eval"],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    summary, text = p.stdout.split("\n", 1)
    summary = json.loads(summary)
    assert summary["throw"]["residual-physics"]["rods"] == 87.5
    assert summary["unseen_boxes"] == {"physics-only": 50.0}
    assert "Every policy trained 4000/15000 steps" in text
    assert "(`python benchmarks/throw_tables.py OUT --steps 100 --readme`)" in text  # not the shipped policies
    assert "| physics-only (15000 steps) | 75.0 | 75.0 | 75.0 | 62.5 | 75.0 | 75.0 |" in text
    assert "| thesis: physics-only | 98.6 | 83.5 | 77.2 | 70.4 | 82.6 | 50.0 |" in text
    assert "| regression (4000 steps) | 75.0 | 75.0 | 75.0 | 75.0 | 25.0 | 75.0 |" in text
    assert "| physics-only (15000 steps) | 50.0 | 79.6 / 62.2 |" in text
    assert "| method | row 1 (x 1.00 m) | row 2 (x 1.25 m) | row 3 (x 1.50 m) | row 4 (x 1.75 m) |" in text
    assert "| regression (4000 steps) | 1.50 / 1.55 | 1.50 / 2.13 | 1.50 / 2.62 | 1.50 / 3.04 |" in text
    assert ("residual-physics above physics-only on rods: yes (87.5 against 75.0 over 80 and 80 throws, "
            "2.1 standard errors)" in text)
    assert ("residual-physics above regression (seen): yes (75.0 against 25.0 over 80 and 80 throws, "
            "7.3 standard errors)" in text)
    assert ("residual-physics (grasps supervised by the throws) above residual-physics-width (by the grasps) on "
            "hammers: yes (62.5 against 50.0 over 80 and 80 throws, 1.6 standard errors); ... and seen: tied" in text)
    # equal rates read "tied", not "no"
    assert "... and on hammers: tied (62.5 against 62.5 over 80 and 80 throws, 0.0 standard errors)" in text
    assert "Not evaluated yet: residual-physics (unseen boxes)" in text
    # a policy trained with --explore-throws says so in its rows and under the tables
    assert "| residual-physics-width (throws explored; 15000 steps) | 75.0 |" in text
    assert "with `--explore-throws`" in text and "): residual-physics-width; the others without." in text
    assert "Not trained for this table (no training where the methods look): regression-pop" in text
    assert ("not redrawn by this run: no training log (training.csv, or a reference model's training.csv.gz) "
            "beside physics-only, residual-physics, residual-physics-width, whose" in text)
    assert (FIGURE.stat().st_mtime_ns if FIGURE.exists() else None) == before
    # only the policies trained for the thesis's length: regression (4000 steps) named under the tables
    p = subprocess.run([sys.executable, str(BENCH / "throw_tables.py"), str(out), "--steps", "100", "--no-eval",
                        "--trained-steps", "15000"], capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    text = p.stdout.split("\n", 1)[1]
    assert "Every policy trained 15000 steps" in text and "--trained-steps 15000 --readme`" in text
    assert "| regression" not in text and "| physics-only | 75.0 | 75.0 | 75.0 | 62.5 | 75.0 | 75.0 |" in text
    assert ("Trained for another length, so not in these tables (`--trained-steps 15000`): regression (4000 steps, "
            "environment version 2)." in text)


def test_no_trained_policy_leaves_the_figure_alone(tmp_path):
    (tmp_path / "models").mkdir()
    before = FIGURE.stat().st_mtime_ns if FIGURE.exists() else None
    env = {**os.environ, "SHELFTOTE_MODELS": str(tmp_path / "models")}
    p = subprocess.run([sys.executable, str(BENCH / "throw_tables.py"), str(tmp_path / "out"), "--no-eval"],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "not redrawn by this run: no trained policy." in p.stdout
    assert "Not trained for this table (no training where the methods look): regression," in p.stdout
    assert (FIGURE.stat().st_mtime_ns if FIGURE.exists() else None) == before
