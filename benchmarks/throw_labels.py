"""The throw labels that hindsight gives (issue 29): for throws at the ballistic speed after hand-placed grasps,
how often the thrown object touches a rim or a wall before its centre of mass comes down through the boxes' top,
and what that does to the label a residual learns from under each landing point (`shelftote train throw
--landing`, baselines/tossing.py): `crossing`, where the centre of mass came down through the plane (no label
when it never did), and `free-flight`, where its free flight would have (Toss-v0's info["free_flight_landing"]).

A label is the residual's hindsight target, the executed speed less the ballistic speed of the landing point,
here in % of the executed speed: 0 means the landing point is where the ballistics aimed. Reported per object
set: the throws, how many landed in the box, touched something before crossing, or never crossed; per landing
point the labels given, their median and their 5-95 % range, and how the misses' labels read: "long" (a
negative label: thrown too fast), "short", or none.

The throws are by hand-placed grasps, calibration.py's: on the topmost object of a full bin
(`TossEnv.ideal_grasp`), spread uniformly within +-5 cm along the rods and hammers, at the ballistic speed; and
by each trained policy given (`--policies NAME=FOLDER`, FOLDER holding its model.pt and manifest.json, trained
with the same follow-through): its grasps and release speeds, as `shelftote eval --task throw` runs them. The
inputs are the seeds (scene 0, grasps 1), the environment's version and the policies' weights (sha256 printed).
Run: python benchmarks/throw_labels.py [--throws N] [--follow-through F] [--policies NAME=FOLDER ...] [--readme]."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

SETS = ("rods", "hammers")
TOUCH_M = 1e-3  # a free-flight landing this far from the crossing point: the object touched something first


def throws(objects: str, steps: int, follow_through: str, policy=None, spread: float = 0.05) -> list[dict]:
    """One row per held throw, by hand-placed grasps at the ballistic speed or by `policy` (an eval method's
    `act`): {"hit", "speed" (executed), "ballistic" (the target's), "target", "crossing", "free_flight"} (the two
    landing points, or None)."""
    from calibration import hand_placed_throw

    from generators.envs.toss import TossConfig, TossEnv
    from shelftote import tossing as T

    env = TossEnv(TossConfig(objects=objects, follow_through=follow_through))
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    rows = []
    for _ in range(steps):
        tgt = np.asarray(obs["target"])
        v_hat = T.ballistic_speed(T.release_point(tgt), tgt)
        action = hand_placed_throw(env, obs, rng.uniform(-spread, spread)) if policy is None else policy.act(obs)
        obs, reward, _, _, info = env.step(action)
        if info["grasp_success"]:
            rows.append({"hit": bool(reward), "speed": float(action[3]), "ballistic": v_hat, "target": tgt.tolist(),
                         "crossing": info["landing"], "free_flight": info["free_flight_landing"]})
    return rows


def label_pct(row: dict, landing: str) -> float | None:
    """The residual's label (executed speed less the ballistic speed of the landing point,
    baselines.tossing.hindsight) in % of the executed speed, or None where `landing` gives no point (or one out of a
    45-degree throw's reach)."""
    from baselines.tossing import hindsight

    hit = None if row[landing] is None else hindsight(row["target"], row[landing])
    return None if hit is None else 100 * (row["speed"] - hit[2]) / row["speed"]


def summarise(rows: list[dict]) -> dict:
    """The counts and label statistics of one object set's throws (`throws`' rows)."""
    touched = sum(bool(r["crossing"] is None or r["free_flight"] is None or
                  np.linalg.norm(np.subtract(r["crossing"], r["free_flight"])) > TOUCH_M) for r in rows)
    out = {"throws": len(rows), "hits": sum(r["hit"] for r in rows), "touched": touched,
           "no_crossing": sum(r["crossing"] is None for r in rows),
           "speed_pct": float(np.median([100 * (r["speed"] / r["ballistic"] - 1) for r in rows])) if rows else None}
    for landing in ("crossing", "free_flight"):
        labels = [label_pct(r, landing) for r in rows]
        given = np.array([x for x in labels if x is not None])
        misses = [x for r, x in zip(rows, labels) if not r["hit"]]
        out[landing] = {"labels": len(given),
                        "median": float(np.median(given)) if len(given) else None,
                        "p5_p95": [float(v) for v in np.percentile(given, [5, 95])] if len(given) else None,
                        "misses_long": sum(x is not None and x < 0 for x in misses),
                        "misses_short": sum(x is not None and x >= 0 for x in misses),
                        "misses_none": sum(x is None for x in misses)}
    return out


def block(per: dict, steps: int, follow_through: str, version: int) -> str:
    """The block: {source: {set: summary}}, source "hand-placed" or a policy's row name."""
    lines = [f"Throw labels by hindsight (`python benchmarks/throw_labels.py --throws {steps} --follow-through "
             f"{follow_through} --policies NAME=FOLDER ... --readme`): {steps} steps per set, follow-through "
             f"{follow_through}, environment version {version}; hand-placed grasps spread +-5 cm along the object "
             "in a full bin thrown at the ballistic speed, and each policy's own grasps and speeds. A label is the "
             "executed speed less the ballistic speed of the landing point, in % of the executed speed (0: it came "
             "down where the ballistics aimed; negative: as if thrown too fast); misses are labelled long "
             "(negative), short (0 or more) or not at all.", "",
             "| throws by | set | throws | in the box | speed against ballistic (median) | touched a rim or wall "
             "before crossing | never crossed | landing point | labels | median | 5-95 % | misses labelled long / "
             "short / none |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    fmt = lambda v: "" if v is None else f"{round(v, 1) + 0.0:+.1f}"  # noqa: E731  (no "-0.0")
    for source, sets in per.items():
        for s, r in sets.items():
            for landing, name in (("crossing", "crossing"), ("free_flight", "free-flight")):
                x = r[landing]
                rng = "" if x["p5_p95"] is None else f"{x['p5_p95'][0]:+.1f} to {x['p5_p95'][1]:+.1f}"
                head = (f"| {source} | {s} | {r['throws']} | {r['hits']} | {fmt(r['speed_pct'])} % | {r['touched']} "
                        f"| {r['no_crossing']} " if landing == "crossing" else "| | | | | | | ")
                lines.append(f"{head}| {name} | {x['labels']} | {fmt(x['median'])} | {rng} | "
                             f"{x['misses_long']} / {x['misses_short']} / {x['misses_none']} |")
    return "\n".join(lines)


def load_policy(item: str, follow_through: str):
    """(row name, the eval method) of `--policies NAME=FOLDER`; InputError for a policy trained otherwise."""
    import json

    from evaluations import training_note

    from baselines.tossing import POLICIES
    from shelftote.errors import InputError
    from shelftote.hashing import file_sha256

    name, _, folder = item.partition("=")
    if name not in POLICIES or not folder:
        raise InputError(None, f"--policies {item!r}: expected NAME=FOLDER, NAME one of {', '.join(POLICIES)}")
    folder = Path(folder)
    if not (folder / "manifest.json").is_file() or not (folder / "model.pt").is_file():
        raise InputError(folder, "no model.pt and manifest.json (its training has not finished)")
    man = json.loads((folder / "manifest.json").read_text())
    got = man.get("environment", {}).get("follow_through", "straight")
    if got != follow_through:
        raise InputError(folder, f"trained with follow-through {got}, not {follow_through}")
    note = training_note(man)  # names a landing point other than crossing
    if man.get("config", {}).get("throw") != "physics" and "landings" not in note:  # physics-only learns no throw
        note = "; ".join(x for x in (note, "crossing landings") if x)
    print(f"  {name} ({folder}): model.pt sha256 {file_sha256(folder / 'model.pt')}", flush=True)
    policy = POLICIES[name](folder / "model.pt")
    policy.reset({})
    return f"{name} ({note + '; ' if note else ''}{man.get('steps')} steps)", policy


def main(argv=None) -> None:
    from generators.envs.toss import ENV_VERSION
    from shelftote.tossing import FOLLOW_THROUGH

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--throws", type=int, default=100, help="steps per object set")
    ap.add_argument("--follow-through", default="turning", choices=FOLLOW_THROUGH)
    ap.add_argument("--policies", nargs="*", default=[], help="NAME=FOLDER of trained throwing policies")
    ap.add_argument("--readme", action="store_true")
    a = ap.parse_args(argv)
    if a.throws < 1:
        ap.error("--throws must be at least 1")
    sources = {"hand-placed": None, **dict(load_policy(p, a.follow_through) for p in a.policies)}
    per = {}
    for source, policy in sources.items():
        for s in SETS:
            per.setdefault(source, {})[s] = summarise(throws(s, a.throws, a.follow_through, policy))
            print(f"  {source}, {s}: {per[source][s]}", flush=True)
    text = block(per, a.throws, a.follow_through, ENV_VERSION)
    print(text)
    if a.readme:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update(f"throw-labels-{a.follow_through}", text)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
