"""Tables 4.1 and 4.2 of the thesis, measured: every push-grasp policy, trained by `shelftote train push-grasp`
for the same number of steps, evaluated with `shelftote eval --task push-grasp` on the 11 challenging cases
(RUNS runs each) and, for the three policies of Table 4.1, on random scenes of 30 blocks (RUNS30 runs); the
learning curves of the training runs in one plot (benchmarks/figures/push-grasp-learning-curves.png).

Run: python benchmarks/push_grasp_tables.py OUT [--runs 10] [--runs30 10] [--no-eval] [--readme]
(trained checkpoints where the methods look: $SHELFTOTE_MODELS/NAME/, each folder's training.csv beside it).
Prints the tables (with --readme, also into their block). A policy whose training has not finished (no
manifest.json) is listed with the steps it has; with --no-eval, a table has the policies whose evaluation in OUT
has finished, and names the others. The figure is redrawn only when every trained policy has its training log
(else it would lose their curves); the block says so."""

import argparse
import json
import os
import sys
from pathlib import Path

from evaluations import cached_eval, fmt, learning_curve_line, pending_notes, standard_errors, trained_policies, verdict

ROOT = Path(__file__).resolve().parents[1]
FIGURE = "push-grasp-learning-curves.png"


def evaluate(method: str, cases: str, runs: int, out: Path, run_it: bool = True) -> dict | None:
    return cached_eval(out / f"{method}-{cases}", "push-grasp", method, {"cases": cases, "runs": runs}, run_it)


