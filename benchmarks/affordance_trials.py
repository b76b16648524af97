"""Suction and grasp trials per second against the bare physics loop of the same scene (same number of steps).

A tote scene of 6-8 products is settled (physics only); then N suction trials on the top of each product
and N top-down grasps at each product's centre, each from the settled state; the bare loop is scene.step()
for the same number of steps, with the same resets. Run: python benchmarks/affordance_trials.py [N]"""

import json
import os
import sys
import time

import numpy as np


def main(n: int = 20) -> None:
    from generators.affordance_trials import (DT, GripperConfig, SuctionConfig, World, grasp_physics,
                                              suction_physics)
    from generators.shelf_scene import build_and_settle, load_assets, sample_layout
    from shelftote.catalog import Catalog

    cat = Catalog()
    layout = sample_layout(2, 0, "tote", "6+", cat, duplicate_p=0.0, lean_p=0.0)
    scene, actors = build_and_settle(layout, load_assets([p.obj_id for p in layout.placements], cat, False), cat)
    w = World(scene, actors)
    s_cfg, g_cfg = SuctionConfig(), GripperConfig()
    grasp_physics(w, np.zeros(2), 0.0, 0.3, g_cfg)  # load the gripper once
    tops = [w.pose(i)[:3, 3] + [0, 0, 0.01] for i in range(len(actors))]
    t0 = time.perf_counter()
    for k in range(n):
        i = k % len(actors)
        suction_physics(w, i, tops[i], np.array([0, 0, 1.0]), s_cfg)
    t_s = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for k in range(n):
        i = k % len(actors)
        grasp_physics(w, tops[i][:2], 0.0, max(0.005, tops[i][2] - 0.04), g_cfg)
    t_g = (time.perf_counter() - t0) / n
    steps_s, steps_g = int(0.4 / DT) + int(0.6 / DT), int(0.4 / DT) + int(0.4 / DT) + int(0.2 / DT)

    def bare(steps):
        t0 = time.perf_counter()
        for _ in range(n):
            w.reset()
            for _ in range(steps):
                scene.step()
        return (time.perf_counter() - t0) / n

    b_s, b_g = bare(steps_s), bare(steps_g)
    r = {"objects": len(actors), "suction_trials_per_s": round(1 / t_s, 1),
         "suction_bare_loops_per_s": round(1 / b_s, 1), "suction_ratio": round(b_s / t_s, 3),
         "grasp_trials_per_s": round(1 / t_g, 1), "grasp_bare_loops_per_s": round(1 / b_g, 1),
         "grasp_ratio": round(b_g / t_g, 3)}
    print(json.dumps(r))
    if "--readme" in sys.argv:
        sys.path.insert(0, os.path.dirname(__file__))
        import readme

        readme.update("affordance-trials", f"Physics trials (`python benchmarks/affordance_trials.py {n} --readme`, a "
                      f"settled tote of {r['objects']} products): {r['suction_trials_per_s']} suction and "
                      f"{r['grasp_trials_per_s']} grasp trials/s, {r['suction_ratio']:.2f} and {r['grasp_ratio']:.2f} "
                      "of the bare physics loop of the same steps.")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(lambda: main(int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else 20))
