"""Reference policies of the throwing benchmark (thesis Chapter 5, TossingBot), trained by trial and error in
`Toss-v0` (generators/envs/toss.py).

One network, as the thesis: a perception module (color and height of the heightmap, 16 rotations: each
rotation's input is the heightmap turned so that the grasp closes horizontally), a grasping module (per pixel:
the probability that grasping there leads to a throw into the target box) and a throwing module (per pixel: a
release speed term), both on the perception module's features; the throwing module also sees the control
parameter as a constant image: the ballistic release speed v_hat of the target (eq. 5.2; residual-physics) or
the target's distance (regression). The grasp is the argmax over rotations and pixels; the release speed is
- `physics-only`: v_hat (the throwing module is not used);
- `regression`: the throwing module's value, a speed regressed from the target's distance;
- `regression-pop`: the same, first pre-trained to output the ballistic speeds of random distances;
- `residual-physics`: v_hat + delta, delta the throwing module's residual;
- `residual-physics-width`: residual-physics with the grasp supervised by the grasp's own success (the finger
  gap) instead of the throw's (the thesis's ablation, Fig. 5.8);
- `residual-physics-drag`: residual-physics trained with the environment's air drag on (for the table with
  drag, where the ballistic speed falls short and the residual has something to learn, as in the real world).

Learning (thesis, Sec. 5.3): L = L_g + y L_t at the executed pixel and rotation only; L_g binary cross entropy
of the grasp (label: the throw landed in the target box; for the ablation: the grasp held), L_t the Huber loss
of the throw (y = 1 when an object was thrown). Throw labels by hindsight: the thrown object came down through
the target plane at p; the speed that reaches p is the executed speed, so the training pass sees p's control
parameter (v_hat(p), or p's distance) and the label is the executed speed (regression) or the executed speed
minus v_hat(p) (residual). Which p (`landing`): "crossing" (the policies trained so far), where the object's
centre of mass came down through the plane, with no label when it never did; or "free-flight", where its free
flight would have come down through it, continued from before it first touched anything (Toss-v0's
`free_flight_landing`). A throw that hits a rim on the way in crosses far from where it was headed (it bounces
on), or nowhere (it stays on the rim), so the crossing labels of rods and hammers, which touch rims and walls
most, have a long tail of throws that read as thrown too fast (benchmarks/throw_labels.py). The residual's last
layer starts at zero, so that residual-physics starts as physics-only and learns only what the ballistics miss
(our choice; the thesis does not say how it was initialized).
Exploration: epsilon-greedy grasps (a random rotation and a random pixel on an
object), epsilon 0.5 x 0.9998^step down to 0.1. With `explore_throws` (off in the policies trained before it
existed), also random release speeds early in training, as the original explored its throws: each throw, with
probability 0.5 x 0.9998^step and no floor, is thrown at a speed drawn uniformly from `EXPLORE_SPEEDS_M_S`
instead of the policy's, so that a regression sees landings over the whole range of box distances (without
it, a regression that once throws near one row of boxes only sees landings there, and fits a flat speed).
Prioritized replay after each step (one earlier step with the other grasp label, ranked by surprise
|predicted - label| of its grasp, drawn with a power law). SGD momentum 0.9, learning rate 1e-4, weight decay
2e-5 (the thesis prints 2^-5). Training scenes: the seen objects mixed,
the training boxes. Testing (`shelftote eval --task throw`): no exploration, no learning.

The thesis's perception module is a 7-layer ResNet trained from scratch on a GPU; these networks are smaller,
sized for 2 CPU cores. The heightmap enters at 10 mm pixels; the perception module's features are cells of
`cell_mm` (20 mm, the thesis's; policies trained before that field existed have 40 mm cells, and keep them)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shelftote import tossing as T
from shelftote.constants import N_ROTATIONS as N_ROT
from shelftote.errors import InputError

from .rotated_maps import RotatedMaps
from .training import fitting, plot_learning_curves
from .trial_and_error import (
    LearnerConfig,
    TrainedPolicy,
    TrainingRun,
    plain,
    registry,
    replay_other_outcome,
)

H, W = T.HEIGHTMAP_SHAPE
FRAMES = RotatedMaps(H, W)  # network frames at half resolution (10 mm pixels), 128 x 128
CELL_STRIDES = {20: (1, 2, 1), 40: (1, 2, 2)}  # the perception module's block strides on 10 mm pixels
SPEED_UNIT = 3.0  # m/s: the control image and the network's speed outputs in these units
# explored throws' release speeds: every box's ballistic speed (training boxes 1.4-3.1 m/s, unseen 1.8-3.3) with a
# margin on each side
EXPLORE_SPEEDS_M_S = (1.0, 3.5)
DIST_UNIT = 1.0  # m


@dataclass(frozen=True)
class TossNetConfig(LearnerConfig):
    throw: str = "residual"  # residual | regression | physics
    pretrain: bool = False  # regression-pop
    zero_residual: bool = False  # the throwing module's last layer starts at zero (residual-physics)
    grasp_label: str = "throw"  # throw | width
    pretrain_steps: int = 1000
    objects: str = "seen"
    boxes: str = "train"
    drag: bool = False  # train with the environment's air drag on
    follow_through: str = "straight"  # the environment's, while the fingers open (shelftote.tossing.FOLLOW_THROUGH)
    explore_throws: bool = False  # random release speeds early in training (see the module's docstring)
    # the landing point a throw's label is computed from (shelftote.tossing.LANDINGS; see the module's docstring)
    landing: str = "crossing"
    # the perception module's feature cells in mm (the thesis's: 20 mm; checkpoints from before the field existed
    # were trained at 40)
    cell_mm: int = field(default=20, metadata={"absent": 40})

    def throw_explore_prob(self, step: int) -> float:
        """The probability that training step `step` throws at a random speed: the grasps' epsilon without its
        floor, so that exploring throws fades out (0.5 at the start, 0.07 at step 10,000)."""
        return self.explore_start * self.explore_decay ** step if self.explore_throws else 0.0

    def __post_init__(self):
        if self.cell_mm not in CELL_STRIDES:
            raise ValueError(f"cell_mm must be one of {sorted(CELL_STRIDES)}, not {self.cell_mm}")
        if self.landing not in T.LANDINGS:
            raise ValueError(f"landing must be one of {', '.join(T.LANDINGS)}, not {self.landing!r}")


def make_net(cfg: TossNetConfig):
    import torch
    from torch import nn

    c = cfg.width

    def block(i, o, stride):
        return nn.Sequential(nn.Conv2d(i, o, 3, stride, 1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True),
                             nn.Conv2d(o, o, 3, 1, 1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True))

    class TossNet(nn.Module):
        def __init__(self):
            super().__init__()
            s1, s2, s3 = CELL_STRIDES[cfg.cell_mm]
            self.perception = nn.Sequential(block(4, c, s1), block(c, 2 * c, s2), block(2 * c, 2 * c, s3))
            self.grasp = nn.Sequential(nn.Conv2d(2 * c, c, 3, 1, 1), nn.ReLU(inplace=True), nn.Conv2d(c, 1, 1))
            self.throw = nn.Sequential(nn.Conv2d(2 * c + 1, c, 3, 1, 1), nn.ReLU(inplace=True), nn.Conv2d(c, 1, 1))
            if cfg.zero_residual:
                nn.init.zeros_(self.throw[-1].weight)
                nn.init.zeros_(self.throw[-1].bias)

        def forward(self, x, control):
            f = self.perception(x)
            ctl = control.view(-1, 1, 1, 1).expand(f.shape[0], 1, f.shape[2], f.shape[3])
            up = lambda t: nn.functional.interpolate(t, size=x.shape[-2:], mode="bilinear", align_corners=False)
            return up(self.grasp(f))[:, 0], up(self.throw(torch.cat([f, ctl], 1)))[:, 0]

    return TossNet()


def network_inputs(color: np.ndarray, depth: np.ndarray):
    """16 x 4 x S x S: the heightmap in the 16 rotated network frames (`FRAMES`), colour and heights together."""
    import torch

    from shelftote.heightmap import rotations

    c, d = FRAMES.frame(color, depth)
    xs = rotations(np.concatenate([c, d[:, :, None]], 2)).transpose(0, 3, 1, 2)
    return torch.from_numpy(np.ascontiguousarray(xs, np.float32))


def control(cfg: TossNetConfig, release: np.ndarray, point: np.ndarray) -> float:
    """The throwing module's control parameter for a throw from `release` to `point`, in network units."""
    if cfg.throw == "regression":
        return float(np.linalg.norm(np.asarray(point[:2]) - release[:2])) / DIST_UNIT
    return T.ballistic_speed(release, point) / SPEED_UNIT


