"""The robot-learning skeleton shared by the trial-and-error benchmarks: pushing for grasping (`baselines.vpg`,
thesis Chapter 4) and throwing (`baselines.tossing`, Chapter 5). Written once here:

- `LearnerConfig`: the fields every learner has (network width, SGD, the exploration schedule, replay, seed) and
  `explore_prob`, the epsilon-greedy schedule max(start x decay^step, min) of both originals;
- `TrainingRun`: a training folder. `checkpoint.pt` (the networks, optimizer, log, random states and the scene,
  every `save_every` steps; read with `weights_only=True`, so a crafted file cannot run code) is resumed by
  running the same command again; a checkpoint whose configuration differs (by `training.config_from`'s one rule
  for fields added since) is refused. The log is one row per executed step, written as `training.csv` by both
  benchmarks; the replay buffer's heightmaps are in `heightmaps/`. At the end: `model.pt`, `manifest.json`
  (steps, wall time, steps per hour, the environment's configuration) and `learning-curve.png`;
- `replay_other_outcome`: prioritized experience replay as both originals do it, one earlier step with the other
  outcome, ranked by surprise |predicted - label| and drawn by rank with a power law (exponent 2);
- `TrainedPolicy`: a trained variant as an eval method (its checkpoint, the sha256 `fingerprint` a resumed
  evaluation checks, loading);
- `registry`: the one table of a benchmark's variants. Each policy is a class (its name, configuration, the
  thesis's name of it, whether a reference model ships); the table gives the `shelftote.methods` entries, the
  `shelftote train` choices, the table scripts' rows and the reference-model list.

What each benchmark keeps: its environment (`generators/envs/`), its agent's networks and targets, its log row
and its metrics (`eval/push_grasp.py`, `eval/throw.py`)."""

from __future__ import annotations

import csv
import gzip
import io
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from shelftote.errors import InputError

from .replay import HeightmapStore, rank_pick
from .training import checkpoint_for, config_from, load_checkpoint, save_checkpoint


@dataclass(frozen=True)
class LearnerConfig:
    """What every trial-and-error learner is configured by. Both originals: SGD with momentum 0.9, learning rate
    1e-4, weight decay 2e-5 (the thesis prints 2^-5); epsilon-greedy exploration 0.5 x 0.9998^step down to 0.1;
    prioritized replay after each step."""

    width: int = 12
    lr: float = 1e-4
    momentum: float = 0.9
    weight_decay: float = 2e-5
    explore_start: float = 0.5
    explore_decay: float = 0.9998
    explore_min: float = 0.1
    replay: bool = True
    seed: int = 0

    def explore_prob(self, step: int) -> float:
        return max(self.explore_start * self.explore_decay ** step, self.explore_min)

    def to_json(self) -> dict:
        return asdict(self)


def plain(v):
    """`v` as plain Python data (numpy scalars and arrays to numbers and lists): what a `weights_only` torch
    checkpoint and a JSON file can hold."""
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return plain(v.tolist())
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    return v


def log_csv(fields: tuple[str, ...], rows: list[dict]) -> str:
    """The training log as CSV: a `step` column, then `fields`; booleans as 0/1, lists joined by ';', None empty."""
    def cell(v):
        if v is None:
            return ""
        if isinstance(v, bool):
            return str(int(v))
        if isinstance(v, float):
            return f"{v:.6g}"
        if isinstance(v, (list, tuple)):
            return ";".join(cell(x) for x in v)
        return str(v)

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("step", *fields))
    for s, r in enumerate(rows):
        w.writerow((s, *(cell(r.get(k)) for k in fields)))  # a field added since: empty
    return buf.getvalue()


def read_log_csv(path: str | Path) -> list[dict]:
    """A `training.csv` (or the `training.csv.gz` of `write_curve_log`) back as rows of strings (the table
    scripts' learning curves)."""
    opener = gzip.open if str(path).endswith(".gz") else open
    with opener(path, "rt", newline="") as f:
        return list(csv.DictReader(f))


