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
- `shelftote train push-grasp --heuristic-bootstrap` (the original's `--heuristic_bootstrap`, off by default in
  both): in training, when the primitive chosen has changed nothing in its last two tries (counts starting at 2
  and 2, reset on a new scene), the original's hand-made rule places it instead of the network
  (`heuristic_action`); the step is learned from as any other and logged with `heuristic` 1. The original's code
  notes it is "typically not necessary and can reduce final performance"; it is here against the collapse of a
  seed whose grasps never succeed early (benchmarks/heuristic_bootstrap.py).

Optimizer: SGD, momentum 0.9, learning rate 1e-4, weight decay 2e-5 (the original code's value; the thesis
prints 2^-5). At test time (`shelftote eval --task push-grasp`) the policies keep learning from each action, with
no exploration or replay, and the trained weights are restored before each run, as the original. Their test
learning rate is the original code's, 1e-4 (`PushGraspPolicy.test_lr`): the thesis prints 1e-5, but the code
that made its numbers makes one optimizer with 1e-4 and keeps it in testing. It matters where a greedy policy
repeats an action that changes nothing: at 1e-5 the learning does not move it off that pixel within the 10
tries before the no-change stop (benchmarks/push_grasp_tables.py measures the tables with it). The reactive
policies' networks output two classes (failure, success); their cross entropy is taken at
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

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from shelftote.constants import N_ROTATIONS as N_ROT
from shelftote.errors import InputError

from .rotated_maps import RotatedMaps
from .training import fitting, plot_learning_curves
from .trial_and_error import (
    LearnerConfig,
    TrainedPolicy,
    TrainingRun,
    registry,
    replay_other_outcome,
)

HEIGHTMAP = 224
PRIMITIVES = ("push", "grasp")


@dataclass(frozen=True)
class VpgConfig(LearnerConfig):
    learning: str = "reinforcement"  # reinforcement (Q-learning) | reactive (binary classification)
    grasp_only: bool = False
    gamma: float = 0.5
    push_rewards: bool = True
    depth: bool = True
    n_objects: int = 10
    # the networks see the heightmap downscaled by this (1: the native 224 x 224; checkpoints from before the
    # field existed were trained at 2, 112 x 112)
    frame_scale: int = field(default=1, metadata={"absent": 2})
    # the original's --heuristic_bootstrap (off by default there and here): in training, a primitive whose last
    # two tries changed nothing is placed by a hand-made rule instead of the network (`heuristic_action`)
    heuristic_bootstrap: bool = False
    # recorded by checkpoints made before the test-time learning rate became the evaluation's (PushGraspPolicy)
    RETIRED: ClassVar[tuple[str, ...]] = ("test_lr",)

    @property
    def frames(self) -> RotatedMaps:
        """The rotated network frames (native: padded to 320 x 320)."""
        return RotatedMaps(HEIGHTMAP, HEIGHTMAP, self.frame_scale)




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


# --- the original's hand-made push and grasp (its --heuristic_bootstrap) -------------------------------------------

HEURISTIC_REACH_M = 0.05  # the original's 25 pixels at 2 mm: how far beside the pixel its rules look
HEURISTIC_STEP_M = 0.02  # the height difference they look for


