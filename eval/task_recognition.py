"""The recognition task (Table 3.3): 1-vs-20 episodes (an observed image of a grasped object; 10 known and 10
novel candidate products), scored as the ARC 2017 evaluator (`evaluateModel.m`, eval/recognition.py): top-1
accuracy over known, novel and all queries; known-vs-novel accuracy with the threshold chosen on the validation
episodes, and the original's threshold chosen on the test episodes themselves, reported as optimistic.

Phases (shelftote.protocol.Task): run (the method on every val and test episode, its answers as a prediction
CSV, or the given CSV), match (`match_recognition`: `top1_correct` per episode), accumulate
(`accumulate_recognition`: `accuracies`, the novelty thresholds), summarize."""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shelftote.episodes import episode_inputs, read_episodes, read_recognition_pred
from shelftote.errors import InputError
from shelftote.params import EvalParams, option

from . import recognition
from . import reference as ref
from .methods import call


@dataclass
class RecognitionMatch:
    """Per split (val, test): each episode's top-1 correctness, whether its query is a known product, and the
    method's novelty score; rows of the prediction file refused (lenient)."""

    by_split: dict
    n_bad_rows: int


def match_recognition(episodes_path, pred_path, lenient=False) -> RecognitionMatch:
    """Each val and test episode's prediction against its answer (top-1 over the candidates)."""
    eps = read_episodes(episodes_path)
    pred, problems = read_recognition_pred(pred_path, eps, lenient)
    by_split = {}
    for split in ("val", "test"):
        sel = [e for e in eps if e["split"] == split]
        missing = [e["id"] for e in sel if int(e["id"]) not in pred]
        if missing and not lenient:
            raise InputError(pred_path, f"no prediction for episode {missing[0]} ({len(missing)} missing)")
        sel = [e for e in sel if int(e["id"]) in pred]
        if not sel:
            continue
        scores = np.array([pred[int(e["id"])][0] for e in sel])
        nov = np.array([pred[int(e["id"])][1] for e in sel])
        known = np.array([bool(e["query_known"]) for e in sel])
        ans = np.array([int(e["answer_index"]) for e in sel])
        by_split[split] = (recognition.top1_correct(scores, ans), known, nov)
    if "test" not in by_split:
        raise InputError(episodes_path, "no test episodes with predictions")
    return RecognitionMatch(by_split, len(problems))


def accumulate_recognition(m: RecognitionMatch) -> dict:
    """Top-1 accuracy on known, novel and mixed test episodes; known-vs-novel accuracy at the novelty threshold
    chosen on val (and, optimistically, on test)."""
    res = {"n_bad_rows": m.n_bad_rows}
    correct, known, nov = m.by_split["test"]
    res.update(recognition.accuracies(correct, known))
    t_opt = recognition.choose_threshold(nov, known)
    res["kvn_optimistic"] = recognition.kvn_accuracy(nov, known, t_opt)
    if "val" in m.by_split:
        t_val = recognition.choose_threshold(m.by_split["val"][2], m.by_split["val"][1])
        res["kvn"], res["kvn_threshold"] = recognition.kvn_accuracy(nov, known, t_val), t_val
    else:
        res["kvn"], res["kvn_threshold"] = float("nan"), None
    return res


def score_recognition(episodes_path, pred_path, lenient=False) -> dict:
    """A prediction file scored: match and accumulate in one call (what the task's phases do)."""
    return accumulate_recognition(match_recognition(episodes_path, pred_path, lenient))


