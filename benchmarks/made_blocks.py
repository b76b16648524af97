"""The re-made toy blocks (generators/envs/blocks.py, what PushGrasp-v0 uses where vpg2018 is not downloaded)
against the original meshes: their geometry, and the gripper's ideal grasps on them beside the same grasps on
the originals (calibration.py's parts 1 and 2, run on both block sets in one process).

The inputs: the vpg2018 blocks and test cases (SHELFTOTE_VPG_DATA or the download; their sha256 is printed) and
the seeds 0..N-1. Run: python benchmarks/made_blocks.py [--trials N] [--readme]"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import calibration  # noqa: E402


def measure(trials: int) -> dict:
    from generators.envs.blocks import compare
    from generators.envs.push_grasp import PushGraspEnv
    from shelftote import vpg

    data = vpg.data_dir()
    if not all((data / "blocks" / m).is_file() for m in vpg.BLOCK_MESHES):
        from shelftote.errors import InputError

        raise InputError(data / "blocks", "the vpg2018 blocks are not here (shelftote download vpg2018, or set "
                                          "SHELFTOTE_VPG_DATA)")
    r = {"data": calibration.data_hash(data), "trials": trials,
         "geometry": {m: compare(m, str(data / "blocks" / m)) for m in vpg.BLOCK_MESHES}}
    for label, env in (("original", PushGraspEnv(blocks_dir=data / "blocks")),
                       ("made", PushGraspEnv(made_blocks=True))):
        print(label, flush=True)
        r[label] = {"blocks": env.blocks(), "isolated": calibration.isolated_blocks(env, trials),
                    "cases": calibration.case_first_grasps(env, data)}
    return r


def block(r: dict, trials: int) -> str:
    from generators.envs.push_grasp import PushGraspConfig

    tau = PushGraspConfig().change_px
    g = r["geometry"]
    lines = [f"The re-made blocks against the originals (`python benchmarks/made_blocks.py --trials {trials} "
             f"--readme`; vpg2018 blocks and cases sha256 {r['data']}; re-made set sha256 "
             f"{r['made']['blocks']['sha256'][:12]}):", "",
             "| block | volume, made / original (cm^3) | centres of mass apart (mm) | surface distance, mean / largest "
             "(mm) | ideal grasps, made | ideal grasps, original |", "|---|---|---|---|---|---|"]
    for m, x in g.items():
        d = [x["made_to_original_mm"], x["original_to_made_mm"]]
        a, b = r["made"]["isolated"][m], r["original"]["isolated"][m]
        lines.append(f"| {m} | {x['volume_cm3'][0]:.1f} / {x['volume_cm3'][1]:.1f} | {x['centre_of_mass_mm']:.2f} | "
                     f"{max(e['mean'] for e in d):.2f} / {max(e['max'] for e in d):.2f} | "
                     f"{a['successes']}/{a['grasps']} | {b['successes']}/{b['grasps']} |")
    lines.append("")
    for label in ("made", "original"):
        cases = r[label]["cases"]
        fails = calibration.failed_changes(cases)
        n = sum(len(rows) for rows in cases.values())
        below = sum(c <= tau for c in fails)
        lines.append(f"Ideal first grasps in the 11 challenging cases, {label} blocks: {n - len(fails)}/{n} succeeded ("
                     + calibration.per_case(cases)
                     + f"); {below} of the {len(fails)} failed grasps ({calibration.pct(below, len(fails))} %) "
                     f"changed the heightmap by no more than the push threshold ({tau} px).")
        lines.append("")
    lines.append("Surface distance: both ways, over 20,000 points sampled on each surface; the larger of the two.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=10, help="isolated grasps per block shape and block set")
    ap.add_argument("--readme", action="store_true")
    args = ap.parse_args(argv)
    if args.trials < 1:
        ap.error("--trials must be at least 1")
    t0 = time.perf_counter()
    r = measure(args.trials)
    print(f"{time.perf_counter() - t0:.0f} s", flush=True)
    text = block(r, args.trials)
    print(text)
    if args.readme:
        import readme

        readme.update("made-blocks", text)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
