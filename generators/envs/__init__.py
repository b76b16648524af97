"""Interactive environments of the thesis's later benchmarks, registered with Gymnasium on import:
`PushGrasp-v0` (Chapter 4, pushing for grasping: generators.envs.push_grasp) and `Toss-v0` (Chapter 5,
throwing: generators.envs.toss)."""

from __future__ import annotations


def register() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    import gymnasium

    if "PushGrasp-v0" not in gymnasium.registry:
        gymnasium.register(id="PushGrasp-v0", entry_point="generators.envs.push_grasp:PushGraspEnv")
    if "Toss-v0" not in gymnasium.registry:
        gymnasium.register(id="Toss-v0", entry_point="generators.envs.toss:TossEnv")


try:  # Gymnasium comes with mani-skill (the `sim` extra)
    register()
except ImportError:
    pass
