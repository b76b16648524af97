"""Calibration of the tabletop environments' gripper (generators/envs/gripper.py) against the originals'
simulations, with hand-placed ("ideal") grasps, so that what the environments do is measured apart from any
learned policy:

1. ideal grasps on each isolated block shape (PushGrasp-v0: one block dropped at a random pose, then
   `PushGraspEnv.ideal_grasp`): success per shape (target >= 95 %);
2. ideal first grasps in the 11 challenging cases (each block of each case from a fresh reset): per case the
   successes, and for the failures the heightmap change against the push threshold (target: at least 90 % of
   failed grasps below it; the thesis: grasping-only completes 0 % of 5 of these cases, a failed grasp does not
   take such a cluster apart);
3. a push of an isolated block, started just beyond the 2 cm window over which the push takes its height, so
   that the closed fingers travel about 8.7 of their 10 cm in contact: how far the block moves along the
   commanded direction and across it (target: the 10 cm push moves it 10 +- 1 cm less the 1.3 cm before contact);
4. ideal grasps on each isolated throwing object (Toss-v0 with one object in the bin, `TossEnv.ideal_grasp`):
   success per object (target >= 95 %);
5. throws at the ballistic speed after hand-placed grasps in a full bin, per object set, with the object swung
   in the fingers and let go by opening (`release="fingers"`), the hand going on straight (the default) or
   turning on with the swing (`follow_through="turning"`), beside the ideal launch (`release="ideal"`);
   the grasps at the centre of mass, and spread along the object's length (uniform within +-5 cm of it on the
   rods and hammers, as a learned grasping policy spreads them): physics-only throws. The thesis's simulation,
   physics-only (its learned grasps): balls 98.6, cubes 83.5, rods 77.2, hammers 70.4 %.

The inputs: the vpg2018 blocks and test cases (SHELFTOTE_VPG_DATA or the download; their sha256 is printed) and
the seeds 0..N-1. Run: python benchmarks/calibration.py [--trials N] [--throws N] [--out M.json] [--readme]
(or --from-json M.json --readme: the block from measurements saved earlier)."""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

THESIS_PHYSICS_ONLY = {"balls": 98.6, "cubes": 83.5, "rods": 77.2, "hammers": 70.4}


def data_hash(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(list((root / "blocks").glob("*.obj")) + list((root / "test-cases").glob("*.txt"))):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def random_pose(rng, z: float = 0.1) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rng.uniform(0, 2 * np.pi, 3)).as_matrix()
    T[:3, 3] = [-0.5 + rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), z]
    return T


def stopped_on(info: dict, held: str) -> str:
    """What a failed grasp's descent met: the object itself, another object, the bin's wall, the table, or
    nothing (it closed on nothing at its depth, or the object slipped out)."""
    s = info.get("descent_stopped_on")
    if s is None:
        return "nothing"
    if "wall" in s:
        return "the bin wall"
    if s in ("table", "floor"):
        return "the table"
    return "the object itself" if s == held else "another object"


def isolated_blocks(env, trials: int) -> dict:
    from shelftote import vpg

    out = {}
    for mesh in vpg.BLOCK_MESHES:
        ok, why = 0, {}
        for seed in range(trials):
            rng = np.random.default_rng(seed)
            env.reset(seed=seed, options={"objects": [{"mesh": mesh, "pose": random_pose(rng).tolist()}]})
            name = env.objects[0].get_name()
            _, _, _, _, info = env.step(env.ideal_grasp(0))
            ok += bool(info["grasp_success"])
            if not info["grasp_success"]:
                w = stopped_on(info, name)
                why[w] = why.get(w, 0) + 1
        out[mesh] = {"grasps": trials, "successes": ok, "failed_descent_met": why}
        print(f"  isolated {mesh}: {ok}/{trials}", flush=True)
    return out


def case_first_grasps(env, data: Path) -> dict:
    from shelftote import vpg

    out = {}
    for c, n in enumerate(vpg.CASE_OBJECTS):
        case = data / "test-cases" / f"test-10-obj-{c:02d}.txt"
        rows = []
        for k in range(n):
            env.reset(seed=0, options={"case": case})
            _, _, _, _, info = env.step(env.ideal_grasp(k))
            rows.append({"success": bool(info["grasp_success"]), "change_px": int(info["change_value"])})
        out[f"{c:02d}"] = rows
        print(f"  case {c:02d}: {sum(r['success'] for r in rows)}/{n}, failed grasps' change "
              f"{[r['change_px'] for r in rows if not r['success']]}", flush=True)
    return out


