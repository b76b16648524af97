"""Tables 5.1, 5.2 and 5.5 of the thesis, measured: the throwing policies, each trained by `shelftote train throw`
for the same number of steps, evaluated with `shelftote eval --task throw` on every object set (STEPS steps each)
at the training box locations, and (Table 5.5) on the seen objects at the unseen locations; the release speeds
each chose by row of boxes (does its throw follow the target?); their learning curves in one plot
(benchmarks/figures/throw-learning-curves.png; redrawn only where every policy's training log is at hand, so that
a run does not drop the curves of policies trained elsewhere).

Run: python benchmarks/throw_tables.py OUT [--steps 200] [--trained-steps N] [--no-eval] [--readme]
A policy whose training has not finished (no manifest.json) is named with the steps it has; with --no-eval the
tables hold the evaluations already in OUT and name the others; with --trained-steps N only the policies trained N
steps enter the tables (so that a clone, whose shipped policies were trained for different lengths, makes the
same tables), and the others are named under them."""

import argparse
import json
import os
import sys
from pathlib import Path

from evaluations import (
    cached_eval,
    fmt,
    learning_curve_line,
    pending_notes,
    speeds_by_row_columns,
    standard_errors,
    trained_policies,
    verdict,
)

ROOT = Path(__file__).resolve().parents[1]
THESIS_STEPS = 15000  # TossingBot's training length in simulation (then 1,000 test steps)
FIGURE = "throw-learning-curves.png"


def evaluate(method: str, out: Path, steps: int, extra: dict, tag: str, run_it: bool = True) -> dict | None:
    return cached_eval(out / f"{method}-{tag}", "throw", method, {"steps": steps, **extra}, run_it)


def release_speeds(out: Path, res: dict, label) -> str:
    """The table of `eval.throw.speeds_by_box_row` on the seen set of each Table 5.1 evaluation in `out` that
    kept its throws.csv; empty when none did."""
    from eval.throw import speeds_by_box_row
    from shelftote import tossing as T

    lines = []
    for m in res:
        path = out / f"{m}-train" / "throws.csv"
        if path.is_file():
            rows = speeds_by_box_row([r for r in T.read_throws_csv(path) if r.set == "seen"])
            head, cells = speeds_by_row_columns(rows)
            if not lines:
                lines = [f"| method | {head} |", "|---" * (len(rows) + 1) + "|"]
            lines.append(f"| {label(m)} | {cells} |")
    return "\n".join(lines)


