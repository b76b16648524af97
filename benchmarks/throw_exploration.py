"""Exploring throws (issue 29): one throwing policy trained with one seed twice, without and with `--explore-throws`
(random release speeds early in training, as the original explored its throws), each for STEPS steps, compared
over the last LAST of them on the throws the policy chose itself (not the explored ones): throw success, and the
release speeds it chose by row of target boxes beside the ballistic speeds, which show whether its throw follows
the target. The direction asked of it: the policy throws better with the exploration.

    python benchmarks/throw_exploration.py OUT [--method regression] [--seed 0] [--steps 4000] [--last 1000]
        [--readme]

Each training is `baselines.tossing.train` in this process into OUT/plain and OUT/explore, resumed where it
stopped. Training is deterministic by seed, so a folder of the same configuration trained by `shelftote train`
serves as well, and so does one trained longer without interruption: its first STEPS steps are the same run's.
Only the training logs are read (no test episodes). Writes the block `throw-exploration` with the training logs'
content hashes."""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def throw_rows(rows: list[dict]):
    """The training log's steps as `shelftote.tossing.ThrowRow`s (what `eval.throw` reads)."""
    from shelftote import tossing as T

    def num(v):
        return float(v) if v not in ("", None) else math.nan

    return [T.ThrowRow("train", int(r["step"]), r["object"], r["grasp_success"] == "1", int(r["target_box"]),
                       int(r["landed_box"]), num(r["release_speed"]), num(r["ballistic_speed"])) for r in rows]


def summary(rows: list[dict]) -> dict:
    """Over `rows` (a training log's): the throws, those the policy chose, their successes and speeds by row."""
    from eval.throw import speeds_by_box_row

    thrown = [r for r in rows if r["grasp_success"] == "1"]
    own = [r for r in thrown if r.get("speed_explored") != "1"]
    hits = sum(r["throw_success"] == "1" for r in own)
    return {"steps": len(rows), "throws": len(thrown), "own_throws": len(own), "own_hits": hits,
            "own_throw_success": 100.0 * hits / len(own) if own else None,
            "by_row": speeds_by_box_row(throw_rows(own))}


def main() -> None:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from evaluations import fmt, speeds_by_row_columns, standard_errors, verdict

    from baselines import tossing
    from baselines.trial_and_error import read_log_csv
    from generators.envs.toss import ENV_VERSION
    from shelftote.errors import InputError

    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--method", default="regression", choices=[m for m, c in tossing.VARIANTS.items()
                                                              if c.throw != "physics"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=4000)
    p.add_argument("--last", type=int, default=1000)
    p.add_argument("--readme", action="store_true")
    a = p.parse_args()
    if not 0 < a.last <= a.steps:
        raise InputError(None, f"--last must be between 1 and --steps ({a.steps}), not {a.last}")
    out = Path(a.out)
    base = replace(tossing.VARIANTS[a.method], seed=a.seed)
    res, sha = {}, {}
    for tag, cfg in (("plain", base), ("explore", replace(base, explore_throws=True))):
        folder = out / tag
        log = folder / "training.csv"
        manifest = folder / "manifest.json"
        if manifest.is_file():
            recorded = json.loads(manifest.read_text())["config"]
            if recorded.get("explore_throws", False) != cfg.explore_throws or recorded.get("seed") != a.seed:
                raise InputError(manifest, f"not {a.method} seed {a.seed} "
                                           f"{'with' if cfg.explore_throws else 'without'} --explore-throws")
        rows = read_log_csv(log) if log.is_file() else []
        if len(rows) < a.steps:
            tossing.train(a.method, folder, a.steps, cfg, log=lambda s: print(s, file=sys.stderr))
            rows = read_log_csv(log)
        rows = rows[:a.steps]
        # the hash of the lines read: the header and the first STEPS steps
        sha[tag] = hashlib.sha256(b"\n".join(log.read_bytes().split(b"\n")[:a.steps + 1])).hexdigest()[:12]
        res[tag] = summary(rows[-a.last:])
        thrown = [r for r in rows if r["grasp_success"] == "1"]
        res[tag]["all_throws"] = len(thrown)
        res[tag]["explored_throws"] = sum(r.get("speed_explored") == "1" for r in thrown)
    print(json.dumps(res))
    x, y = res["explore"], res["plain"]
    px, py = (x["own_throw_success"] or 0) / 100, (y["own_throw_success"] or 0) / 100
    head, _ = speeds_by_row_columns(x["by_row"])
    lines = [f"| training | throws it chose (of all throws) | throw success | {head} |",
             "|---" * (3 + len(x["by_row"])) + "|"]
    for tag, title in (("plain", "without"), ("explore", "with --explore-throws")):
        r = res[tag]
        lines.append(f"| {title} | {r['own_throws']} ({r['throws']}) | {fmt(r['own_throw_success'])} % | "
                     f"{speeds_by_row_columns(r['by_row'])[1]} |")
    text = (f"{a.method}, training seed {a.seed}, {a.steps} training steps each (the seen objects mixed, the "
            f"training boxes, environment version {ENV_VERSION}), over training steps {a.steps - a.last}-{a.steps - 1} "
            f"and the throws the policy chose itself; with the option {x['explored_throws']} of its {x['all_throws']} "
            f"throws in {a.steps} steps were at a random speed (`python benchmarks/throw_exploration.py OUT "
            f"--method {a.method} --seed {a.seed} --steps {a.steps} --last {a.last} --readme`; training logs "
            f"sha256 {sha['plain']}, {sha['explore']}). Per row of target boxes: mean release speed chosen / mean "
            "ballistic speed, m/s:"
            "\n\n" + "\n".join(lines) + "\n\n"
            f"With the exploration above without: {verdict(px, py)} ({fmt(100 * px)} against {fmt(100 * py)} over "
            f"{x['own_throws']} and {y['own_throws']} throws, "
            f"{standard_errors(px, x['own_throws'], py, y['own_throws'])}).")
    print(text)
    if a.readme:
        import readme

        readme.update("throw-exploration", text)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
