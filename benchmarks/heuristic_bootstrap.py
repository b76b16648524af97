"""The original's `--heuristic_bootstrap` against a collapsed training seed (issue 29): VPG trained with one seed
twice, without and with the bootstrap (`shelftote train push-grasp --heuristic-bootstrap`), and the first STEPS
training actions of each compared: grasps tried and succeeded, the share of pushes, the actions the hand-made
rules placed, and the grasp success over the last 200 grasps at the end. Seed 2 is the one whose VPG never
learned to grasp in the seeds benchmark (benchmarks/training_seeds.py).

    python benchmarks/heuristic_bootstrap.py OUT [--seed 2] [--steps 500] [--readme]

Each training is `baselines.vpg.train` in this process into OUT/plain and OUT/bootstrap, resumed where it
stopped; a folder trained further than STEPS is read to STEPS (training is deterministic by seed, so a longer run
of the same configuration begins with the same steps). Writes the README block `heuristic-bootstrap`."""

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
            "last_200_grasp_success": round(float(curves["grasp_success"][-1]), 1) if rows else None}


def main() -> None:
    sys.path.insert(0, str(ROOT))
    from baselines import vpg as bv
    from baselines.trial_and_error import read_log_csv
    from generators.envs.push_grasp import ENV_VERSION

    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--method", default="vpg", choices=list(bv.VARIANTS))
    p.add_argument("--readme", action="store_true")
    a = p.parse_args()
    out = Path(a.out)
    base = replace(bv.VARIANTS[a.method], seed=a.seed)
    res = {}
    for tag, cfg in (("plain", base), ("bootstrap", replace(base, heuristic_bootstrap=True))):
        folder = out / tag
        have = read_log_csv(folder / "training.csv") if (folder / "training.csv").is_file() else []
        if len(have) < a.steps:
            bv.train(a.method, folder, a.steps, cfg, log=lambda s: print(s, file=sys.stderr))
        res[tag] = summary(read_log_csv(folder / "training.csv")[:a.steps])
    print(json.dumps(res))
    if a.readme:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        import readme

        rows = ["| training | grasps tried | grasps succeeded | grasp success | pushes | placed by the rules "
                "(grasps of them succeeded) | grasp success, last 200 grasps |", "|---|---|---|---|---|---|---|"]
        for tag, title in (("plain", "without"), ("bootstrap", "with --heuristic-bootstrap")):
            r = res[tag]
            rows.append(f"| {title} | {r['grasps']} | {r['grasp_successes']} | {r['grasp_success']:.1f} % | "
                        f"{r['push_share']:.1f} % | {r['heuristic_actions']} ({r['heuristic_grasp_successes']}) | "
                        f"{r['last_200_grasp_success']:.1f} % |")
        text = (f"{a.method}, training seed {a.seed}, the first {a.steps} training actions (random scenes of "
                f"{base.n_objects} blocks, environment version {ENV_VERSION}; `python benchmarks/"
                f"heuristic_bootstrap.py OUT --seed {a.seed} --steps {a.steps} --readme`):\n\n" + "\n".join(rows))
        readme.update("heuristic-bootstrap", text)


if __name__ == "__main__":
    main()
