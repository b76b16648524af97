"""The original's `--heuristic_bootstrap` against a collapsed training seed (issue 29): VPG trained with one seed
twice, without and with the bootstrap (`shelftote train push-grasp --heuristic-bootstrap`), each for STEPS
actions, compared over its first EARLY actions and over the whole training (grasps tried and succeeded, the share
of pushes, the actions the hand-made rules placed, grasp success over the last 200 grasps at the end), and, with
--runs N, on the 11 challenging cases (N runs each) beside the thesis's direction. Seed 2 is the one whose VPG
never learned to grasp in the seeds benchmark (benchmarks/training_seeds.py).

    python benchmarks/heuristic_bootstrap.py OUT [--seed 2] [--steps 2500] [--early 500] [--runs 3] [--readme]

Each training is `baselines.vpg.train` in this process into OUT/plain and OUT/bootstrap, resumed where it
stopped (training is deterministic by seed, so a folder of the same configuration trained by `shelftote train`
serves as well); evaluations are cached in OUT/eval-plain and OUT/eval-bootstrap. Writes the block
`heuristic-bootstrap`."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def summary(rows: list[dict]) -> dict:
    from eval.push_grasp import training_curves

    grasps = [r for r in rows if r["primitive"] == "grasp"]
    ok = sum(r["grasp_success"] == "1" for r in grasps)
    curves = training_curves([r["primitive"] for r in rows], [r["grasp_success"] == "1" for r in rows])
    return {"steps": len(rows), "grasps": len(grasps), "grasp_successes": ok,
            "grasp_success": round(100 * ok / max(len(grasps), 1), 1),
            "push_share": round(100 * (len(rows) - len(grasps)) / max(len(rows), 1), 1),
            "heuristic_actions": sum(r.get("heuristic") == "1" for r in rows),
            "heuristic_grasp_successes": sum(r.get("heuristic") == "1" and r["grasp_success"] == "1" for r in grasps),
            "last_200_grasp_success": round(100 * float(curves["grasp_success"][-1]), 1) if rows else None}


def main() -> None:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from evaluations import cached_eval, environment, standard_errors

    from baselines import vpg as bv
    from baselines.trial_and_error import read_log_csv
    from generators.envs.push_grasp import ENV_VERSION

    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--steps", type=int, default=2500)
    p.add_argument("--early", type=int, default=500)
    p.add_argument("--runs", type=int, default=0, help="runs per challenging case (0: no evaluation)")
    p.add_argument("--method", default="vpg", choices=list(bv.VARIANTS))
    p.add_argument("--readme", action="store_true")
    a = p.parse_args()
    out = Path(a.out)
    base = replace(bv.VARIANTS[a.method], seed=a.seed)
    res, ev = {}, {}
    for tag, cfg in (("plain", base), ("bootstrap", replace(base, heuristic_bootstrap=True))):
        folder = out / tag
        have = read_log_csv(folder / "training.csv") if (folder / "training.csv").is_file() else []
        if len(have) < a.steps or not (folder / "model.pt").is_file():
            bv.train(a.method, folder, a.steps, cfg, log=lambda s: print(s, file=sys.stderr))
        rows = read_log_csv(folder / "training.csv")[:a.steps]
        res[tag] = {"early": summary(rows[:a.early]), "all": summary(rows),
                    "model_steps": json.loads((folder / "manifest.json").read_text())["steps"]}
        if a.runs:
            stage = out / "stage" / tag
            stage.mkdir(parents=True, exist_ok=True)
            link = stage / a.method
            if not link.exists():
                link.symlink_to(folder.resolve())
            with environment(SHELFTOTE_MODELS=str(stage), SHELFTOTE_NO_REFERENCE_MODELS="1"):
                ev[tag] = cached_eval(out / f"eval-{tag}", "push-grasp", a.method,
                                      {"cases": "challenging", "runs": a.runs})
    print(json.dumps({"training": res, "challenging": {k: v["completion"] for k, v in ev.items()}}))
    if a.readme:
        import readme

        rows = ["| training | actions | grasps tried | grasps succeeded | grasp success | pushes | placed by the "
                "rules (grasps of them succeeded) | grasp success, last 200 grasps |",
                "|---|---|---|---|---|---|---|---|"]
        for tag, title in (("plain", "without"), ("bootstrap", "with --heuristic-bootstrap")):
            for part in ("early", "all"):
                r = res[tag][part]
                rows.append(f"| {title} | {'first ' if part == 'early' else ''}{r['steps']} | {r['grasps']} | "
                            f"{r['grasp_successes']} | {r['grasp_success']:.1f} % | {r['push_share']:.1f} % | "
                            f"{r['heuristic_actions']} ({r['heuristic_grasp_successes']}) | "
                            f"{r['last_200_grasp_success']:.1f} % |")
        text = (f"{a.method}, training seed {a.seed}, {a.steps} training actions each (random scenes of "
                f"{base.n_objects} blocks, environment version {ENV_VERSION}; `python benchmarks/"
                f"heuristic_bootstrap.py OUT --seed {a.seed} --steps {a.steps} --early {a.early} --runs {a.runs} "
                "--readme`):\n\n" + "\n".join(rows))
        if ev:
            pa, na = ev["bootstrap"]["completion"] / 100, ev["bootstrap"]["runs"]
            pb, nb = ev["plain"]["completion"] / 100, ev["plain"]["runs"]
            text += (f"\n\nCompletion of the 11 challenging cases ({a.runs} runs each), each policy as its folder "
                     f"holds it: with the bootstrap (trained {res['bootstrap']['model_steps']} steps) {100 * pa:.1f} % "
                     f"over {na} runs (grasp success {ev['bootstrap']['grasp_success'] or 0:.1f} %), without (trained "
                     f"{res['plain']['model_steps']} steps) {100 * pb:.1f} % over {nb} runs; "
                     f"{standard_errors(pa, na, pb, nb)}.")
        readme.update("heuristic-bootstrap", text)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