def hindsight(target, land) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The throw towards `target` that came down at `land` seen by hindsight: (its release point, the landing point
    p at the target's height, the ballistic speed v_hat(p) that reaches p); None when p is out of a 45-degree
    throw's reach."""
    target = np.asarray(target, np.float64)
    release = T.release_point(target)
    p = np.array([land[0], land[1], target[2]])
    try:
        return release, p, T.ballistic_speed(release, p)
    except ValueError:
        return None


class Agent:
    """The network, its optimizer and the learning rule of one variant."""

    def __init__(self, cfg: TossNetConfig):
        import torch

        self.cfg = cfg
        torch.manual_seed(cfg.seed)
        self.net = make_net(cfg)
        self.net.train()  # batch statistics throughout, as the VPG learners
        self.optimizer = torch.optim.SGD(self.net.parameters(), lr=cfg.lr, momentum=cfg.momentum,
                                         weight_decay=cfg.weight_decay)

    def full_state(self) -> dict:
        """The network and the optimizer (a training checkpoint)."""
        return {"net": self.net.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state(self, state: dict) -> None:
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])

    def maps(self, obs: dict) -> dict:
        """{"grasp": 16xHxW probabilities, "speed": 16xHxW release speeds (m/s) for obs' target}."""
        import torch

        target = np.asarray(obs["target"], np.float64)
        release = T.release_point(target)
        x = network_inputs(obs["color"], obs["depth"])
        with torch.no_grad():
            g, t = self.net(x, torch.tensor([control(self.cfg, release, target)], dtype=torch.float32))
        grasp = FRAMES.maps(torch.sigmoid(g).numpy())
        v_hat = T.ballistic_speed(release, target)
        if self.cfg.throw == "physics":
            speed = np.full_like(grasp, v_hat)
        elif self.cfg.throw == "regression":
            speed = FRAMES.maps(t.numpy()) * SPEED_UNIT
        else:
            speed = v_hat + FRAMES.maps(t.numpy()) * SPEED_UNIT
        return {"grasp": grasp, "speed": speed}

    def choose(self, obs: dict, maps: dict, explore: float, rng: np.random.Generator | None):
        """(rotation, y, x, release speed), the grasp's predicted value, explored?"""
        explored = rng is not None and explore > 0 and rng.uniform() < explore
        if explored:
            ys, xs = np.nonzero(obs["depth"] > 0.01)
            if len(ys):
                i = int(rng.integers(len(ys)))
                r, y, x = int(rng.integers(N_ROT)), int(ys[i]), int(xs[i])
            else:
                r, y, x = (int(v) for v in np.unravel_index(int(np.argmax(maps["grasp"])), maps["grasp"].shape))
        else:
            r, y, x = (int(v) for v in np.unravel_index(int(np.argmax(maps["grasp"])), maps["grasp"].shape))
        speed = float(np.clip(maps["speed"][r, y, x], 0.3, 10.0))
        return (r, y, x, speed), float(maps["grasp"][r, y, x]), explored

    def explore_speed(self, action, explore: float, rng: np.random.Generator):
        """`action` with, at probability `explore`, its release speed drawn from `EXPLORE_SPEEDS_M_S`; explored?
        Draws nothing from `rng` when `explore` is 0, so that a policy without throw exploration trains as it
        did before the option existed."""
        if explore <= 0 or rng.uniform() >= explore:
            return action, False
        return (*action[:3], float(rng.uniform(*EXPLORE_SPEEDS_M_S))), True

    def labels(self, action, info: dict) -> dict:
        """Grasp label, throw label and the control parameter of the throw's training pass (hindsight)."""
        g = float(info["throw_success"] if self.cfg.grasp_label == "throw" else info["grasp_success"])
        out = {"grasp": g, "throw": None, "control": None}
        land = info.get("landing" if self.cfg.landing == "crossing" else "free_flight_landing")
        if info["grasp_success"] and land is not None and self.cfg.throw != "physics":
            hit = hindsight(info["target"], land)
            if hit is None:
                return out
            release, p, v_hat = hit
            v = float(info["release_speed"])
            out["throw"] = (v if self.cfg.throw == "regression" else v - v_hat) / SPEED_UNIT
            out["control"] = control(self.cfg, release, p)
        return out

    def learn(self, obs: dict, action, lab: dict) -> float:
        """One gradient step at the executed pixel; returns the grasp's predicted probability there before it."""
        import torch

        r, y, x = action[:3]
        i, j = FRAMES.pixel(r, y, x)
        X = network_inputs(obs["color"], obs["depth"])[r:r + 1]
        ctl = lab["control"] if lab["control"] is not None else 0.0
        self.optimizer.zero_grad()
        g, t = self.net(X, torch.tensor([ctl], dtype=torch.float32))
        loss = torch.nn.functional.binary_cross_entropy_with_logits(g[0, i, j], torch.tensor(lab["grasp"]))
        if lab["throw"] is not None:
            loss = loss + torch.nn.functional.smooth_l1_loss(t[0, i, j], torch.tensor(float(lab["throw"])))
        loss.backward()
        self.optimizer.step()
        return float(torch.sigmoid(g[0, i, j].detach()))

    def pretrain_ballistics(self, obs: dict, steps: int, rng: np.random.Generator) -> None:
        """regression-pop: the throwing module fitted to the ballistic speeds of random distances (0.25-1.4 m), one
        distance per step over every pixel of one random rotation of `obs`, with its own Adam optimizer (learning
        rate 1e-3; the thesis does not say how it pre-trained), before trial and error starts. The perception
        module is left as it is: fitted to a target that is the same at every pixel, it would learn to forget where
        things are, which the grasping module needs."""
        import torch

        X = network_inputs(obs["color"], obs["depth"])
        optimizer = torch.optim.Adam(self.net.throw.parameters(), lr=1e-3)
        release = np.array([0.0, 0.0, T.RELEASE_HEIGHT_M])
        for _ in range(steps):
            r = int(rng.integers(N_ROT))
            d = float(rng.uniform(0.25, 1.4))
            v = T.ballistic_speed(release, np.array([d, 0.0, T.FLOOR_Z + T.BOX_HEIGHT_M])) / SPEED_UNIT
            optimizer.zero_grad()
            _, t = self.net(X[r:r + 1], torch.tensor([d / DIST_UNIT], dtype=torch.float32))
            loss = torch.nn.functional.smooth_l1_loss(t[0], torch.full_like(t[0], v))
            loss.backward()
            optimizer.step()