def pushes(env) -> dict:
    from generators.envs.push_grasp import world_to_pixel

    out = []
    for mesh, z in (("4.obj", 0.0251), ("3.obj", 0.0126)):  # resting on the table as placed
        for r in (0, 2, 4, 8, 12):
            T = np.eye(4)
            T[:3, 3] = [-0.5, 0.0, z]
            env.reset(seed=0, options={"objects": [{"mesh": mesh, "pose": T.tolist()}]})
            e = env.objects[0]
            c0 = e.get_pose().p.copy()
            t = r * np.pi / 8
            d = np.array([np.cos(t), np.sin(t)])
            v, _ = env._mesh(mesh)
            P = e.get_pose().to_transformation_matrix()
            w = (v @ P[:3, :3].T + P[:3, 3])[:, :2] - c0[:2]
            back = float(-(w @ d).min())  # the block's extent behind its centre along d
            # the push starts where the tip comes down beside the block, not on it: its height is taken over a
            # 2 cm window around the start (PushGraspEnv.push), so the start lies 1.2 cm beyond the block's back
            # and the closed fingers (9.5 mm thick to the front of their pads) meet it after about 2 cm
            gap = 0.012 + 0.001
            start = c0[:2] - (back + gap + 0.0095) * d
            env.step((0, r, *world_to_pixel(*start)))
            moved = env.objects[0].get_pose().p[:2] - c0[:2]
            out.append({"mesh": mesh, "rotation": r, "along_m": float(moved @ d), "in_contact_m": 0.10 - gap,
                        "across_m": float(abs(d[0] * moved[1] - d[1] * moved[0]))})
    print("  pushes along: " + ", ".join(f"{p['along_m'] * 100:.1f}" for p in out) + " cm", flush=True)
    return {"pushes": out}


def isolated_throw_objects(trials: int) -> dict:
    from generators.envs.toss import TossConfig, TossEnv

    counts: dict[str, list[int]] = {}
    for objects in ("balls", "cubes", "rods", "hammers", "unseen"):
        env = TossEnv(TossConfig(objects=objects))
        for seed in range(trials if objects != "unseen" else 4 * trials):
            env.reset(seed=seed, options={"n_copies": 1})
            name, entity = env.kinds[0][0], env.objects[0].get_name()
            r, y, x = env.ideal_grasp(0)
            _, _, _, _, info = env.step((r, y, x, 2.0))
            c = counts.setdefault(name, [0, 0, {}])
            c[0] += 1
            c[1] += bool(info["grasp_success"])
            if not info["grasp_success"]:
                w = stopped_on(info, entity)
                c[2][w] = c[2].get(w, 0) + 1
    out = {k: {"grasps": v[0], "successes": v[1], "failed_descent_met": v[2]} for k, v in counts.items()}
    print("  isolated throwing objects: " + ", ".join(f"{k} {v['successes']}/{v['grasps']}" for k, v in out.items()),
          flush=True)
    return out


# the releases the physics-only throws are measured with: {key: (TossConfig fields, the block's label)}
RELEASES = {"fingers": ({"release": "fingers"}, "swung in the fingers, let go by opening, the hand on straight"),
            "fingers-turning": ({"release": "fingers", "follow_through": "turning"},
                                "swung in the fingers, let go by opening, the hand turning on"),
            "ideal": ({"release": "ideal"}, "ideal launch (the swinging hand's velocities)")}


def hand_placed_throw(env, obs: dict, along_m: float = 0.0) -> tuple:
    """The action of a physics-only throw after a hand-placed grasp (`TossEnv.ideal_grasp`, `along_m` along the
    object): the grasp and the ballistic speed of `obs`'s target."""
    from shelftote import tossing as T

    tgt = np.asarray(obs["target"])
    return (*env.ideal_grasp(along_m=along_m), T.ballistic_speed(T.release_point(tgt), tgt))


