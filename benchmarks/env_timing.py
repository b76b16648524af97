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
