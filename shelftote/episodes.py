"""The recognition set's files: `episodes.json` (1-vs-N episodes: a query image and candidate products), the
images it names (paths relative to its folder), and recognition predictions (a CSV with one score per candidate
and a novelty score). Real (`shelftote convert arc2017-image-matching`) and generated (`generators run
products`) sets are read the same way."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import images
from .errors import InputError
from .textfiles import csv_lines


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def read_episodes(path) -> list[dict]:
    """EPISODES.json: {"episodes": [{"id", "split" (val|test), "candidates": [obj ids], "answer_index",
    "query_known"}]}."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        eps = json.loads(path.read_text())["episodes"]
    except (json.JSONDecodeError, KeyError, TypeError, UnicodeDecodeError) as e:
        raise InputError(path, f"expected {{\"episodes\": [...]}} ({e})") from None
    if not isinstance(eps, list):
        raise InputError(path, f"\"episodes\" must be a list, got {type(eps).__name__}")
    ids = set()
    for i, e in enumerate(eps):
        if not isinstance(e, dict):
            raise InputError(path, f"episode {i} is a {type(e).__name__}, not an object")
        for k in ("id", "split", "candidates", "answer_index", "query_known"):
            if k not in e:
                raise InputError(path, f"episode {i} has no {k!r}")
        if not _is_int(e["id"]) or not 0 <= e["id"] < 2**62 or e["id"] in ids:
            raise InputError(path, f"episode {i}: id must be a distinct integer in 0..2^62, got {e['id']!r}")
        ids.add(e["id"])
        if e["split"] not in ("train", "val", "test"):
            raise InputError(path, f"episode {e['id']}: split must be train, val or test, got {e['split']!r}")
        c = e["candidates"]
        if not isinstance(c, list) or not c or not all(_is_int(x) and 0 <= x < 2**31 for x in c):
            raise InputError(path, f"episode {e['id']}: candidates must be a non-empty list of object ids")
        if not _is_int(e["answer_index"]) or not 0 <= e["answer_index"] < len(c):
            raise InputError(path, f"episode {e['id']}: answer_index must be an index into candidates")
        if not isinstance(e["query_known"], bool):
            raise InputError(path, f"episode {e['id']}: query_known must be true or false")
    return eps


def read_recognition_pred(path, episodes: list[dict], lenient=False) -> tuple[dict, list[str]]:
    """PRED.csv: episode_id,scores,novelty — scores = one number per candidate (space separated, higher =
    more similar), novelty = higher means more likely a novel object. One row per episode: a repeated episode is
    an error (the original evaluator has one answer per query)."""
    path = Path(path)
    lines = csv_lines(path, ["episode_id", "scores", "novelty"])
    n_cand = {int(e["id"]): len(e["candidates"]) for e in episodes}
    out, problems, seen = {}, [], {}
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            parts = line.split(",")
            if len(parts) != 3:
                raise ValueError(f"expected 3 columns, got {len(parts)}")
            eid = int(parts[0])
            if eid not in n_cand:
                raise ValueError(f"unknown episode id {eid}")
            if eid in seen:  # the original scores one answer per episode; a second one is ambiguous
                raise ValueError(f"episode {eid} has a second row (its first is row {seen[eid]})")
            scores = np.array([float(x) for x in parts[1].split()])
            if len(scores) != n_cand[eid]:
                raise ValueError(f"expected {n_cand[eid]} scores, got {len(scores)}")
            nov = float(parts[2])
            if not (np.isfinite(scores).all() and np.isfinite(nov)):
                raise ValueError("scores and novelty must be finite")
        except ValueError as e:
            msg = str(e) if "could not convert" not in str(e) else "non-numeric value"
            if not lenient:
                raise InputError(path, msg, row=lineno) from None
            problems.append(f"{path}, row {lineno}: {msg}")
            continue
        out[eid] = (scores, nov)
        seen[eid] = lineno
    return out, problems


def episode_inputs(root, splits=("val", "test")):
    """(episode, method input) for each episode of `splits`, in file order. The input is what a recognition
    method's `predict` receives: `query` (HxWx3), `candidate_ids`, and `candidates` (per candidate, the list of
    its product images; a single path in the file counts as a one-view list). Each image is decoded once, as
    product images recur across episodes."""
    root = Path(root)
    cache: dict = {}

    def read(rel: str):
        if rel not in cache:
            cache[rel] = images.read_color(root / rel)
        return cache[rel]

    for e in read_episodes(root / "episodes.json"):
        if e["split"] not in splits:
            continue
        yield e, {"query": read(e["query_image"]), "candidate_ids": list(e["candidates"]),
                  "candidates": [[read(c)] if isinstance(c, str) else [read(x) for x in c]
                                 for c in e["candidate_images"]]}
