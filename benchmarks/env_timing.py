"""What the environment speed benchmarks share: stepping an environment from a snapshot with a scripted policy,
timed end to end, with the physics engine's own share of the same steps timed inside them (the environments
add up the seconds spent in scene.step(), `physics_s`), so that "the bare physics loop of the same flight" is
that very flight, not a replay from a resting scene (whose bodies sleep)."""

from __future__ import annotations

import time


def time_steps(env, snap: dict, act, n: int) -> dict:
    """`env.restore(snap)`, one untimed warm-up step (the gripper's first load), `env.restore(snap)` again, then
    up to `n` steps of `act(obs, k)` (fewer if the episode ends). Returns {"steps", "infos", "s_per_step",
    "physics_s_per_step", "physics_steps_per_step", "ratio" (physics / end to end)}."""
    obs, _ = env.restore(snap)
    env.step(act(obs, 0))
    obs, _ = env.restore(snap)
    s0, p0, t0 = env.physics_steps, env.physics_s, time.perf_counter()
    infos = []
    for k in range(n):
        obs, _, done, _, info = env.step(act(obs, k))
        infos.append(info)
        if done:
            break
    wall = time.perf_counter() - t0
    k = len(infos)
    physics = env.physics_s - p0
    return {"steps": k, "infos": infos, "s_per_step": wall / k, "physics_s_per_step": physics / k,
            "physics_steps_per_step": (env.physics_steps - s0) / k, "ratio": physics / wall}


def threads(argv: list[str]) -> int:
    """--threads N (default: every core)."""
    import os

    if "--threads" in argv:
        return int(argv[argv.index("--threads") + 1])
    return os.cpu_count() or 1


def policy_speed(module, method: str, obs: dict, configs: dict, warmup: int, steps: int) -> dict:
    """For each {key: config} of a trial-and-error learner (`module`: baselines.vpg or baselines.tossing): the
    seconds of one forward pass over the 16 rotations (`module.Agent(config).maps(obs)`, the mean of 5 after an
    untimed one), and training steps per hour of `method` over `steps` steps from scratch after an untimed
    `warmup`-step run (the scene, gripper and networks loaded once), as the shared skeleton counts them."""
    import tempfile

    out = {}
    for key, cfg in configs.items():
        agent = module.Agent(cfg)
        agent.maps(obs)
        t0 = time.perf_counter()
        for _ in range(5):
            agent.maps(obs)
        t_fwd = (time.perf_counter() - t0) / 5
        with tempfile.TemporaryDirectory() as tmp:
            module.train(method, tmp, warmup, cfg, save_every=1000, log=lambda s: None)
        with tempfile.TemporaryDirectory() as tmp:
            m = module.train(method, tmp, steps, cfg, save_every=1000, log=lambda s: None)
        out[key] = {"forward_16_rotations_s": round(t_fwd, 3), "train_steps_per_hour": round(m["steps_per_hour"])}
    return out


def thread_words(n: int) -> str:
    """"1 torch thread", "2 torch threads": how a results line names the threads it ran on."""
    return f"{n} torch thread" + ("" if n == 1 else "s")

