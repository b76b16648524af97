"""Speed of the pushing-for-grasping benchmark, in one process.

1. Seconds per primitive action end to end (physics, rendering, heightmap, change detection) in PushGrasp-v0 on a
   random scene of 10 blocks, beside the bare physics loop of the same steps: the seconds spent inside
   scene.step() during them (benchmarks/env_timing.py). Ratio = physics / end to end. Beside it, the seconds the
   step's count of blocks left outside the workspace takes (`objects_outside`, in every step's info).
2. One forward pass of both VPG networks over the 16 rotations (input preparation and output maps included), at
   the native 224 x 224 heightmap and, beside it in the same process, at the 2x downscale of the first policies.
3. Training steps per hour of `vpg` (action, forward passes, the update and one replayed update), over a short
   run from scratch, at both resolutions; their ratio is the cost of the native resolution.

Run: python benchmarks/push_grasp_speed.py [N_ACTIONS] [--threads N] [--readme]  (needs SHELFTOTE_VPG_DATA or the
vpg2018 download)."""

import json
import os
import sys
import time

import numpy as np


def scripted(obs, k):
    d = obs["depth"]
    y, x = np.unravel_index(int(np.argmax(d)), d.shape)
    return (0 if k % 2 else 1, k % 16, int(y), int(x))


def main(n: int = 30) -> None:
    from dataclasses import replace

    import torch
    from env_timing import policy_speed, thread_words, threads, time_steps

    from baselines import vpg as bv
    from generators.envs.push_grasp import PushGraspEnv

    torch.set_num_threads(threads(sys.argv))
    env = PushGraspEnv()
    obs, _ = env.reset(seed=3, options={"n_objects": 10})
    snap = env.snapshot()
    ts = time_steps(env, snap, scripted, n)
    t0, k = time.perf_counter(), 200
    for _ in range(k):
        env.objects_outside()
    outside_s = (time.perf_counter() - t0) / k
    # the native 224 x 224 heightmap, and the 2x downscale of the first policies
    res = policy_speed(bv, "vpg", env.obs, {s: replace(bv.VARIANTS["vpg"], frame_scale=s) for s in (1, 2)}, 5, 40)
    r = {"actions": ts["steps"], "physics_steps_per_action": round(ts["physics_steps_per_step"], 1),
         "s_per_action": round(ts["s_per_step"], 3), "s_per_action_physics": round(ts["physics_s_per_step"], 3),
         "ratio": round(ts["ratio"], 3), "s_per_action_outside_count": round(outside_s, 6), **res[1],
         "downscaled_2x": res[2],
         "train_cost_ratio": round(res[2]["train_steps_per_hour"] / res[1]["train_steps_per_hour"], 2),
         "hours_for_2500_steps": round(2500 / res[1]["train_steps_per_hour"], 2), "threads": torch.get_num_threads()}
    print(json.dumps(r))
    if "--readme" in sys.argv:
        import readme

        ended = f", {r['actions']} of {n} actions: the episode ended" if r["actions"] < n else ""
        readme.update("push-grasp-speed", f"Speed (`python benchmarks/push_grasp_speed.py {n} --threads "
                      f"{r['threads']} --readme`, {thread_words(r['threads'])}{ended}): "
                      f"{r['s_per_action']:.3f} s per primitive action end to end (physics, "
                      f"rendering, heightmap; {r['physics_steps_per_action']:.0f} physics steps), of which the physics "
                      f"engine's own steps {r['s_per_action_physics']:.3f} s (ratio {r['ratio']:.2f}) and counting the "
                      f"blocks left outside the workspace {1000 * r['s_per_action_outside_count']:.2f} ms; both "
                      f"networks over 16 rotations at the native 224 x 224 heightmap "
                      f"{r['forward_16_rotations_s']:.3f} s (2x downscaled, as the first policies: "
                      f"{r['downscaled_2x']['forward_16_rotations_s']:.3f} s); `vpg` training "
                      f"{r['train_steps_per_hour']} steps per hour at the native resolution against "
                      f"{r['downscaled_2x']['train_steps_per_hour']} downscaled ({r['train_cost_ratio']:.2f}x the "
                      f"cost), so the thesis's 2,500 steps take {r['hours_for_2500_steps']:.1f} h.")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from evaluations import run_main

    run_main(lambda: main(int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else 30))
