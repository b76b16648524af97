"""Training curves of the robot-learning benchmarks as their plotters compute them: at step s, the successes
among the last `interval` attempts made before s, divided by min(interval, max(s, 1)) and, for s < interval,
weighted by s / interval (VPG's `plot.py`, interval 200; TossingBot's curves over the last 1,000 attempts)."""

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
