"""Speed of the throwing benchmark, in one process: seconds per grasp-and-throw step end to end in Toss-v0 (grasp
physics, the flight and landing, settling, rendering, heightmap) beside the bare physics loop of the same
flights: the seconds spent inside scene.step() during those steps (benchmarks/env_timing.py; ratio = physics /
end to end); the network's forward pass over 16 rotations; training steps per hour of `residual-physics` over a
short run from scratch.

Run: python benchmarks/throw_speed.py [N_STEPS] [--readme]"""

import json
import os
import sys
import tempfile
import time

import numpy as np


def main(n: int = 30) -> None:
    import torch

    from baselines import tossing
    from generators.envs.toss import TossConfig, TossEnv
    from shelftote import tossing as T

    torch.set_num_threads(os.cpu_count() or 1)
    env = TossEnv(TossConfig(objects="seen"))
    obs, _ = env.reset(seed=5)
    snap = env.snapshot()

    def act(obs, k):
        d = obs["depth"]
        y, x = np.unravel_index(int(np.argmax(d)), d.shape)
        tgt = np.asarray(obs["target"])
        return (k % 16, int(y), int(x), T.ballistic_speed(T.release_point(tgt), tgt))

    sys.path.insert(0, os.path.dirname(__file__))
    from env_timing import time_steps

    ts = time_steps(env, snap, act, n)
    obs = env.obs
    throws = sum(i["grasp_success"] for i in ts["infos"])  # steps that threw
    agent = tossing.Agent(tossing.VARIANTS["residual-physics"])
    agent.maps(obs)
    t0 = time.perf_counter()
    for _ in range(5):
        agent.maps(obs)
    t_fwd = (time.perf_counter() - t0) / 5
    with tempfile.TemporaryDirectory() as tmp:
        tossing.train("residual-physics", tmp, 3, save_every=1000, log=lambda s: None)  # warm-up
    with tempfile.TemporaryDirectory() as tmp:
        m = tossing.train("residual-physics", tmp, 30, save_every=1000, log=lambda s: None)
    r = {"steps": ts["steps"], "throws": int(throws), "physics_steps_per_step": round(ts["physics_steps_per_step"], 1),
         "s_per_step": round(ts["s_per_step"], 3), "s_per_step_physics": round(ts["physics_s_per_step"], 3),
         "ratio": round(ts["ratio"], 3),
         "forward_16_rotations_s": round(t_fwd, 3), "train_steps_per_hour": m["steps_per_hour"],
         "threads": torch.get_num_threads()}
    print(json.dumps(r))
    if "--readme" in sys.argv:
        sys.path.insert(0, os.path.dirname(__file__))
        import readme

        readme.update("throw-speed", f"Speed (`python benchmarks/throw_speed.py {n} --readme`, {r['threads']} threads, "
                      f"{r['throws']} of {n} steps threw): {r['s_per_step']:.3f} s per grasp-and-throw step end to end "
                      f"({r['physics_steps_per_step']:.0f} physics steps), of which the physics engine's own steps "
                      f"{r['s_per_step_physics']:.3f} s (ratio {r['ratio']:.2f}); the network over 16 rotations "
                      f"{r['forward_16_rotations_s']:.3f} s; `residual-physics` training {r['train_steps_per_hour']:.0f} "
                      "steps per hour.")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else 30)