def run_recognition_method(root: Path, method, pred_path: Path) -> None:
    """The method on every val and test episode (train episodes are for training), its answers written as a
    recognition prediction CSV."""
    lines = ["episode_id,scores,novelty"]
    for e, ep in episode_inputs(root, ("val", "test")):
        try:
            s, nov = call(method, "predict", f"episode {e['id']}", ep)
            s = np.asarray(s, dtype=np.float64).reshape(-1)
            nov = float(nov)
        except (TypeError, ValueError) as err:
            raise InputError(None, f"method {method.name!r}, episode {e['id']}: predict must return (one score per "
                                   f"candidate, novelty) ({err})") from None
        if len(s) != len(e["candidates"]) or not np.isfinite(s).all() or not np.isfinite(nov):
            raise InputError(None, f"method {method.name!r}, episode {e['id']}: expected {len(e['candidates'])} "
                                   f"finite scores and a finite novelty, got {len(s)} scores")
        lines.append(f"{e['id']},{' '.join(repr(float(x)) for x in s)},{nov!r}")
    pred_path.write_text("\n".join(lines) + "\n")


@dataclass
class RecognitionScoreParams:
    episodes: str = option(None, "episodes.json of the products folder the predictions are for", required=True)
    pred: str = option(None, "predictions CSV (episode, the chosen product)", required=True)
    lenient: bool = option(False, "skip and count bad rows instead of stopping")


class RecognitionTask:
    name = "recognition"
    title = "Table 3.3-shaped: recognition, % top-1 accuracy"
    dataset_help = "a products folder with episodes.json (generators run products, or shelftote convert " \
                   "arc2017-image-matching)"
    Params = EvalParams  # no options of its own
    ScoreParams = RecognitionScoreParams

    def default_dataset(self, params) -> Path:
        raise InputError(None, "no embedded mini benchmark for task 'recognition' yet; pass --dataset (a products "
                               "folder: generators run products, or shelftote convert arc2017-image-matching)")

    def run(self, params, method, out) -> tuple[Path, Path, Path | None]:
        """(episodes.json, the predictions CSV, a folder of the run's to remove after matching): the method on every
        val and test episode, its answers in predictions.csv under `out` (or a folder of the run's), or the given
        predictions."""
        root = Path(params.dataset)
        if not method:
            return root / "episodes.json", Path(params.predictions), None
        tmp = None if out else Path(tempfile.mkdtemp(prefix="shelftote-recognition-"))
        pred_path = (out or tmp) / "predictions.csv"
        try:
            run_recognition_method(root, method, pred_path)
        except BaseException:
            if tmp:
                shutil.rmtree(tmp, ignore_errors=True)
            raise
        return root / "episodes.json", pred_path, tmp

    def match(self, params, run) -> RecognitionMatch:
        episodes, pred_path, tmp = run
        try:
            return match_recognition(episodes, pred_path)
        finally:
            if tmp:
                shutil.rmtree(tmp, ignore_errors=True)

    def accumulate(self, params, matched) -> dict:
        return accumulate_recognition(matched)

    def summarize(self, params, accumulated) -> dict:
        return {**accumulated, "task": "recognition"}

    def score(self, params) -> dict:
        return score_recognition(params.episodes, params.pred, params.lenient)

    def table(self, result: dict, label: str):
        cols = ref.RECOGNITION_COLUMNS
        rows = [(label, [result.get(c) for c in cols]),
                (f"{label} (K vs N tuned on test, optimistic)", [result.get("kvn_optimistic"), None, None, None])]
        rows += [(f"thesis: {k}", v) for k, v in ref.TABLE_3_3.items()]
        return [ref.RECOGNITION_TITLES[c] for c in cols], rows

    def plots(self, result: dict, label: str):
        from .report import figure_png, nz, plt

        fig, ax = plt().subplots(figsize=(6, 3.4))
        cols = ref.RECOGNITION_COLUMNS
        ax.bar(range(4), [nz(result.get(c)) for c in cols], 0.5, label=label)
        best = ref.TABLE_3_3["two-stage K-net + N-net"]
        ax.plot(range(4), best, "k_", ms=30, mew=2, label="thesis: two-stage K-net + N-net")
        ax.set_xticks(range(4), [ref.RECOGNITION_TITLES[c] for c in cols])
        ax.set_ylim(0, 100)
        ax.legend(fontsize=8)
        return [("Top-1 accuracy", figure_png(fig))]

    def html_extra(self, result: dict) -> str:
        return ""
