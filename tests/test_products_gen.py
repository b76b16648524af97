"""The products generator: product and observed images of every object, 1-vs-20 episodes that eval reads."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from generators import products_gen as P
from shelftote.catalog import Catalog
from tests.helpers import skip_without_vulkan

# a colour-histogram matcher, as a user's method file: enough to beat chance by far on distinct products
HIST_METHOD = Path(__file__).resolve().parents[1] / "benchmarks" / "recognition_histogram.py"


def test_episodes_are_1_vs_20_with_disjoint_splits():
    cat = Catalog()
    cfg = P.ProductsConfig(views=2, observed=5, episodes_per_split={"train": 50, "val": 30, "test": 60})
    a, b = P.make_episodes(cfg, cat), P.make_episodes(cfg, cat)
    assert a == b  # pure
    known, novel = a["objects"]["known"], a["objects"]["novel"]
    assert len(novel) == 13 and not set(known) & set(novel) and len(known) + len(novel) == 39
    seen = {}
    for e in a["episodes"]:
        c = e["candidates"]
        assert len(c) == 20 and len(set(c)) == 20 and c[e["answer_index"]] == e["query_object"]
        assert sum(x in known for x in c) == 10 and sum(x in novel for x in c) == 10
        assert e["query_known"] == (e["query_object"] in known)
        if e["split"] == "train":
            assert e["query_known"]  # novel objects never appear in training
        seen.setdefault(e["query_image"], set()).add(e["split"])
        assert len(e["candidate_images"][0]) == 2
    assert all(len(s) == 1 for s in seen.values())  # an observed image belongs to one split
    with pytest.raises(Exception, match="need >= 10 known and >= 10 novel"):
        P.make_episodes(P.ProductsConfig(novel=5), cat)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    skip_without_vulkan()
    out = tmp_path_factory.mktemp("prod") / "set"
    p = subprocess.run(["generators", "run", "products", "--out", str(out), "--views", "2", "--observed", "5",
                        "--episodes", "20,40,80", "--workers", "2"], capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-2000:]
    return out


def test_generated_images(generated):
    from shelftote import images

    eps = json.loads((generated / "episodes.json").read_text())["episodes"]
    assert len(eps) == 140
    for rel in {eps[0]["query_image"], *eps[0]["candidate_images"][0]}:
        img = images.read_color(generated / rel)
        assert img.shape == (160, 160, 3) and img.std() > 5
    prod = images.read_color(generated / eps[0]["candidate_images"][0][0])
    assert (prod == 255).all(axis=2).mean() > 0.2  # a white page around the product
    assert (generated / eps[0]["candidate_images"][0][0].replace(".png", "-edit.png")).is_file()


def test_eval_reads_the_episodes(generated, tmp_path):
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "eval", "--task", "recognition", "--method", str(HIST_METHOD),
                        "--dataset", str(generated), "--out", str(tmp_path / "r")], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-1500:]
    r = json.loads((tmp_path / "r" / "results.json").read_text())["result"]
    assert r["n_known"] + r["n_novel"] == 80
    assert r["mixed"] > 20.0  # chance is 5 %