# --- training ----------------------------------------------------------------------------------------------------

LOG_FIELDS = ("rotation", "y", "x", "release_speed", "ballistic_speed", "object", "grasp_success", "target_box",
              "landed_box", "throw_success", "grasp_label", "throw_label", "control", "predicted", "explored",
              "grasp_point", "speed_explored")


def _row(action, info: dict, lab: dict, predicted: float, explored: bool, speed_explored: bool) -> dict:
    return plain({"rotation": action[0], "y": action[1], "x": action[2], "release_speed": info["release_speed"],
                  "ballistic_speed": info["ballistic_speed"], "object": info["object"],
                  "grasp_success": bool(info["grasp_success"]), "target_box": info["target_box"],
                  "landed_box": info["landed_box"], "throw_success": bool(info["throw_success"]),
                  "grasp_label": lab["grasp"], "throw_label": lab["throw"], "control": lab["control"],
                  "predicted": predicted, "explored": bool(explored), "grasp_point": info.get("grasp_point"),
                  "speed_explored": bool(speed_explored)})


def replay_pick(rows: list[dict], rng: np.random.Generator) -> int | None:
    """After a step, an earlier one with the other grasp label, by surprise of its grasp prediction
    (`trial_and_error.replay_other_outcome`)."""
    lab = np.array([r["grasp_label"] for r in rows], np.float64)
    return replay_other_outcome(lab, lab, np.array([r["predicted"] for r in rows], np.float64), rng)


