"""What the table benchmarks share: one evaluation (`shelftote.evaluate`, in this process) per method and
setting, written to its own folder and reused when its results.json is there (so a table benchmark resumes, and
--no-eval reads only what exists)."""

from __future__ import annotations

import contextlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from shelftote.errors import InputError, exit_status


def cached_eval(dest: Path, task: str, method: str, params: dict, run_it: bool = True,
                weights: Path | None = None) -> dict | None:
    """`shelftote.evaluate(TASK, METHOD, out=DEST, **params)`'s result, run unless DEST has one; None when it has
    none and `run_it` is off. With `weights` (the method's trained weights), a result DEST has of other weights
    is refused (InputError), not returned."""
    if not (dest / "results.json").is_file():
        if not run_it:
            return None
        import shelftote

        return shelftote.evaluate(task, method, out=dest, **params).result
    saved = json.loads((dest / "results.json").read_text())
    if weights is not None:
        from shelftote.hashing import file_sha256

        if file_sha256(weights) not in saved.get("config", {}).get("weights_sha256", {}).values():
            raise InputError(dest, f"an evaluation of other weights than {weights}'s; use another OUT")
    return saved["result"]


@contextlib.contextmanager
def environment(**variables: str):
    """Inside the block these environment variables are set (SHELFTOTE_MODELS, ...; None: unset); after it, as
    they were."""
    before = {k: os.environ.get(k) for k in variables}
    for k, v in variables.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    try:
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_command(cmd: str, cwd: Path, env: dict[str, str] | None = None) -> None:
    """A recorded `shelftote ...` or `generators ...` command line (as a manifest states it), run in this process
    in `cwd` with `env`'s variables set, as a user would type it; stops naming the command when it fails."""
    import shlex

    argv = shlex.split(cmd)
    if argv[0] == "shelftote":
        from shelftote.cli import main as run
    elif argv[0] == "generators":
        from generators.cli import main as run
    else:
        raise InputError(None, f"{cmd}: not a shelftote or generators command")
    here = Path.cwd()
    with environment(**(env or {})):
        try:
            os.chdir(cwd)
            with contextlib.redirect_stdout(None):  # its printed tables; the results are in its files
                rc = run(argv[1:])
        finally:
            os.chdir(here)
    if rc:
        raise SystemExit(f"{cmd}: exit {rc}")


def run_main(main, hard_exit: bool = False) -> None:
    """A benchmark script's entry point: run `main()`; bad input (`InputError`), an unusable path or an interruption
    leaves with one line on stderr and `exit_status`'s code (2 for bad input), a bug with its traceback. With
    `hard_exit`, a successful run leaves by os._exit once output is flushed: SAPIEN on lavapipe can crash in
    interpreter teardown after a successful run (as `generators`' own entry point does)."""
    import sys

    try:
        main()
    except (InputError, OSError, KeyboardInterrupt) as e:
        sys.stdout.flush()
        sys.exit(exit_status(Path(sys.argv[0]).stem, e))
    if hard_exit:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


def fmt(v) -> str:
    """A table cell: one decimal, a dash for what was not measured."""
    return "—" if v is None else f"{v:.1f}"


def speeds_by_row_columns(by_row: list[dict]) -> tuple[str, str]:
    """The header and the cells of `eval.throw.speeds_by_box_row`'s rows as markdown table columns: one column
    per row of boxes, "mean release speed / mean ballistic speed" (m/s), a dash where nothing was thrown."""
    head = " | ".join(f"row {i + 1} (x {r['x_m']:.2f} m)" for i, r in enumerate(by_row))
    cells = " | ".join("-" if r["throws"] == 0 else f"{r['release_speed']:.2f} / {r['ballistic_speed']:.2f}"
                       for r in by_row)
    return head, cells


def env_version(manifest: dict) -> int:
    """The environment version a policy's manifest says it was trained in (1: before versions were recorded)."""
    return manifest.get("environment", {}).get("version", 1)


def trained_label(method: str, version: int, current: int, note: str = "") -> str:
    """A table row's name: the method, the environment version it was trained in where that is not `current`,
    and `note` (how its networks differ from the current definition, e.g. their input resolution)."""
    parts = ([f"trained in environment version {version}"] if version != current else []) + ([note] if note else [])
    return method if not parts else f"{method} ({'; '.join(parts)})"