def write_curve_log(log: str | Path, dest: str | Path, columns) -> None:
    """The training log `log` cut to its step and `columns` (those its learning curves are drawn from), gzipped
    into `dest`: what a shipped reference model keeps of its log, so that its curve redraws from a clone at a
    small share of the log's size. The same log gives the same bytes (no name or time in the gzip header)."""
    from shelftote.atomic import atomic_file

    text = log_csv(tuple(columns), read_log_csv(log))  # its rows are the log's steps in order
    with atomic_file(dest, "wb") as f:
        f.write(gzip.compress(text.encode(), mtime=0))


def replay_other_outcome(outcomes: np.ndarray, labels: np.ndarray, predicted: np.ndarray, rng: np.random.Generator,
                         among: np.ndarray | None = None) -> int | None:
    """The earlier step to replay after the last one (arrays over the log, the last step included): a step before
    it (where `among` is true, if given) whose outcome differs from the last step's, ranked by surprise
    |predicted - label| and drawn by rank (power law, exponent 2, towards the most surprising); None when there is
    none."""
    keep = outcomes[:-1] != outcomes[-1]
    if among is not None:
        keep &= among[:-1]
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        return None
    return rank_pick(idx, np.abs(predicted[idx] - labels[idx]), rng)


class TrainingRun:
    """One training folder: resume or start, checkpoint, and finish (model, manifest, log, learning curve)."""

    def __init__(self, out: str | Path, name: str, cfg: LearnerConfig, log_fields: tuple[str, ...], log=print):
        self.out = Path(out)
        self.name, self.cfg, self.log_fields, self.say = name, cfg, log_fields, log
        self.ck_path = self.out / "checkpoint.pt"
        self.store = HeightmapStore(self.out / "heightmaps")
        self.rows: list[dict] = []
        self.rng = np.random.default_rng(cfg.seed)
        self.wall0 = 0.0
        self.t0 = time.perf_counter()
        self.start = 0

    def resume(self, agent, env) -> dict | None:
        """Load `checkpoint.pt` if there is one into `agent` (its `load_state`), the random states, the log and
        `env`'s scene; returns the checkpoint's `extra` (the benchmark's own counters) and the restored
        observation as {"extra": ..., "obs": ...}, or None for a fresh start."""
        import torch

        if not self.ck_path.is_file():
            return None
        try:
            ck = torch.load(self.ck_path, map_location="cpu", weights_only=True)
        except Exception as e:  # noqa: BLE001  (truncated, foreign, or holding what a weights-only load refuses)
            raise InputError(self.ck_path, f"not a resumable training checkpoint ({type(e).__name__}: "
                                           f"{str(e).splitlines()[0] if str(e) else ''}); use a new --out") from None
        if not isinstance(ck, dict) or not {"name", "config", "state", "log", "scene", "rng", "torch_rng",
                                             "wall_s"} <= set(ck):
            raise InputError(self.ck_path, "not a resumable training checkpoint; use a new --out")
        if "extra" not in ck:  # networks and optimizer apart, the log by columns
            raise InputError(self.ck_path, "a training checkpoint of an older shelftote, which this version does not "
                                           "resume; use a new --out")
        if ck["name"] != self.name or config_from(type(self.cfg), ck["config"], self.ck_path) != self.cfg:
            raise InputError(self.ck_path, f"checkpoint is of {ck['name']} with another configuration; use a new --out")
        try:
            agent.load_state(ck["state"])
        except (KeyError, RuntimeError, ValueError) as e:
            raise InputError(self.ck_path, f"its weights do not fit {self.name}'s networks ({type(e).__name__}); "
                                           "use a new --out") from None
        self.rng.bit_generator.state = ck["rng"]
        torch.set_rng_state(ck["torch_rng"])
        self.rows, self.wall0 = list(ck["log"]), float(ck["wall_s"])
        obs, _ = env.restore(ck["scene"])
        self.say(f"resuming {self.name} at step {len(self.rows)} from {self.ck_path}")
        return {"extra": ck["extra"], "obs": obs}

    def started(self) -> None:
        """Mark the start of the steps timed for `steps_per_hour`: after the resume, or after any set-up such
        as pre-training (the trainers call it either way)."""
        self.start = len(self.rows)
        self.t0 = time.perf_counter()

    def wall_s(self) -> float:
        return self.wall0 + time.perf_counter() - self.t0

    def save(self, agent, env, extra: dict | None = None) -> None:
        """`checkpoint.pt` and `training.csv`, each written to a temporary name and renamed when complete."""
        import torch

        from shelftote.atomic import atomic_file

        state = {"name": self.name, "config": self.cfg.to_json(), "state": agent.full_state(),
                 "rng": plain(self.rng.bit_generator.state), "torch_rng": torch.get_rng_state(),
                 "log": plain(self.rows), "scene": plain(env.snapshot()), "extra": plain(extra or {}),
                 "wall_s": self.wall_s()}
        with atomic_file(self.ck_path, "wb") as f:
            torch.save(state, f)
        with atomic_file(self.out / "training.csv") as f:
            f.write(log_csv(self.log_fields, self.rows))

    def steps(self, total: int):
        """The steps still to run, with a progress line."""
        from shelftote.progress import track

        return track(range(len(self.rows), total), total=total - len(self.rows), description=f"train {self.name}",
                     unit="steps")

    def finish(self, agent, env, weights, summary: dict, extra: dict | None = None) -> dict:
        """model.pt and manifest.json (with `summary`, the benchmark's own final numbers); returns the manifest."""
        if not self.ck_path.is_file():
            self.save(agent, env, extra)
        n = len(self.rows)
        elapsed = time.perf_counter() - self.t0
        per_hour = round(3600 * (n - self.start) / max(elapsed, 1e-9), 1) if n > self.start else None
        manifest = {"steps": n, **summary, "wall_s": round(self.wall_s(), 1), "steps_per_hour": per_hour,
                    "seed": self.cfg.seed, "environment": env.environment()}
        return save_checkpoint(self.out, self.name, self.cfg.to_json(), weights, manifest)


