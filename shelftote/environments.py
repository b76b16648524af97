"""The interactive benchmarks' environments by id: `PushGrasp-v0` (thesis Chapter 4, pushing for grasping) and
`Toss-v0` (Chapter 5, throwing), found through the entry-point group `shelftote.environments` as methods and
tasks are found through theirs. So the evaluation tasks (eval/) and the trainers (baselines/) create an
environment without importing the package that implements it (generators/envs/, which builds SAPIEN scenes with
the generators' sensors and collision shapes): the one-way layering of docs/design.md holds.

An environment class names its configuration dataclass as `Config`; `make(id, **fields)` builds it from the
dataclass's fields. With Gymnasium installed, importing this module registers the ids with it, so
`gymnasium.make("shelftote.environments:PushGrasp-v0")` works in a fresh interpreter (Gymnasium 1.x imports the
module named before the colon; it has no plug-in entry points)."""

from __future__ import annotations

import importlib.metadata as md

from .errors import InputError

GROUP = "shelftote.environments"
# Gymnasium's time limits: PushGrasp-v0's evaluation cap for 10 blocks (5 per block, at least 50), and Toss-v0's
# test length per object set (the thesis's 1,000 steps; its episodes never end by themselves)
MAX_EPISODE_STEPS = {"PushGrasp-v0": 50, "Toss-v0": 1000}


def registered() -> dict[str, md.EntryPoint]:
    return {ep.name: ep for ep in md.entry_points(group=GROUP)}


def env_class(env_id: str):
    reg = registered()
    if env_id not in reg:
        raise InputError(None, f"unknown environment {env_id!r}; registered: {', '.join(sorted(reg)) or 'none'}")
    try:
        return reg[env_id].load()
    except ImportError as e:
        raise InputError(None, f"environment {env_id} needs the simulation extra "
                               f"(pip install 'shelftote[sim]'): {e}") from None


def config(env_id: str, **fields):
    """The configuration dataclass of `env_id` with `fields` (the others at their defaults)."""
    return env_class(env_id).Config(**fields)


def make(env_id: str, config=None, **kwargs):
    """An environment: `make("Toss-v0", config("Toss-v0", objects="balls"))`; `config` None: the defaults;
    `kwargs` go to the environment's constructor."""
    cls = env_class(env_id)
    return cls(config if config is not None else cls.Config(), **kwargs)


def register_gymnasium() -> None:
    """Register every id with Gymnasium (idempotent)."""
    import gymnasium

    for env_id, ep in registered().items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=ep.value, max_episode_steps=MAX_EPISODE_STEPS.get(env_id))


try:
    register_gymnasium()
except ImportError:  # Gymnasium comes with the `sim` extra
    pass