def training_note(manifest: dict) -> str:
    """'' for a policy trained as the current definition trains it by default; else how it differs: the input
    resolution it saw (configurations written before the resolution fields existed were trained at the old one, as
    `baselines.training.config_from` reads them), and a throwing policy's exploration of its release speeds and
    the landing points its throw labels came from."""
    cfg = manifest.get("config", {})
    if "learning" in cfg and cfg.get("frame_scale", 2) != 1:  # a push-grasp policy
        return "heightmap 2x downscaled"
    notes = []
    if "throw" in cfg:  # a throwing policy
        if cfg.get("cell_mm", 40) != 20:
            notes.append(f"{cfg.get('cell_mm', 40)} mm cells")
        if cfg.get("explore_throws"):
            notes.append("throws explored")
        if cfg.get("landing", "crossing") != "crossing":
            notes.append(f"{cfg['landing']} landings")
    return "; ".join(notes)


def verdict(a: float, b: float) -> str:
    """Whether a direction of the thesis holds: "yes" when `a` is above `b`, "tied" when they are equal (as two
    rates of 0 are: neither is above), "no" when `a` is below."""
    return "yes" if a > b else "tied" if a == b else "no"


def standard_errors(p: float, n: int, q: float, m: int) -> str:
    """How far apart two rates p (over n trials) and q (over m) are, in standard errors of their difference."""
    se = math.sqrt(p * (1 - p) / max(n, 1) + q * (1 - q) / max(m, 1))
    return f"{abs(p - q) / se:.1f} standard errors" if se > 0 else "no spread"


@dataclass
class Trained:
    """The policies of a benchmark as trained where the methods look ($SHELFTOTE_MODELS/NAME/): the steps of each
    finished one (manifest.json), its learning curve (from training.csv, or a shipped reference model's
    training.csv.gz), the environment version it was trained in and how else it was trained (`training_note`), the
    steps so far of those still training, and those with no training there at all."""

    steps: dict = field(default_factory=dict)
    curves: dict = field(default_factory=dict)
    unfinished: dict = field(default_factory=dict)
    absent: list = field(default_factory=list)  # no training begun where the methods look
    env_version: dict = field(default_factory=dict)
    note: dict = field(default_factory=dict)  # training_note of each

    def label(self, method: str, current: int) -> str:
        """The row's name; with its training length where the policies were not all trained equally long."""
        notes = [self.note[method]] if self.note[method] else []
        if len(set(self.steps.values())) > 1:
            notes.append(f"{self.steps[method]} steps")
        return trained_label(method, self.env_version[method], current, "; ".join(notes))

    def keep_length(self, steps: int) -> dict:
        """Drop the finished policies trained for another number of steps than `steps`; returns them as
        {name: (their steps, their environment version)}."""
        other = {m: (n, self.env_version[m]) for m, n in self.steps.items() if n != steps}
        for m in other:
            for d in (self.steps, self.curves, self.env_version, self.note):
                d.pop(m, None)
        return other


def trained_policies(policies, curve) -> Trained:
    """`Trained` of the policy names `policies`; `curve(rows)` turns a training log's rows into its curves."""
    from baselines.training import default_checkpoint
    from baselines.trial_and_error import read_log_csv

    t = Trained()
    for m in policies:
        folder = default_checkpoint(m).parent
        log = next((f for f in (folder / "training.csv", folder / "training.csv.gz") if f.is_file()), None)
        rows = read_log_csv(log) if log else []
        if not (folder / "manifest.json").is_file():
            if log:
                t.unfinished[m] = len(rows)
            else:
                t.absent.append(m)
            continue
        manifest = json.loads((folder / "manifest.json").read_text())
        t.steps[m] = manifest["steps"]
        t.env_version[m] = env_version(manifest)
        t.note[m] = training_note(manifest)
        if rows:
            t.curves[m] = curve(rows)
    return t


def pending_notes(unfinished: dict, missing: list[str], absent: list[str] = ()) -> list[str]:
    """The lines under a table naming the trainings not finished, the policies not trained where the methods
    look, and the evaluations not made."""
    notes = []
    if absent:
        notes.append("Not trained for this table (no training where the methods look): " + ", ".join(absent) + ".")
    if unfinished:
        notes.append("Not trained to the end yet (steps so far): "
                     + ", ".join(f"{m} ({n})" for m, n in unfinished.items()) + ".")
    if missing:
        notes.append("Not evaluated yet: " + ", ".join(missing) + ".")
    return notes


def learning_curve_line(figure: str, trained, no_log) -> str:
    """The tables' line on their learning-curve figure, redrawn only where some policy is trained and every trained
    one has its training log (`no_log`: those that have none), so that a run never drops a curve it cannot draw."""
    where = f"Learning curves: `benchmarks/figures/{figure}`"
    if not trained:
        return where + ", not redrawn by this run: no trained policy."
    if no_log:
        return (where + ", not redrawn by this run: no training log (training.csv, or a reference model's "
                f"training.csv.gz) beside {', '.join(no_log)}, whose curves it would have dropped.")
    return where + "."