def train(name: str, out: str | Path, steps: int, cfg: TossNetConfig | None = None, save_every: int = 50,
          env_config=None, log=print) -> dict:
    """Trial-and-error training of variant `name` for `steps` grasp-and-throw steps in Toss-v0, in `out` (a
    `trial_and_error.TrainingRun`: checkpoint.pt every `save_every` steps, resumable by running it again with the
    same `out`; training.csv; heightmaps/; model.pt and manifest.json; learning-curve.png)."""
    from shelftote import environments

    if name not in VARIANTS:
        raise InputError(None, f"unknown throw method {name!r}; one of {', '.join(VARIANTS)}")
    cfg = cfg or VARIANTS[name]
    env = environments.make("Toss-v0", env_config or environments.config(
        "Toss-v0", objects=cfg.objects, boxes=cfg.boxes, drag=cfg.drag, follow_through=cfg.follow_through))
    agent = Agent(cfg)
    tr = TrainingRun(out, name, cfg, LOG_FIELDS, log)
    resumed = tr.resume(agent, env)
    if resumed:
        obs = resumed["obs"]
    else:
        obs, _ = env.reset(seed=int(tr.rng.integers(2**31)))
        if cfg.pretrain:
            agent.pretrain_ballistics(obs, cfg.pretrain_steps, tr.rng)
    tr.started()
    for step in tr.steps(steps):
        maps = agent.maps(obs)
        action, predicted, explored = agent.choose(obs, maps, cfg.explore_prob(step), tr.rng)
        action, speed_explored = agent.explore_speed(action, cfg.throw_explore_prob(step), tr.rng)
        tr.store.save(step, obs)
        next_obs, _, _, _, info = env.step(action)
        lab = agent.labels(action, info)
        tr.rows.append(_row(action, info, lab, predicted, explored, speed_explored))
        agent.learn(obs, action, lab)
        if cfg.replay:
            k = replay_pick(tr.rows, tr.rng)
            if k is not None:
                r = tr.rows[k]
                r["predicted"] = agent.learn(tr.store.load(k), (r["rotation"], r["y"], r["x"]),
                                             {"grasp": r["grasp_label"], "throw": r["throw_label"],
                                              "control": r["control"]})
        obs = next_obs
        if (step + 1) % save_every == 0 or step + 1 == steps:
            tr.save(agent, env)
    from eval.throw import training_curves

    curves = training_curves(tr.rows)
    plot_learning_curve(tr.out / "learning-curve.png", {name: curves})
    n = len(tr.rows)
    return tr.finish(agent, env, agent.net.state_dict(), {
        "final_grasp_success": float(curves["grasp_success"][-1]) if n else None,
        "final_throw_success": float(curves["throw_success"][-1])
        if n and np.isfinite(curves["throw_success"][-1]) else None})


