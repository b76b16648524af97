"""Reader of the recognition layout: ROOT/episodes.json (see eval.score.read_episodes) and the images it names,
paths relative to ROOT. Real and generated sets are read the same way."""

from __future__ import annotations

from pathlib import Path

from shelftote import images

from .score import read_episodes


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