def heuristic_action(frames: RotatedMaps, height_m: np.ndarray, primitive: int) -> tuple[int, int, int]:
    """(rotation, y, x) of the original trainer's push or grasp heuristic on a heightmap (m above the table).
    In each rotated frame (the action's direction along +x): a push where the height 5 cm ahead is 2 cm above the
    pixel's (free space before an object), a grasp where the pixel is 2 cm above the heights 5 cm to either side
    along the closing direction (an object with room for the fingers); the marks summed over a 25 x 25 pixel
    (5 cm) box, turned back, and the best over rotations and pixels. The frames are the networks' (padded, at
    `frames.scale`), the heights turned as the networks' inputs are (bilinear)."""
    import cv2

    from shelftote.heightmap import rotations

    rot = rotations(frames.heights(height_m))  # metres, in the 16 frames
    k = max(1, int(round(HEURISTIC_REACH_M / (0.002 * frames.scale))))
    ahead = np.zeros_like(rot)
    ahead[:, :, :-k] = rot[:, :, k:]
    if primitive == 0:
        marks = ahead - rot > HEURISTIC_STEP_M
    else:
        behind = np.zeros_like(rot)
        behind[:, :, k:] = rot[:, :, :-k]
        marks = (rot - ahead > HEURISTIC_STEP_M) & (rot - behind > HEURISTIC_STEP_M)
    box = 2 * (k // 2) + 1
    summed = np.stack([cv2.boxFilter(m.astype(np.float32), -1, (box, box), normalize=False,
                                     borderType=cv2.BORDER_CONSTANT) for m in marks])
    values = frames.maps(summed)
    r, y, x = np.unravel_index(int(np.argmax(values)), values.shape)
    return int(r), int(y), int(x)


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

    def full_state(self) -> dict:
        """The networks and the optimizer (a training checkpoint)."""
        return {"nets": self.state(), "optimizer": self.optimizer.state_dict()}

    def load_state(self, state: dict) -> None:
        self.load(state["nets"])
        self.optimizer.load_state_dict(state["optimizer"])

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

LOG_FIELDS = ("run", "primitive", "rotation", "y", "x", "grasp_success", "changed", "reward", "label", "predicted",
              "explored", "heuristic")  # one row per executed training action (the original's transition logs)


def replay_pick(rows: list[dict], rng: np.random.Generator) -> int | None:
    """The earlier step to replay after the last one: one of the same primitive with the other outcome (reward),
    by surprise |predicted - label| (`trial_and_error.replay_other_outcome`)."""
    prim = np.array([r["primitive"] for r in rows])
    return replay_other_outcome(np.array([r["reward"] for r in rows], np.float64),
                                np.array([r["label"] for r in rows], np.float64),
                                np.array([r["predicted"] for r in rows], np.float64), rng, among=prim == prim[-1])


def train(name: str, out: str | Path, steps: int, cfg: VpgConfig | None = None, save_every: int = 50,
          env_config=None, log=print) -> dict:
    """Self-supervised training of variant `name` for `steps` actions in PushGrasp-v0 with random scenes of
    cfg.n_objects blocks, in `out` (a `trial_and_error.TrainingRun`: checkpoint.pt every `save_every` steps,
    resumable by running it again with the same `out`; training.csv; heightmaps/; model.pt and manifest.json;
    learning-curve.png)."""
    from shelftote import environments

    if name not in VARIANTS:
        raise InputError(None, f"unknown push-grasp method {name!r}; one of {', '.join(VARIANTS)}")
    cfg = cfg or VARIANTS[name]
    env = environments.make("PushGrasp-v0", env_config or environments.config("PushGrasp-v0", n_objects=cfg.n_objects,
                                                                               empty_px=300))
    agent = Agent(cfg)
    tr = TrainingRun(out, name, cfg, LOG_FIELDS, log)
    resumed = tr.resume(agent, env)
    # the original's no_change_count of pushes and grasps, for the heuristic bootstrap (2 and 2 at the start)
    no_change = [2, 2]
    if resumed:
        obs, run = resumed["obs"], int(resumed["extra"]["run"])
        no_change = list(resumed["extra"].get("no_change", no_change))
    else:
        run = 0
        obs, _ = env.reset(seed=int(tr.rng.integers(2**31)))
    tr.started()
    maps = agent.maps(obs)
    for step in tr.steps(steps):
        action, predicted, explored = agent.choose(maps, cfg.explore_prob(step), tr.rng, testing=False)
        heuristic = cfg.heuristic_bootstrap and no_change[action[0]] >= 2
        if heuristic:
            no_change[action[0]] = 0
            action = (action[0], *heuristic_action(agent.frames, obs["depth"], action[0]))
            predicted = float(maps[PRIMITIVES[action[0]]][action[1:]])
        tr.store.save(step, obs)
        next_obs, _, done, _, info = env.step(action)
        no_change[action[0]] = 0 if info["changed"] else no_change[action[0]] + 1
        next_maps = None if done else agent.maps(next_obs)
        label, reward = agent.target(action[0], info["grasp_success"], info["changed"], next_maps)
        tr.rows.append({"run": run, "primitive": PRIMITIVES[action[0]], "rotation": action[1], "y": action[2],
                        "x": action[3], "grasp_success": bool(info["grasp_success"]), "changed": bool(info["changed"]),
                        "reward": reward, "label": label, "predicted": predicted, "explored": explored,
                        "heuristic": heuristic})
        agent.learn(obs, action, label)
        if cfg.replay:
            k = replay_pick(tr.rows, tr.rng)
            if k is not None:
                r = tr.rows[k]
                prev = (PRIMITIVES.index(r["primitive"]), r["rotation"], r["y"], r["x"])
                r["predicted"] = agent.learn(tr.store.load(k), prev, r["label"])
        if done:
            run += 1
            no_change = [0, 0]  # as the original, on a new scene
            obs, _ = env.reset(seed=int(tr.rng.integers(2**31)))
            maps = agent.maps(obs)
        else:
            obs, maps = next_obs, next_maps  # as the original: the next choice uses the maps of the target
        if (step + 1) % save_every == 0 or step + 1 == steps:
            tr.save(agent, env, {"run": run, "no_change": no_change})
    from eval.push_grasp import training_curves

    curves = training_curves([r["primitive"] for r in tr.rows], [r["grasp_success"] for r in tr.rows])
    plot_learning_curve(tr.out / "learning-curve.png", {name: curves})
    n = len(tr.rows)
    return tr.finish(agent, env, agent.state(), {
        "runs": int(run),
        "final_grasp_success": float(curves["grasp_success"][-1]) if n else None,
        "final_push_then_grasp_success": float(curves["push_then_grasp_success"][-1]) if n else None},
        {"run": run, "no_change": no_change})


CURVE_COLUMNS = ("primitive", "grasp_success")  # the training log's columns its learning curves are drawn from


def plot_learning_curve(path: Path, curves: dict[str, dict]) -> None:
    """Grasp success over the last 200 attempts (solid) and push-then-grasp success (dashed) per training step."""
    plot_learning_curves(path, curves, [("grasp_success", "grasp success", "-"),
                                        ("push_then_grasp_success", "push-then-grasp", "--")],
                         "success rate (last 200 attempts)", {"fontsize": 7, "loc": "lower right"})


# --- the eval methods --------------------------------------------------------------------------------------------

class PushGraspPolicy(TrainedPolicy):
    """A trained variant as a `push-grasp` method (eval/methods.py): restores its trained weights at each run's
    start and keeps learning from each action at the test learning rate."""

    task = "push-grasp"
    train_hint = "push-grasp --steps 2500"
    test_lr = 1e-4  # the original code's (its one optimizer, made with 1e-4, learns in testing too)

    def __init__(self, checkpoint: str | Path | None = None):
        super().__init__(checkpoint)
        self._maps = None

    def _load(self) -> Agent:
        if self._agent is None:
            ck = self.loaded()
            with fitting(self.checkpoint):
                agent = Agent(ck["config"], lr=self.test_lr)
                agent.load(ck["state"])  # checked here; each run's reset loads a fresh copy
            self._agent = agent
        return self._agent

    def reset(self, case: dict) -> None:
        import copy

        agent = self._load()
        agent.load(copy.deepcopy(self.loaded()["state"]))
        agent.set_lr(self.test_lr)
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


# --- the policies: one class each, one row each in POLICIES --------------------------------------------------------

class GraspOnly(PushGraspPolicy):
    """Reactive grasping FCN (binary, self-supervised by trial and error): grasps only."""
    name, thesis, ships = "grasp-only", "grasping-only", True
    config = VpgConfig(learning="reactive", grasp_only=True)


class PgReactive(PushGraspPolicy):
    """Reactive push and grasp FCNs; push supervised by change detection."""
    name, thesis, ships = "pg-reactive", "P+G reactive", True
    config = VpgConfig(learning="reactive")


class VpgMyopic(PushGraspPolicy):
    """VPG ablation: gamma 0.2."""
    name, thesis, ships = "vpg-myopic", "VPG-myopic", True
    config = VpgConfig(gamma=0.2)


class Vpg(PushGraspPolicy):
    """VPG: push and grasp Q-networks over 16 rotations, Q-learning with gamma 0.5."""
    name, thesis, ships = "vpg", "VPG", True
    config = VpgConfig()


class VpgNoReward(PushGraspPolicy):
    """VPG ablation: no immediate push reward."""
    name, ships = "vpg-noreward", True
    config = VpgConfig(push_rewards=False)


class VpgNoDepth(PushGraspPolicy):
    """VPG ablation: color tower only."""
    name, ships = "vpg-nodepth", True
    config = VpgConfig(depth=False)


POLICIES = registry((GraspOnly, PgReactive, VpgMyopic, Vpg, VpgNoReward, VpgNoDepth))  # the tables' order
TABLE_4_1 = ("grasp-only", "pg-reactive", "vpg")  # the policies benchmarks/push_grasp_tables.py runs on random-30
VARIANTS = {name: cls.config for name, cls in POLICIES.items()}