def oracle_throws(steps: int) -> dict:
    from generators.envs.toss import TossConfig, TossEnv

    out = {}
    for spread in (0.0, 0.05):
        for release in RELEASES:
            for objects in ("balls", "cubes", "rods", "hammers"):
                env = TossEnv(TossConfig(objects=objects, **RELEASES[release][0]))
                obs, _ = env.reset(seed=0)
                rng = np.random.default_rng(1)
                grasps = hits = 0
                speeds = []
                for _ in range(steps):
                    along = rng.uniform(-spread, spread) if objects in ("rods", "hammers") else 0.0
                    action = hand_placed_throw(env, obs, along)
                    v = action[3]
                    obs, reward, _, _, info = env.step(action)
                    if info["grasp_success"]:
                        grasps += 1
                        hits += int(reward)
                        if info["actual_release_speed"] is not None:  # None: it never left the fingers
                            speeds.append(info["actual_release_speed"] / v)
                ratio = float(np.median(speeds)) if speeds else None
                out[f"{spread}/{release}/{objects}"] = {"steps": steps, "grasps": grasps, "throws_in_box": hits,
                                                        "release_speed_ratio": ratio}
                print(f"  grasps spread {spread * 100:.0f} cm, {release} release, {objects}: {hits}/{grasps} throws "
                      f"in the box ({grasps}/{steps} grasps)", flush=True)
    return out


def pct(a: int, b: int) -> str:
    return f"{100.0 * a / b:.1f}" if b else "—"


def per_case(cases: dict) -> str:
    """'00 1/4, 01 1/5, ...': the successes of `case_first_grasps`' grasps, case by case."""
    return ", ".join(f"{c} {sum(x['success'] for x in rows)}/{len(rows)}" for c, rows in cases.items())


def failed_changes(cases: dict) -> list[int]:
    """The heightmap change (pixels) of each failed grasp of `case_first_grasps`."""
    return [row["change_px"] for rows in cases.values() for row in rows if not row["success"]]


def failures(per: dict) -> str:
    """What the descents of the failed grasps met, per shape that failed (the reason a target is missed)."""
    parts = [f"{k}: " + ", ".join(f"{n} on {w}" for w, n in v["failed_descent_met"].items())
             for k, v in per.items() if v["failed_descent_met"]]
    return (" Where failed grasps came down (the descent stops at its first contact; \"nothing\": it reached its "
            "depth and the object slipped out or was missed): " + "; ".join(parts) + ".") if parts else ""


