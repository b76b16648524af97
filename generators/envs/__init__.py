"""Interactive environments of the thesis's later benchmarks, registered with Gymnasium on import:
`PushGrasp-v0` (Chapter 4, pushing for grasping: generators.envs.push_grasp)."""

from __future__ import annotations


def register() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    import gymnasium

    if "PushGrasp-v0" not in gymnasium.registry:
        gymnasium.register(id="PushGrasp-v0", entry_point="generators.envs.push_grasp:PushGraspEnv")


try:  # Gymnasium comes with mani-skill (the `sim` extra)
    register()
except ImportError:
    pass
