"""Reference policies of the pushing-for-grasping benchmark (thesis Chapter 4, Zeng et al. IROS 2018), trained by
trial and error in `PushGrasp-v0` (generators/envs/push_grasp.py).

Every policy maps the 224 x 224 RGB-D heightmap to dense per-pixel values for each primitive (push, grasp) at 16
rotations, with fully convolutional networks: the heightmap at its native 224 x 224 (`frame_scale` 1; policies
trained before that field existed saw it downsampled 2x), padded to the rotations' diagonal (320 x 320), turned
into the 16 angles (`shelftote.heightmap.rotate`: the action's direction
becomes horizontal), passed through one network per primitive (a color tower and a depth tower, the shared
`baselines.fcn_seg.fcn_net`), turned back and upsampled to the heightmap. Inputs are normalized as the original:
color with ImageNet's mean and std, heights as (h - 0.01) / 0.03. The action is the argmax over primitive,
rotation and pixel.

- `grasp-only`: the reactive grasping network alone (binary: will this grasp succeed), supervised by the grasp's
  outcome (self-supervised trial and error).
- `pg-reactive`: reactive push and grasp networks; push supervised by change detection (a push succeeded when the
  scene changed); at test time it pushes only when the best push's confidence is over twice the best grasp's, as
  the original.
- `vpg`: two Q-networks (push, grasp). Reward: 1 for a successful grasp, 0.5 for a push that changed the scene.
  Target: r + gamma max Q(s', .) over both primitives (0 when nothing changed, and at the end of a run), gamma
  0.5; Huber loss at the executed pixel and rotation only (for grasps also at the opposite rotation: the same
  grasp). Exploration: epsilon-greedy over the primitive, 0.5 annealed as 0.5 x 0.9998^step to 0.1 (the pixel is
  always the primitive's best). Prioritized experience replay after each step: one earlier step of the same
  primitive with the other outcome, ranked by surprise |predicted - target|, drawn by rank with a power law
  (exponent 2) towards the most surprising.
- ablations: `vpg-myopic` (gamma 0.2), `vpg-noreward` (push reward 0: pushes learn only from future grasps),
  `vpg-nodepth` (color tower only).

Optimizer: SGD, momentum 0.9, learning rate 1e-4, weight decay 2e-5 (the original code's value; the thesis
prints 2^-5). At test time (`shelftote eval --task push-grasp`) the policies keep learning from each action with
learning rate 1e-5 and no exploration or replay, and the trained weights are restored before each run, as the
thesis. The reactive policies' networks output two classes (failure, success); their cross entropy is taken at
the executed pixel only, as the original's.

The thesis's towers are ImageNet-pretrained DenseNet-121s; no weights can be downloaded here, so these towers are
small (`width` channels in the first stage) and trained from scratch, sized for 2 CPU cores. Each tower has four
stride-2 stages, so at the native heightmap its deepest features are cells of 16 heightmap pixels (3.2 cm), as
DenseNet-121's /32 features on the original's 2x upsampled heightmap; at `frame_scale` 2 they were 6.4 cm.

Deliberate differences from the original code: the replayed step's stored prediction is refreshed with its
network's value at the executed pixel (the original runs a second full forward pass and stores the map's
maximum); the last action of a run is trained on too (the original skipped it when the table came out empty), with
no future value."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from shelftote.constants import N_ROTATIONS as N_ROT
from shelftote.errors import InputError

from .replay import HeightmapStore, rank_pick
from .rotated_maps import RotatedMaps
from .training import checkpoint_for, config_from, load_checkpoint, plot_learning_curves

HEIGHTMAP = 224
PRIMITIVES = ("push", "grasp")


@dataclass(frozen=True)
class VpgConfig:
    learning: str = "reinforcement"  # reinforcement (Q-learning) | reactive (binary classification)
    grasp_only: bool = False
    gamma: float = 0.5
    push_rewards: bool = True
    depth: bool = True
    width: int = 12
    lr: float = 1e-4
    test_lr: float = 1e-5
    momentum: float = 0.9
    weight_decay: float = 2e-5
    explore_start: float = 0.5
    explore_decay: float = 0.9998
    explore_min: float = 0.1
    replay: bool = True
    n_objects: int = 10
    seed: int = 0
    # the networks see the heightmap downscaled by this (1: the native 224 x 224; checkpoints from before the
    # field existed were trained at 2, 112 x 112)
    frame_scale: int = field(default=1, metadata={"absent": 2})

    def to_json(self) -> dict:
        return asdict(self)

    @property
    def frames(self) -> RotatedMaps:
        """The rotated network frames (native: padded to 320 x 320)."""
        return RotatedMaps(HEIGHTMAP, HEIGHTMAP, self.frame_scale)


VARIANTS = {
    "grasp-only": VpgConfig(learning="reactive", grasp_only=True),
    "pg-reactive": VpgConfig(learning="reactive"),
    "vpg": VpgConfig(),
    "vpg-myopic": VpgConfig(gamma=0.2),
    "vpg-noreward": VpgConfig(push_rewards=False),
    "vpg-nodepth": VpgConfig(depth=False),
}


# --- network inputs and outputs ----------------------------------------------------------------------------------

def network_inputs(frames: RotatedMaps, color: np.ndarray, height_m: np.ndarray):
    """The heightmap in the 16 rotated network `frames`: (16x3xSxS color, 16x1xSxS heights)."""
    import torch

    from shelftote.heightmap import rotations

    c, d = frames.frame(color, height_m)
    cs = rotations(c).transpose(0, 3, 1, 2)
    ds = rotations(d)[:, None]
    return torch.from_numpy(np.ascontiguousarray(cs)), torch.from_numpy(np.ascontiguousarray(ds))


def make_net(cfg: VpgConfig):
    from .fcn_seg import fcn_net

    return fcn_net("color+depth" if cfg.depth else "color", cfg.width, 2 if cfg.learning == "reactive" else 1)


# --- the agent ---------------------------------------------------------------------------------------------------

class Agent:
    """Networks, optimizer and the learning rule of one variant. `maps(obs)` -> {"push": 16x224x224 or None,
    "grasp": 16x224x224} (Q-values, or success probabilities for the reactive variants); `choose`, `target`,
    `learn`."""

    def __init__(self, cfg: VpgConfig, lr: float | None = None):
        import torch

        self.cfg = cfg
        self.frames = cfg.frames
        torch.manual_seed(cfg.seed)
        self.nets = {"grasp": make_net(cfg)}
        if not cfg.grasp_only:
            self.nets["push"] = make_net(cfg)
        self.params = [p for k in sorted(self.nets) for p in self.nets[k].parameters()]
        self.set_lr(cfg.lr if lr is None else lr)
        for net in self.nets.values():
            net.train()  # as the original: batch statistics throughout

    def set_lr(self, lr: float) -> None:
        import torch

        self.optimizer = torch.optim.SGD(self.params, lr=lr, momentum=self.cfg.momentum,
                                         weight_decay=self.cfg.weight_decay)

    def state(self) -> dict:
        return {k: net.state_dict() for k, net in self.nets.items()}

    def load(self, state: dict) -> None:
        for k, net in self.nets.items():
            net.load_state_dict(state[k])

    def _values(self, out):
        import torch

        if self.cfg.learning == "reactive":
            return torch.softmax(out, 1)[:, 1]
        return out[:, 0]

    def maps(self, obs: dict) -> dict:
        import torch

        C, D = network_inputs(self.frames, obs["color"], obs["depth"])
        res = {"push": None}
        with torch.no_grad():
            for k, net in self.nets.items():
                res[k] = self.frames.maps(self._values(net(C, D)).numpy())
        return res

    def choose(self, maps: dict, explore: float, rng: np.random.Generator | None, testing: bool):
        """(primitive 0 push | 1 grasp, rotation, y, x), its value, explored?"""
        best = {k: float(m.max()) for k, m in maps.items() if m is not None}
        prim = "grasp"
        explored = False
        if not self.cfg.grasp_only:
            factor = 2.0 if testing and self.cfg.learning == "reactive" else 1.0
            if best["push"] > factor * best["grasp"]:
                prim = "push"
            if rng is not None and explore > 0 and rng.uniform() < explore:
                explored = True
                prim = "push" if rng.integers(0, 2) == 0 else "grasp"
        r, y, x = np.unravel_index(int(np.argmax(maps[prim])), maps[prim].shape)
        return (PRIMITIVES.index(prim), int(r), int(y), int(x)), best[prim], explored

    def target(self, primitive: int, grasp_success: bool, changed: bool, next_maps: dict | None) -> tuple[float, float]:
        """(label, reward) of an executed action: the reactive class (1 success, 0 failure), or the Q target."""
        if self.cfg.learning == "reactive":
            ok = grasp_success if primitive == 1 else changed
            return float(ok), float(ok)
        reward = (1.0 if grasp_success else 0.0) if primitive == 1 else (0.5 if changed else 0.0)
        if (not changed and not grasp_success) or next_maps is None:
            future = 0.0
        else:
            future = max(float(m.max()) for m in next_maps.values() if m is not None)
        if primitive == 0 and not self.cfg.push_rewards:
            return self.cfg.gamma * future, reward
        return reward + self.cfg.gamma * future, reward

    def learn(self, obs: dict, action, label: float) -> float:
        """One gradient step at the executed pixel (and for a grasp also at the opposite rotation); returns the
        network's value there before the step."""
        import torch

        prim, r, y, x = action
        net = self.nets[PRIMITIVES[prim]]
        C, D = network_inputs(self.frames, obs["color"], obs["depth"])
        rots = [r, (r + N_ROT // 2) % N_ROT] if prim == 1 else [r]
        self.optimizer.zero_grad()
        value = 0.0
        for k, rr in enumerate(rots):
            out = net(C[rr:rr + 1], D[rr:rr + 1])
            i, j = self.frames.pixel(rr, y, x)
            if self.cfg.learning == "reactive":
                loss = torch.nn.functional.cross_entropy(out[:, :, i, j], torch.tensor([int(label)]))
                v = float(torch.softmax(out[0, :, i, j].detach(), 0)[1])
            else:
                loss = torch.nn.functional.smooth_l1_loss(out[0, 0, i, j], torch.tensor(float(label)))
                v = float(out[0, 0, i, j].detach())
            if k == 0:
                value = v
            loss.backward()
        self.optimizer.step()
        return value


# --- training ----------------------------------------------------------------------------------------------------

@dataclass
class TrainLog:
    """One entry per executed training action (the original's transition logs)."""
    primitive: list
    rotation: list
    y: list
    x: list
    grasp_success: list
    changed: list
    reward: list
    label: list
    predicted: list
    explored: list
    run: list

    @classmethod
    def empty(cls) -> "TrainLog":
        return cls(*[[] for _ in range(11)])

    def __len__(self) -> int:
        return len(self.primitive)


LOG_COLUMNS = ("step", "run", "primitive", "rotation", "y", "x", "grasp_success", "changed", "reward", "label",
               "predicted", "explored")


def _write_log_csv(path: Path, log: TrainLog) -> None:
    from shelftote.atomic import atomic_file

    lines = [",".join(LOG_COLUMNS)]
    for s in range(len(log)):
        lines.append(f"{s},{log.run[s]},{PRIMITIVES[log.primitive[s]]},{log.rotation[s]},{log.y[s]},{log.x[s]},"
                     f"{int(log.grasp_success[s])},{int(log.changed[s])},{log.reward[s]:g},{log.label[s]:.6g},"
                     f"{log.predicted[s]:.6g},{int(log.explored[s])}")
    with atomic_file(path) as f:
        f.write("\n".join(lines) + "\n")


def replay_pick(log: TrainLog, primitive: int, reward: float, reactive: bool, rng: np.random.Generator) -> int | None:
    """The earlier step to replay after a step of `primitive` with `reward`: one of the same primitive with the
    other outcome, ranked by surprise |predicted - label| and drawn with rank ~ power law (exponent 2)."""
    if primitive == 0 and not reactive:
        other = 0.0 if reward == 0.5 else 0.5
    else:
        other = 0.0 if reward == 1.0 else 1.0
    prim = np.asarray(log.primitive[:-1])
    rew = np.asarray(log.reward[:-1], np.float64)
    idx = np.flatnonzero((prim == primitive) & (rew == other))
    if idx.size == 0:
        return None
    return rank_pick(idx, np.abs(np.asarray(log.predicted)[idx] - np.asarray(log.label)[idx]), rng)


def explore_prob(cfg: VpgConfig, step: int) -> float:
    return max(cfg.explore_start * cfg.explore_decay ** step, cfg.explore_min)


def train(name: str, out: str | Path, steps: int, cfg: VpgConfig | None = None, save_every: int = 50,
          env_config=None, log=print) -> dict:
    """Self-supervised training of variant `name` for `steps` actions in PushGrasp-v0 with random scenes of
    cfg.n_objects blocks, in `out`: checkpoint.pt (networks, optimizer, logs, random states and the scene, every
    `save_every` steps: resumable), training.csv, heightmaps/ (the replay buffer's states), model.pt and
    manifest.json (what the eval method loads), learning-curve.png. Running it again on the same `out` resumes
    from the last checkpoint and trains up to `steps`."""
    import torch

    from generators.envs.push_grasp import PushGraspConfig, PushGraspEnv
    from shelftote.atomic import atomic_file
    from shelftote.progress import track

    from .training import save_checkpoint

    if name not in VARIANTS:
        raise InputError(None, f"unknown push-grasp method {name!r}; one of {', '.join(VARIANTS)}")
    cfg = cfg or VARIANTS[name]
    out = Path(out)
    store = HeightmapStore(out / "heightmaps")
    ck_path = out / "checkpoint.pt"
    env = PushGraspEnv(env_config or PushGraspConfig(n_objects=cfg.n_objects, empty_px=300))
    agent = Agent(cfg)
    rng = np.random.default_rng(cfg.seed)
    tlog = TrainLog.empty()
    wall0 = 0.0
    if ck_path.is_file():
        ck = torch.load(ck_path, map_location="cpu", weights_only=False)
        if ck["name"] != name or config_from(VpgConfig, ck["config"], ck_path) != cfg:
            raise InputError(ck_path, f"checkpoint is of {ck['name']} with another configuration; use a new --out")
        agent.load(ck["state"])
        agent.optimizer.load_state_dict(ck["optimizer"])
        rng.bit_generator.state = ck["rng"]
        torch.set_rng_state(ck["torch_rng"])
        tlog = TrainLog(**ck["log"])
        wall0 = ck["wall_s"]
        obs, _ = env.restore(ck["scene"])
        run = ck["run"]
        log(f"resuming {name} at step {len(tlog)} from {ck_path}")
    else:
        run = 0
        obs, _ = env.reset(seed=int(rng.integers(2**31)))
    start = len(tlog)
    t0 = time.perf_counter()
    maps = agent.maps(obs)

    def save():
        state = {"name": name, "config": cfg.to_json(), "state": agent.state(),
                 "optimizer": agent.optimizer.state_dict(), "rng": rng.bit_generator.state,
                 "torch_rng": torch.get_rng_state(), "log": asdict(tlog), "scene": env.snapshot(), "run": run,
                 "wall_s": wall0 + time.perf_counter() - t0}
        with atomic_file(ck_path, "wb") as f:
            torch.save(state, f)
        _write_log_csv(out / "training.csv", tlog)

    for step in track(range(start, steps), total=steps - start, description=f"train {name}", unit="steps"):
        eps = explore_prob(cfg, step)
        action, predicted, explored = agent.choose(maps, eps, rng, testing=False)
        store.save(step, obs)
        next_obs, _, done, _, info = env.step(action)
        next_maps = None if done else agent.maps(next_obs)
        label, reward = agent.target(action[0], info["grasp_success"], info["changed"], next_maps)
        for field_, v in zip(("primitive", "rotation", "y", "x", "grasp_success", "changed", "reward", "label",
                              "predicted", "explored", "run"),
                             (*action, bool(info["grasp_success"]), bool(info["changed"]), reward, label, predicted,
                              explored, run)):
            getattr(tlog, field_).append(v)
        agent.learn(obs, action, label)
        if cfg.replay:
            k = replay_pick(tlog, action[0], reward, cfg.learning == "reactive", rng)
            if k is not None:
                prev = (tlog.primitive[k], tlog.rotation[k], tlog.y[k], tlog.x[k])
                tlog.predicted[k] = agent.learn(store.load(k), prev, tlog.label[k])
        if done:
            run += 1
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
            maps = agent.maps(obs)
        else:
            obs, maps = next_obs, next_maps  # as the original: the next choice uses the maps of the target
        if (step + 1) % save_every == 0 or step + 1 == steps:
            save()
    if not ck_path.is_file():
        save()
    wall = wall0 + time.perf_counter() - t0
    from eval.push_grasp import training_curves

    prims = [PRIMITIVES[p] for p in tlog.primitive]
    curves = training_curves(prims, tlog.grasp_success)
    plot_learning_curve(out / "learning-curve.png", {name: curves})
    n = len(tlog)
    manifest = {"steps": n, "runs": int(run), "wall_s": round(wall, 1),
                "steps_per_hour": round(3600 * (n - start) / max(time.perf_counter() - t0, 1e-9), 1) if n > start else None,
                "final_grasp_success": float(curves["grasp_success"][-1]) if n else None,
                "final_push_then_grasp_success": float(curves["push_then_grasp_success"][-1]) if n else None,
                "seed": cfg.seed, "environment": env.cfg.to_json()}
    save_checkpoint(out, name, cfg.to_json(), agent.state(), manifest)
    return manifest


def plot_learning_curve(path: Path, curves: dict[str, dict]) -> None:
    """Grasp success over the last 200 attempts (solid) and push-then-grasp success (dashed) per training step."""
    plot_learning_curves(path, curves, [("grasp_success", "grasp success", "-"),
                                        ("push_then_grasp_success", "push-then-grasp", "--")],
                         "success rate (last 200 attempts)", {"fontsize": 7, "loc": "lower right"})


# --- the eval methods --------------------------------------------------------------------------------------------

class _PushGraspPolicy:
    """A trained variant as a `push-grasp` method (eval/methods.py): restores its trained weights at each run's
    start and keeps learning from each action at the test learning rate."""

    task = "push-grasp"
    name = ""

    def __init__(self, checkpoint: str | Path | None = None):
        self.checkpoint = Path(checkpoint) if checkpoint else checkpoint_for(self.name)
        self._agent = None
        self._trained = None
        self._maps = None

    def fingerprint(self) -> str | None:
        """sha256 of the trained weights (a resumed evaluation checks it is scoring the same policy)."""
        import hashlib

        return hashlib.sha256(self.checkpoint.read_bytes()).hexdigest() if self.checkpoint.is_file() else None

    def _load(self) -> Agent:
        if self._agent is None:
            ck = load_checkpoint(self.checkpoint, f"push-grasp --method {self.name} --steps 2500")
            cfg = config_from(VpgConfig, ck["config"], self.checkpoint)
            self._agent = Agent(cfg, lr=cfg.test_lr)
            self._trained = ck["state"]
        return self._agent

    def reset(self, case: dict) -> None:
        import copy

        agent = self._load()
        agent.load(copy.deepcopy(self._trained))
        agent.set_lr(agent.cfg.test_lr)
        self._maps = None

    def act(self, obs: dict):
        agent = self._load()
        if self._maps is None or self._maps[0] is not obs:
            self._maps = (obs, agent.maps(obs))
        action, _, _ = agent.choose(self._maps[1], 0.0, None, testing=True)
        return action

    def observe(self, t: dict) -> None:
        agent = self._load()
        next_maps = None
        if not t["done"]:
            next_maps = agent.maps(t["next_obs"])
        label, _ = agent.target(t["action"][0], t["grasp_success"], t["changed"], next_maps)
        # as the original, the next choice uses these maps (made before this step's update)
        self._maps = None if next_maps is None else (t["next_obs"], next_maps)
        agent.learn(t["obs"], t["action"], label)


class GraspOnly(_PushGraspPolicy):
    """Reactive grasping FCN (binary, self-supervised by trial and error): grasps only."""
    name = "grasp-only"


class PgReactive(_PushGraspPolicy):
    """Reactive push and grasp FCNs; push supervised by change detection."""
    name = "pg-reactive"


class Vpg(_PushGraspPolicy):
    """VPG: push and grasp Q-networks over 16 rotations, Q-learning with gamma 0.5."""
    name = "vpg"


class VpgMyopic(_PushGraspPolicy):
    """VPG ablation: gamma 0.2."""
    name = "vpg-myopic"


class VpgNoReward(_PushGraspPolicy):
    """VPG ablation: no immediate push reward."""
    name = "vpg-noreward"


class VpgNoDepth(_PushGraspPolicy):
    """VPG ablation: color tower only."""
    name = "vpg-nodepth"