def readme_block(r: dict, args) -> str:
    from generators.envs.push_grasp import PushGraspConfig

    tau = PushGraspConfig().change_px
    lines = [f"Calibration of the gripper with hand-placed grasps (`python benchmarks/calibration.py --trials "
             f"{args.trials} --throws {args.throws} --readme`; vpg2018 blocks and cases sha256 {r['data']}, "
             f"environment version {r['env_version']}).", ""]
    iso = r["isolated_blocks"]
    lines.append("Ideal grasps, isolated blocks (target >= 95 %): " + ", ".join(
        f"{m} {v['successes']}/{v['grasps']}" for m, v in iso.items()) + f"; all "
        f"{pct(sum(v['successes'] for v in iso.values()), sum(v['grasps'] for v in iso.values()))} %."
        + failures(iso))
    fails = failed_changes(r["cases"])
    below = sum(c <= tau for c in fails)
    lines.append("")
    lines.append("Ideal first grasps in the 11 challenging cases: " + per_case(r["cases"])
        + f"; of the {len(fails)} failed grasps {below} ({pct(below, len(fails))} %, target >= 90 %) changed the "
        f"heightmap by no more than the push threshold ({tau} px; largest change {max(fails) if fails else 0} px).")
    p = r["pushes"]["pushes"]
    along = [x["along_m"] * 100 for x in p]
    lines.append("")
    lines.append(f"Pushes of an isolated block (10 cm commanded, {p[0]['in_contact_m'] * 100:.1f} cm of it in contact; "
                 f"target {p[0]['in_contact_m'] * 100:.1f} +- 1 cm): moved {min(along):.1f} to {max(along):.1f} cm "
                 f"along (mean {np.mean(along):.1f}), at most {max(x['across_m'] for x in p) * 100:.1f} cm across, "
                 f"over {len(p)} pushes (blocks 4.obj and 3.obj, 5 directions each).")
    t = r["isolated_throw_objects"]
    lines.append("")
    lines.append("Ideal grasps, isolated throwing objects (target >= 95 % on the four training objects; the "
                 "unseen ones are ours): " + ", ".join(f"{k} {v['successes']}/{v['grasps']}" for k, v in t.items())
                 + "." + failures(t))
    lines += ["", f"Physics-only throws (the ballistic speed) after hand-placed grasps in a full bin ({args.throws} "
              "steps per set; throws into the target box / grasps, %; the grasps at the centre of mass, or spread "
              "uniformly within 5 cm of it along the rods and hammers):", "",
              "| grasps | release | balls | cubes | rods | hammers |", "|---|---|---|---|---|---|"]
    o = r["oracle_throws"]
    for spread, glabel in (("0.0", "at the centre of mass"), ("0.05", "spread along the object")):
        for rel, (_, label) in RELEASES.items():
            if f"{spread}/{rel}/balls" not in o:  # measured before the release was
                continue
            lines.append(f"| {glabel} | {label} | " + " | ".join(
                pct(o[f"{spread}/{rel}/{s}"]["throws_in_box"], o[f"{spread}/{rel}/{s}"]["grasps"])
                for s in THESIS_PHYSICS_ONLY) + " |")
    lines.append("| thesis: physics-only, its learned grasps | its simulation | "
                 + " | ".join(str(v) for v in THESIS_PHYSICS_ONLY.values()) + " |")
    ratios = []
    for rel, label in (("fingers", "the hand on straight"), ("fingers-turning", "turning on")):
        ratio = [o.get(f"0.0/{rel}/{s}", {}).get("release_speed_ratio") for s in THESIS_PHYSICS_ONLY]
        if any(x is not None for x in ratio):
            ratios.append(f"{label}: " + ", ".join(f"{s} {x:.2f}" for s, x in zip(THESIS_PHYSICS_ONLY, ratio)
                                                  if x is not None))
    lines += ["", "Median speed when the object left the fingers over the commanded release speed (grasps at the "
              "centre of mass), " + "; ".join(ratios)
              + " (gravity acts from the release point until the opening fingers let go)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=10, help="isolated grasps per block shape / throwing object")
    ap.add_argument("--throws", type=int, default=60, help="steps per object set and release")
    ap.add_argument("--out", default=None, help="write the measurements as JSON here")
    ap.add_argument("--from-json", help="write the block from the measurements an earlier --out saved")
    ap.add_argument("--readme", action="store_true")
    args = ap.parse_args(argv)
    if args.trials < 1 or args.throws < 1:
        ap.error("--trials and --throws must be at least 1")
    if args.from_json:
        r = json.loads(Path(args.from_json).read_text())
        args.trials, args.throws = r["args"]["trials"], r["args"]["throws"]
        return write(r, args)
    from generators.envs import push_grasp, toss
    from generators.envs.push_grasp import PushGraspEnv

    from shelftote.vpg import data_dir

    data = data_dir()
    t0 = time.perf_counter()
    env = PushGraspEnv(blocks_dir=data / "blocks")
    r = {"data": data_hash(data), "env_version": [push_grasp.ENV_VERSION, toss.ENV_VERSION],
         "args": {"trials": args.trials, "throws": args.throws}}
    print("push-grasp", flush=True)
    r["isolated_blocks"] = isolated_blocks(env, args.trials)
    r["cases"] = case_first_grasps(env, data)
    r["pushes"] = pushes(env)
    print("throw", flush=True)
    r["isolated_throw_objects"] = isolated_throw_objects(args.trials)
    r["oracle_throws"] = oracle_throws(args.throws)
    r["env_version"] = push_grasp.ENV_VERSION if push_grasp.ENV_VERSION == toss.ENV_VERSION else r["env_version"]
    print(f"{time.perf_counter() - t0:.0f} s", flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(r, indent=1))
    write(r, args)


def write(r: dict, args) -> None:
    block = readme_block(r, args)
    print(block)
    if args.readme:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update("calibration", block)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
