"""Training curves of the robot-learning benchmarks as their plotters compute them: at step s, the successes
among the last `interval` attempts made before s, divided by min(interval, max(s, 1)) and, for s < interval,
weighted by s / interval (VPG's `plot.py`, interval 200: `success_over_last`); or the plain rate among the last
`interval` attempts made up to s (TossingBot's curves over the last 1,000 attempts: `rate_over_last`)."""

from __future__ import annotations

import numpy as np


def success_over_last(attempt_steps: np.ndarray, success: np.ndarray, n_steps: int, interval: int) -> np.ndarray:
    """Per step of a log of `n_steps`: the curve above, for attempts made at `attempt_steps` (sorted) with
    outcomes `success` (0/1)."""
    out = np.zeros(n_steps)
    csum = np.concatenate([[0], np.cumsum(np.asarray(success, np.int64))])
    before = np.searchsorted(np.asarray(attempt_steps), np.arange(n_steps), side="left")  # attempts before s
    for s in range(n_steps):
        k = before[s]
        v = (csum[k] - csum[max(0, k - interval)]) / float(min(interval, max(s, 1)))
        if s < interval:
            v *= s / float(interval)
        out[s] = v
    return out


def rate_over_last(attempt_steps: np.ndarray, success: np.ndarray, n_steps: int, interval: int) -> np.ndarray:
    """Per step s of a log of `n_steps`: the successes among the last `interval` attempts made at steps <= s
    (`attempt_steps`, sorted, with outcomes `success` 0/1), divided by how many those are; NaN before the first
    attempt. A log whose every attempt succeeds is 1.0 from its first attempt on."""
    csum = np.concatenate([[0], np.cumsum(np.asarray(success, np.int64))])
    upto = np.searchsorted(np.asarray(attempt_steps), np.arange(n_steps), side="right")  # attempts at <= s
    lo = np.maximum(upto - interval, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(upto > 0, (csum[upto] - csum[lo]) / np.maximum(upto - lo, 1), np.nan)