class TrainedPolicy:
    """A trained variant as an eval method: `task`, `name`, `config` (the variant's training configuration),
    `thesis` (its name in the thesis's tables, or None), `ships` (a reference model is shipped), `train_hint` (the
    `shelftote train` arguments that make its checkpoint). A subclass builds its agent from `loaded()`
    and supplies the eval protocol's `reset`, `act`, `observe`."""

    task = ""
    name = ""
    config: LearnerConfig | None = None
    thesis: str | None = None
    ships = False
    train_hint = ""

    def __init__(self, checkpoint: str | Path | None = None):
        self.checkpoint = Path(checkpoint) if checkpoint else checkpoint_for(self.name)
        self._agent = None
        self._checkpoint = None

    def fingerprint(self) -> str | None:
        """sha256 of the trained weights (a resumed evaluation checks it is scoring the same policy)."""
        from shelftote.hashing import file_sha256

        return file_sha256(self.checkpoint) if self.checkpoint.is_file() else None

    def weights(self) -> list[Path]:
        return [self.checkpoint]

    def loaded(self) -> dict:
        """The checkpoint ({"config": the configuration dataclass, "state": the weights}), read once."""
        if self._checkpoint is None:
            ck = load_checkpoint(self.checkpoint, f"{self.train_hint} --method {self.name}")
            self._checkpoint = {"config": config_from(type(self.config), ck.get("config"), self.checkpoint),
                                "state": ck["state"]}
        return self._checkpoint


def registry(policies: tuple[type[TrainedPolicy], ...]) -> dict[str, type[TrainedPolicy]]:
    """{name: class} of a benchmark's policies, in table order; one name each."""
    table = {}
    for cls in policies:
        if not cls.name or cls.name in table:
            raise ValueError(f"{cls.__name__}: policy name {cls.name!r} is empty or listed twice")
        table[cls.name] = cls
    return table
