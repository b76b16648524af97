"""Metrics of the pushing-for-grasping benchmark (thesis Chapter 4), as the original evaluators define them.

Test runs (`evaluate.py` of visual-pushing-grasping): a run is the actions between two resets of the scene. It is
completed when its successful grasps number at least the objects of its case (`num_obj_complete`). Over a set of
runs:
- completion: completed runs / runs;
- grasp success: per run, successful grasps / grasp attempts, averaged over the completed runs only;
- action efficiency: per run, objects / actions executed, averaged over the completed runs only;
- grasp-to-push ratio: per run, grasps / actions, averaged over the completed runs only.
The original divides by zero (and stops) on a run without a grasp; here such a run has grasp success 0 (it
cannot be completed, so the averages do not see it). Averages over no completed run are None.

How each run ended (ours, not the original's: a diagnostic beside the rates, `ending`): completed; "no change",
the environment's stop (the pushes and grasps without change since that primitive's last change add up to more
than `max_no_change`, replayed from the log's changed column as PushGrasp-v0 counts them); "action cap", a run
of as many actions as the evaluation's cap; else "other" (the log ends for another reason: the workspace
cleared with objects left ungrasped, or a cap the log does not say).

Training curves (`plot.py`), at each step s of a training log (one row per executed action, in order):
- grasp success: the successful grasps among the last 200 grasp attempts before s, divided by
  min(200, max(s, 1)), and, for s < 200, weighted by s / 200 (so a success rate over "the last 200 attempts"
  that starts at 0 and does not jump on the first few grasps);
- push-then-grasp success: the same over the grasps that directly follow a push.
These are the original's formulas exactly; we compute them for every step of the log (the original plotter
leaves out a log's last two rows, which it did not trust to be complete)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shelftote.vpg import MAX_NO_CHANGE

from .curves import success_over_last

INTERVAL = 200
ENDINGS = ("completed", "no change", "action cap", "other")


@dataclass(frozen=True)
class RunStats:
    case: str
    run: int
    objects: int
    actions: int
    grasps: int
    successes: int
    ended: str = "other"

    @property
    def completed(self) -> bool:
        return self.successes >= self.objects

    @property
    def grasp_success(self) -> float:
        return self.successes / self.grasps if self.grasps else 0.0

    @property
    def action_efficiency(self) -> float:
        return self.objects / self.actions if self.actions else 0.0

    @property
    def grasp_to_push(self) -> float:
        return self.grasps / self.actions if self.actions else 0.0


def ending(rs, objects: int, max_no_change: int = MAX_NO_CHANGE, cap: int | None = None) -> str:
    """How one run's actions (`rs`, in step order) ended: one of ENDINGS (the module doc)."""
    if sum(r.grasp_success for r in rs if r.primitive == "grasp") >= objects:
        return "completed"
    no_change = {"push": 0, "grasp": 0}
    for r in rs:
        no_change[r.primitive] = 0 if r.changed else no_change[r.primitive] + 1
    if sum(no_change.values()) > max_no_change:
        return "no change"
    return "action cap" if cap is not None and len(rs) == cap else "other"


def run_stats(rows, objects: dict[str, int], max_no_change: int = MAX_NO_CHANGE,
              caps: dict[str, int] | None = None) -> list[RunStats]:
    """One RunStats per (case, run) of an action log (shelftote.vpg.ActionRow rows, any order), in the order the
    runs first appear. `objects`: objects per case; `max_no_change` and `caps` (actions per case) say how the
    evaluation stopped a run, for `ending`."""
    runs: dict[tuple[str, int], list] = {}
    for r in rows:
        runs.setdefault((r.case, r.run), []).append(r)
    out = []
    for (case, run), rs in runs.items():
        rs = sorted(rs, key=lambda r: r.step)
        g = [r for r in rs if r.primitive == "grasp"]
        n = int(objects[case])
        out.append(RunStats(case, run, n, len(rs), len(g), sum(r.grasp_success for r in g),
                            ending(rs, n, max_no_change, (caps or {}).get(case))))
    return out


def _mean(values) -> float | None:
    return float(np.mean(values)) if len(values) else None


def summarize(stats: list[RunStats]) -> dict:
    """Completion, grasp success, action efficiency and grasp-to-push ratio (%, the last three over completed
    runs only) of a set of runs."""
    done = [s for s in stats if s.completed]
    pct = lambda v: None if v is None else 100.0 * v  # noqa: E731
    return {"runs": len(stats), "completed_runs": len(done),
            "completion": pct(len(done) / len(stats)) if stats else None,
            "grasp_success": pct(_mean([s.grasp_success for s in done])),
            "action_efficiency": pct(_mean([s.action_efficiency for s in done])),
            "grasp_to_push": pct(_mean([s.grasp_to_push for s in done])),
            "ended": {e: sum(s.ended == e for s in stats) for e in ENDINGS}}


def per_case(stats: list[RunStats]) -> dict[str, dict]:
    cases: dict[str, list[RunStats]] = {}
    for s in stats:
        cases.setdefault(s.case, []).append(s)
    return {c: summarize(v) for c, v in cases.items()}


def unpicked(per_run: list[dict]) -> int:
    """The blocks a result's runs left on the table: each run's objects less its successful grasps, summed
    (`per_run` as results.json holds it)."""
    return sum(r["objects"] - r["successes"] for r in per_run)


def case_means(stats: list[RunStats]) -> dict:
    """Each metric of `summarize` per case, then averaged over the cases where it is defined: the thesis's
    Table 4.2 reports the mean over the 11 cases of each case's rates (the original evaluator scores one case's
    log of runs at a time), which weighs every case alike whatever its completed runs; `summarize` pools the runs."""
    per = per_case(stats)
    out = {"cases": len(per)}
    for k in ("completion", "grasp_success", "action_efficiency", "grasp_to_push"):
        out[k] = _mean([v[k] for v in per.values() if v[k] is not None])
    return out


def training_curves(primitives, grasp_success, interval: int = INTERVAL) -> dict[str, np.ndarray]:
    """Per training step: grasp success over the last `interval` grasp attempts and push-then-grasp success
    (the module doc). `primitives`: per step "push" or "grasp"; `grasp_success`: per step, bool."""
    prim = np.array([p == "grasp" for p in primitives], bool)
    ok = np.asarray(grasp_success, bool)
    n = len(prim)
    grasp_steps = np.flatnonzero(prim)
    after_push = np.array([k for k in grasp_steps if k > 0 and not prim[k - 1]], np.int64)
    return {"grasp_success": success_over_last(grasp_steps, ok[grasp_steps].astype(np.int64), n, interval),
            "push_then_grasp_success": success_over_last(after_push, ok[after_push].astype(np.int64) if len(after_push)
                                                       else np.zeros(0, np.int64), n, interval)}
