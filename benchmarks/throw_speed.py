"""Speed of the throwing benchmark, in one process: seconds per grasp-and-throw step end to end in Toss-v0 (grasp
physics, the flight and landing, settling, rendering, heightmap) beside the bare physics loop of the same
flights: the seconds spent inside scene.step() during those steps (benchmarks/env_timing.py; ratio = physics /
end to end); the network's forward pass over 16 rotations and training steps per hour of `residual-physics` over
a short run from scratch, each with the thesis's 20 mm perception cells and, in the same process, the 40 mm of the
first policies.

Run: python benchmarks/throw_speed.py [N_STEPS] [--threads N] [--readme]"""

import json
import os
import sys

import numpy as np


def main(n: int = 30) -> None:
    from dataclasses import replace

    import torch
    from env_timing import policy_speed, thread_words, threads, time_steps

    from baselines import tossing
    from generators.envs.toss import TossConfig, TossEnv
    from shelftote import tossing as T

    torch.set_num_threads(threads(sys.argv))
    env = TossEnv(TossConfig(objects="seen"))
    obs, _ = env.reset(seed=5)
    snap = env.snapshot()

    def act(obs, k):
        d = obs["depth"]
        y, x = np.unravel_index(int(np.argmax(d)), d.shape)
        tgt = np.asarray(obs["target"])
        return (k % 16, int(y), int(x), T.ballistic_speed(T.release_point(tgt), tgt))


    ts = time_steps(env, snap, act, n)
    obs = env.obs
    throws = sum(i["grasp_success"] for i in ts["infos"])  # steps that threw
    # the thesis's 20 mm perception cells, and the 40 mm of the first policies
    res = policy_speed(tossing, "residual-physics", obs,
                       {c: replace(tossing.VARIANTS["residual-physics"], cell_mm=c) for c in (20, 40)}, 3, 30)
    r = {"steps": ts["steps"], "throws": int(throws), "physics_steps_per_step": round(ts["physics_steps_per_step"], 1),
         "s_per_step": round(ts["s_per_step"], 3), "s_per_step_physics": round(ts["physics_s_per_step"], 3),
         "ratio": round(ts["ratio"], 3), **res[20], "cells_40mm": res[40],
         "train_cost_ratio": round(res[40]["train_steps_per_hour"] / res[20]["train_steps_per_hour"], 2),
         "hours_for_15000_steps": round(15000 / res[20]["train_steps_per_hour"], 2),
         "threads": torch.get_num_threads()}
    print(json.dumps(r))
    if "--readme" in sys.argv:
        import readme

        readme.update("throw-speed", f"Speed (`python benchmarks/throw_speed.py {n} --threads {r['threads']} "
                      f"--readme`, {thread_words(r['threads'])}, "
                      f"{r['throws']} of {n} steps threw): {r['s_per_step']:.3f} s per grasp-and-throw step end to end "
                      f"({r['physics_steps_per_step']:.0f} physics steps), of which the physics engine's own steps "
                      f"{r['s_per_step_physics']:.3f} s (ratio {r['ratio']:.2f}); the network over 16 rotations "
                      f"with the thesis's 20 mm perception cells {r['forward_16_rotations_s']:.3f} s (40 mm, as the "
                      f"first policies: {r['cells_40mm']['forward_16_rotations_s']:.3f} s); `residual-physics` "
                      f"training {r['train_steps_per_hour']:.0f} steps per hour at 20 mm against "
                      f"{r['cells_40mm']['train_steps_per_hour']:.0f} at 40 mm ({r['train_cost_ratio']:.2f}x the "
                      f"cost), so the thesis's 15,000 steps take {r['hours_for_15000_steps']:.1f} h.")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from evaluations import run_main

    run_main(lambda: main(int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else 30))