CURVE_COLUMNS = ("grasp_success", "throw_success")  # the training log's columns its learning curves are drawn from


def plot_learning_curve(path: Path, curves: dict[str, dict]) -> None:
    """Throw success (solid) and grasp success (dashed) over the last 1,000 attempts, per training step."""
    plot_learning_curves(path, curves, [("throw_success", "throw success", "-"),
                                        ("grasp_success", "grasp success", "--")],
                         "success rate (last 1,000 attempts)", {"fontsize": 6, "loc": "lower right", "ncol": 2})


# --- the eval methods --------------------------------------------------------------------------------------------

class ThrowPolicy(TrainedPolicy):
    """A trained variant as a `throw` method (eval/methods.py): greedy grasps, its release speeds, no learning."""

    task = "throw"
    train_hint = "throw --steps 4000"

    def _load(self) -> Agent:
        if self._agent is None:
            ck = self.loaded()
            with fitting(self.checkpoint):
                agent = Agent(ck["config"])
                agent.net.load_state_dict(ck["state"])
            self._agent = agent
        return self._agent

    def reset(self, info: dict) -> None:
        self._load()

    def act(self, obs: dict):
        agent = self._load()
        action, _, _ = agent.choose(obs, agent.maps(obs), 0.0, None)
        return action

    def observe(self, transition: dict) -> None:
        pass


# --- the policies: one class each, one row each in POLICIES --------------------------------------------------------

class Regression(ThrowPolicy):
    """Throwing network regresses the release speed from the target's distance."""
    name, thesis, ships = "regression", "regression", True
    config = TossNetConfig(throw="regression")


class RegressionPop(ThrowPolicy):
    """Regression pre-trained on the ballistic speeds."""
    name, thesis, ships = "regression-pop", "regression-PoP", True
    config = TossNetConfig(throw="regression", pretrain=True)


class PhysicsOnly(ThrowPolicy):
    """Grasping network + the ballistic release speed (eq. 5.2)."""
    name, thesis, ships = "physics-only", "physics-only", True
    config = TossNetConfig(throw="physics")


class ResidualPhysics(ThrowPolicy):
    """Ballistic release speed plus a learned residual (TossingBot)."""
    name, thesis, ships = "residual-physics", "residual-physics", True
    config = TossNetConfig(zero_residual=True)


class ResidualPhysicsWidth(ThrowPolicy):
    """Residual physics, grasps supervised by the grasp's success instead of the throw's (ablation)."""
    name, ships = "residual-physics-width", True
    config = TossNetConfig(zero_residual=True, grasp_label="width")


class ResidualPhysicsDrag(ThrowPolicy):
    """Residual physics trained with air drag on."""
    name, ships = "residual-physics-drag", True
    config = TossNetConfig(zero_residual=True, drag=True)


POLICIES = registry((Regression, RegressionPop, PhysicsOnly, ResidualPhysics, ResidualPhysicsWidth,
                     ResidualPhysicsDrag))  # the tables' order
# which policies benchmarks/throw_tables.py evaluates beyond Tables 5.1 and 5.2 (those trained without drag)
UNSEEN_BOXES = ("regression-pop", "physics-only", "residual-physics")  # Table 5.5
WITH_DRAG = ("physics-only", "residual-physics", "residual-physics-drag")  # evaluated with air drag on
VARIANTS = {name: cls.config for name, cls in POLICIES.items()}