def main() -> None:
    sys.path.insert(0, str(ROOT))
    from baselines import tossing
    from eval import reference as ref
    from eval.throw import training_curves

    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--no-eval", action="store_true", help="use the evaluations already in OUT only")
    p.add_argument("--trained-steps", type=int, help="only the policies trained this many steps (the others are "
                                                      "named under the tables)")
    p.add_argument("--readme", action="store_true")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    from generators.envs.toss import ENV_VERSION

    t = trained_policies(tossing.POLICIES, lambda rows: training_curves(
        [{k: r[k] == "1" for k in ("grasp_success", "throw_success")} for r in rows]))
    other = t.keep_length(a.trained_steps) if a.trained_steps else {}
    trained, curves, unfinished = t.steps, t.curves, t.unfinished
    no_log = [m for m in trained if m not in curves]
    if trained and not no_log:
        (ROOT / "benchmarks" / "figures").mkdir(exist_ok=True)
        tossing.plot_learning_curve(ROOT / "benchmarks" / "figures" / FIGURE, curves)
    run_it = not a.no_eval
    order = [m for m, cls in tossing.POLICIES.items() if not cls.config.drag]  # Tables 5.1, 5.2
    res = {m: evaluate(m, out, a.steps, {}, "train", run_it) for m in order if m in trained}
    uns = {m: evaluate(m, out, a.steps, {"objects": "seen", "boxes": "unseen"}, "unseen-boxes", run_it)
           for m in tossing.UNSEEN_BOXES if m in trained}
    drag = {m: evaluate(m, out, a.steps, {"objects": "balls,seen", "drag": True}, "drag", run_it)
            for m in tossing.WITH_DRAG if m in trained}
    missing = [f"{m} ({what})" for what, d in (("training boxes", res), ("unseen boxes", uns), ("drag", drag))
               for m, r in d.items() if r is None]
    res, uns, drag = ({m: r for m, r in d.items() if r is not None} for d in (res, uns, drag))
    cols = ref.THROW_COLUMNS
    names = {m: cls.thesis or m for m, cls in tossing.POLICIES.items()}

    def label(m: str) -> str:
        return t.label(m, ENV_VERSION)

    def table(key, thesis):
        lines = ["| method | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
        for m, r in res.items():
            lines.append(f"| {label(m)} | " + " | ".join(fmt(r["per_set"].get(c, {}).get(key)) for c in cols) + " |")
            th = thesis.get(names.get(m, m))
            if th:
                lines.append(f"| thesis: {names.get(m, m)} | " + " | ".join(fmt(v) for v in th) + " |")
        return "\n".join(lines)

    def check(name, a, b, c, runs=res):
        """(name, whether a's throw success on set c is above b's, the two with their difference in standard errors)."""
        x, y = runs[a]["per_set"][c], runs[b]["per_set"][c]
        p, q = (x["throw_success"] or 0.0) / 100, (y["throw_success"] or 0.0) / 100
        sd = standard_errors(p, x["grasps"], q, y["grasps"])
        return name, verdict(p, q), (f"{fmt(100 * p)} against {fmt(100 * q)} over {x['grasps']} and "
                                     f"{y['grasps']} throws, {sd}")

    checks = []
    if {"residual-physics", "physics-only"} <= set(res):
        checks += [check("residual-physics above physics-only on rods", "residual-physics", "physics-only", "rods"),
                   check("... and on hammers", "residual-physics", "physics-only", "hammers")]
    for b in ("regression", "regression-pop"):  # the thesis: learning the throw on top of physics beats learning it
        if {"residual-physics", b} <= set(res):
            checks.append(check(f"residual-physics above {b} (seen)", "residual-physics", b, "seen"))
    if {"residual-physics", "residual-physics-width"} <= set(res):  # Fig. 5.8: grasps learned from the throws
        checks += [check("residual-physics (grasps supervised by the throws) above residual-physics-width (by the "
                         "grasps) on hammers", "residual-physics", "residual-physics-width", "hammers"),
                   check("... and seen", "residual-physics", "residual-physics-width", "seen")]
    if {"regression-pop", "regression"} <= set(res):
        checks.append(check("regression-PoP above regression (seen)", "regression-pop", "regression", "seen"))
    if {"residual-physics-drag", "physics-only"} <= set(drag):
        checks.append(check("with drag (ours), residual-physics-drag above physics-only (seen)",
                            "residual-physics-drag", "physics-only", "seen", drag))

    def steps_of(runs):
        return "/".join(map(str, sorted({s["steps"] for r in runs.values() for s in r["per_set"].values()}))) or "no"

    notes = pending_notes(unfinished, missing, t.absent)
    explored = [m for m in res if "throws explored" in t.note.get(m, "")]
    if explored:
        notes.insert(0, "Throws explored: trained with `--explore-throws` (early in training, throws at random release "
                        "speeds, as the original explored them): " + ", ".join(explored) + "; the others without.")
    if other:
        notes.append(f"Trained for another length, so not in these tables (`--trained-steps {a.trained_steps}`): "
                     + ", ".join(f"{m} ({n} steps, environment version {v})" for m, (n, v) in other.items()) + ".")
    summary = {"trained_steps": trained, "unfinished_training": unfinished, "not_evaluated": missing,
               "throw": {m: {c: r["per_set"][c]["throw_success"] for c in cols} for m, r in res.items()},
               "unseen_boxes": {m: r["overall"]["throw_success"] for m, r in uns.items()},
               "drag": {m: {c: r["per_set"][c]["throw_success"] for c in ("balls", "seen")} for m, r in drag.items()}}
    print(json.dumps(summary))
    speeds = release_speeds(out, res, label)
    un = "\n".join(["| method | ours (sim) | thesis (sim / real) |", "|---|---|---|"]
                   + [f"| {label(m)} | {fmt(r['overall']['throw_success'])} | "
                      + " / ".join(fmt(v) for v in ref.TABLE_5_5[names.get(m, m)]) + " |" for m, r in uns.items()])
    from baselines.training import REFERENCE_MODELS, models_root

    # the tables of the shipped reference policies: what a clone runs to make them again
    shipped = "SHELFTOTE_MODELS=baselines/reference_models " if models_root().resolve() == REFERENCE_MODELS.resolve() \
        else ""
    lengths = sorted(set(trained.values()))
    as_thesis = "as the thesis" if lengths == [THESIS_STEPS] else f"the thesis trained {THESIS_STEPS:,}"
    text = (f"Every policy trained {'/'.join(map(str, lengths))} steps (the seen objects "
            f"mixed, the training boxes, seed 0; {as_thesis}), then {steps_of(res)} "
            f"test steps per object set in environment version {ENV_VERSION} "
            f"(`{shipped}python benchmarks/throw_tables.py OUT --steps {a.steps}"
            + (f" --trained-steps {a.trained_steps}" if a.trained_steps else "") + " --readme`).\n\n"
            f"Throwing success, % (Table 5.1):\n\n{table('throw_success', ref.TABLE_5_1)}\n\n"
            f"Grasping success, % (Table 5.2):\n\n{table('grasp_success', ref.TABLE_5_2)}\n\n"
            + (f"The release speeds chosen, by row of target boxes (seen objects, the Table 5.1 run's throws; mean "
               f"release speed / mean ballistic speed of the targets, m/s; no such table in the thesis):\n\n"
               f"{speeds}\n\n" if speeds else "")
            + f"Throwing to the unseen box locations, seen objects, {steps_of(uns)} test steps, % "
            f"(Table 5.5):\n\n{un}\n\n"
            + (f"With air drag (beyond the original simulation; {steps_of(drag)} test steps per set; throwing "
               "success, %):\n\n"
               + "\n".join(["| method | balls | seen |", "|---|---|---|"]
                            + [f"| {label(m)} | {fmt(r['per_set']['balls']['throw_success'])} | "
                               f"{fmt(r['per_set']['seen']['throw_success'])} |" for m, r in drag.items()])
               + "\n\n" if drag else "")
            + "The thesis's directions: "
            + "; ".join(f"{n}: {v} ({d})" for n, v, d in checks)
            + ".\n\n" + "".join(n + "\n\n" for n in notes)
            + learning_curve_line(FIGURE, trained, no_log))
    print(text)
    if a.readme:
        sys.path.insert(0, os.path.dirname(__file__))
        import readme

        readme.update("throw-tables", text)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