def main() -> None:
    sys.path.insert(0, str(ROOT))
    from baselines import vpg as bv
    from eval import reference as ref
    from eval.push_grasp import ENDINGS, training_curves, unpicked

    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--runs30", type=int, default=10)
    p.add_argument("--no-eval", action="store_true", help="use the evaluations already in OUT only")
    p.add_argument("--readme", action="store_true")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    from eval.task_push_grasp import action_cap
    from generators.envs.push_grasp import ENV_VERSION
    from shelftote.vpg import CASE_OBJECTS, MAX_NO_CHANGE

    t = trained_policies(bv.POLICIES, lambda rows: training_curves(
        [r["primitive"] for r in rows], [r["grasp_success"] == "1" for r in rows]))
    steps, curves, unfinished = t.steps, t.curves, t.unfinished
    trained = [m for m in bv.POLICIES if m in steps]
    no_log = [m for m in trained if m not in curves]
    if trained and not no_log:
        (ROOT / "benchmarks" / "figures").mkdir(exist_ok=True)
        bv.plot_learning_curve(ROOT / "benchmarks" / "figures" / FIGURE, curves)
    chall = {m: evaluate(m, "challenging", a.runs, out, not a.no_eval) for m in trained}
    rand = {m: evaluate(m, "random-30", a.runs30, out, not a.no_eval) for m in bv.TABLE_4_1 if m in steps}
    missing = [f"{m} on {c}" for c, d in (("the challenging cases", chall), ("random-30", rand)) for m, r in d.items()
               if r is None]
    chall = {m: r for m, r in chall.items() if r is not None}
    rand = {m: r for m, r in rand.items() if r is not None}
    cols = ref.PUSH_GRASP_COLUMNS

    def runs_of(results: dict) -> str:
        """The runs per case the evaluations in `results` made (they may predate this invocation's --runs)."""
        n = sorted({r["runs_per_case"] for r in results.values()})
        return "no runs" if not n else f"{n[0]} run{'s' if n[0] > 1 else ''}" if len(n) == 1 else \
            f"{n[0]}-{n[-1]} runs"

    def label(m: str) -> str:
        return t.label(m, ENV_VERSION)

    def ended(r: dict) -> str:
        """How the runs ended, counted in ENDINGS' order, and of the blocks the runs left, how many lay outside the
        workspace (wholly or in part) at their end; an evaluation made before either was counted: — or nothing."""
        text = " / ".join(str(r["ended"].get(e, 0)) for e in ENDINGS) if r.get("ended") else "—"
        if r.get("objects_outside_at_end") is not None:
            text += f"; {r['objects_outside_at_end']} of {unpicked(r['per_run'])} blocks left outside"
        return text

    def table(results, thesis, means: bool = False):
        head = "| method | " + " | ".join(ref.PUSH_GRASP_TITLES[c] for c in cols)
        if means:
            head += " | " + " | ".join(f"{ref.PUSH_GRASP_TITLES[c]}, mean over cases" for c in cols)
        lines = [head + " | runs ended: " + " / ".join(ENDINGS) + "; blocks left outside the workspace | thesis |",
                 "|---" * (6 + (3 if means else 0)) + "|"]
        for m, r in results.items():
            th = thesis.get(bv.POLICIES[m].thesis or "")
            cells = [fmt(r.get(c)) for c in cols] + ([fmt(r["case_means"].get(c)) for c in cols] if means else [])
            lines.append(f"| {label(m)} | " + " | ".join(cells) + f" | {ended(r)} | "
                         + (" / ".join(fmt(v) for v in th) if th else "—") + " |")
        return "\n".join(lines)

    def direction(name: str, a: str, b: str, results: dict, c: str = "completion") -> str:
        """`a` above `b` on `c` (a rate over runs): both rates, their runs, and the difference in standard
        errors of the difference of two proportions."""
        ra, rb = results[a], results[b]
        pa, pb = (ra.get(c) or 0.0) / 100, (rb.get(c) or 0.0) / 100
        return (f"{name}: {verdict(pa, pb)} ({100 * pa:.1f} against {100 * pb:.1f} over {ra['runs']} and "
                f"{rb['runs']} runs, {standard_errors(pa, ra['runs'], pb, rb['runs'])})")

    n_steps = sorted(set(steps.values()))
    summary = {"steps": steps, "unfinished_training": unfinished, "not_evaluated": missing,
               "challenging": {m: {**{c: r.get(c) for c in cols}, "ended": r.get("ended")} for m, r in chall.items()},
               "random-30": {m: {**{c: r.get(c) for c in cols}, "ended": r.get("ended")} for m, r in rand.items()}}
    print(json.dumps(summary))
    checks = []
    if {"vpg", "grasp-only"} <= set(chall):
        checks.append(direction("VPG above grasp-only on completion", "vpg", "grasp-only", chall))
    if {"vpg", "pg-reactive"} <= set(chall):
        checks.append(direction("VPG above P+G reactive on completion", "vpg", "pg-reactive", chall))
    if {"vpg", "vpg-myopic"} <= set(chall):
        g = lambda m, c: chall[m].get(c) or 0.0  # noqa: E731
        checks.append(f"VPG-myopic below VPG on action efficiency: "
                      f"{verdict(g('vpg', 'action_efficiency'), g('vpg-myopic', 'action_efficiency'))} "
                      f"({fmt(g('vpg-myopic', 'action_efficiency'))} against {fmt(g('vpg', 'action_efficiency'))}, "
                      "averaged over completed runs)")
    for b, name in (("grasp-only", "grasp-only"), ("pg-reactive", "P+G reactive")):
        if {"vpg", b} <= set(rand):
            checks.append(direction(f"VPG above {name} on completion of 30 random blocks", "vpg", b, rand))
    notes = pending_notes(unfinished, missing, t.absent)
    test_lr = f"{bv.PushGraspPolicy.test_lr:.0e}".replace("e-0", "e-")  # 1e-4
    text = (f"Every policy trained {'/'.join(map(str, n_steps))} steps (random scenes of 10 blocks, seed 0), "
            f"evaluated in environment version {ENV_VERSION}, "
            f"with test-time learning at learning rate {test_lr} (the original code's; the "
            f"thesis prints 1e-5) (`python benchmarks/push_grasp_tables.py OUT --runs {a.runs} "
            f"--runs30 {a.runs30} --readme`). Thesis numbers: completion / grasp success / action efficiency.\n\n"
            + f"11 challenging arrangements, {runs_of(chall)} each, every run's blocks placed with its own "
            "seeded jitter (up to 1 mm and 1 degree; Table 4.2):"
            + " pooled over the runs, and the mean over the cases of each case's rate (the thesis's way)"
            + f"\n\n{table(chall, ref.TABLE_4_2, means=True)}\n\n"
            f"30 random blocks, {runs_of(rand)} (Table 4.1):\n\n{table(rand, ref.TABLE_4_1)}\n\n"
            "The thesis's directions: " + ("; ".join(checks) or "none measured (a pair not evaluated)")
            + ".\n\n" + "".join(n + "\n\n" for n in notes)
            + "How the runs ended: completed; no change (the environment's stop, more than "
            f"{MAX_NO_CHANGE} pushes and grasps without a change since their last one, as the original "
            f"restarts); action cap (the evaluation's default: {action_cap(None, max(CASE_OBJECTS))} actions on the "
            f"challenging cases, {action_cap(None, 30)} on 30 blocks); other (in these runs: PushGrasp-v0's "
            "stop on an empty view while blocks were left unpicked, pushed out of it). Blocks left outside: of the "
            "blocks the runs did not pick, those that lay at the run's end not wholly inside the workspace (pushed "
            "out of it; the heightmap shows at most a sliver of them), counted by evaluations made since it was "
            "recorded.\n\n"
            + learning_curve_line(FIGURE, trained, no_log))
    print(text)
    if a.readme:
        sys.path.insert(0, os.path.dirname(__file__))
        import readme

        readme.update("push-grasp-tables", text)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
