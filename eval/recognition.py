"""Recognition metrics for 1-vs-20 episodes (10 known + 10 novel candidate products). Pure functions.

Each episode has a query (an observed image of one object) and candidate products; a method gives a score per
candidate (higher = more similar) and a novelty score (higher = more likely a novel object). Top-1 is the
candidate with the highest score. Accuracy (percent) is reported over episodes whose query is a known object,
a novel object, and all (mixed). Known-vs-novel accuracy thresholds the novelty score; the threshold is chosen
on validation episodes (`choose_threshold`); the original evaluator chose it on the test episodes, which we
report too, labeled optimistic.
"""

from __future__ import annotations

import numpy as np


def top1_correct(scores: np.ndarray, answer_index: np.ndarray) -> np.ndarray:
    """n episodes x m candidates scores, n answers -> boolean n (first of ties wins, deterministic)."""
    return np.argmax(np.asarray(scores), axis=1) == np.asarray(answer_index)


def accuracies(correct: np.ndarray, query_known: np.ndarray) -> dict:
    def pct(m):
        return float(100.0 * correct[m].mean()) if m.any() else float("nan")

    query_known = np.asarray(query_known, bool)
    return {"known": pct(query_known), "novel": pct(~query_known), "mixed": pct(np.ones_like(query_known)),
            "n_known": int(query_known.sum()), "n_novel": int((~query_known).sum())}


def kvn_accuracy(novelty: np.ndarray, query_known: np.ndarray, thr: float) -> float:
    """Percent of episodes where (novelty > thr) == (query is novel)."""
    novel_pred = np.asarray(novelty) > thr
    return float(100.0 * (novel_pred == ~np.asarray(query_known, bool)).mean())


def choose_threshold(novelty: np.ndarray, query_known: np.ndarray) -> float:
    """The threshold maximising known-vs-novel accuracy on these episodes (midpoints between sorted scores;
    the lowest such threshold on ties)."""
    s = np.unique(np.asarray(novelty, dtype=np.float64))
    cands = np.concatenate([[s[0] - 1.0], (s[:-1] + s[1:]) / 2.0, [s[-1] + 1.0]]) if len(s) else np.array([0.0])
    accs = [kvn_accuracy(novelty, query_known, t) for t in cands]
    return float(cands[int(np.argmax(accs))])
