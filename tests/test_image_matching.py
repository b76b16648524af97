"""The ARC 2017 image-matching set converted to the products layout and 1-vs-20 episodes, then evaluated and
trained on as the generated products sets are."""

import json

import numpy as np
import pytest

from shelftote import images
from shelftote.convert import convert_arc2017_image_matching
from tests.arc_fixtures import matching_tree
from tests.helpers import shelftote_cli

HIST = '''
import numpy as np

class FlatColour:
    """Test method: the candidate whose product images' mean colour is nearest the query's centre."""
    task = "recognition"

    def predict(self, episode):
        q = episode["query"]
        h, w = q.shape[:2]
        qc = q[h // 3: 2 * h // 3, w // 3: 2 * w // 3].reshape(-1, 3).mean(0)
        d = []
        for views in episode["candidates"]:
            v = views[0]
            d.append(np.abs(v[40:80, 40:80].reshape(-1, 3).mean(0) - qc).sum())
        d = np.array(d)
        return -d, float(d.min())
'''


@pytest.fixture(scope="module")
def matching(tmp_path_factory):
    root = tmp_path_factory.mktemp("im") / "image-matching"
    facts = matching_tree(root)
    dest = root.parent / "products"
    r = convert_arc2017_image_matching(root, dest)
    return root, dest, r, facts


def test_layout_episodes_and_known_novel(matching):
    root, dest, r, facts = matching
    assert (r["classes"], r["known"], r["novel"], r["episodes"]) == (22, 12, 10, 40)  # known: every training class
    assert (r["val"], r["test"]) == (8, 32)  # every fifth test image validates
    o = json.loads((dest / "objects.json").read_text())
    names = {int(k): v for k, v in o["names"].items()}
    test_classes = facts["test_classes"]
    assert [names[i] for i in range(1, 21)] == test_classes  # ids = 1-based positions, as test-labels.txt
    known_test = [i for i in o["known"] if i <= 20]
    assert sorted(names[i] for i in known_test) == sorted(facts["known"])  # matched to training classes by lower case
    assert sorted(names[i] for i in o["known"] if i > 20) == ["Train_Only_0", "Train_Only_1"]
    assert sorted(names[i] for i in o["novel"]) == sorted(facts["novel"])
    assert len(o["observed"]["train"]) == 12 * 3
    eps = json.loads((dest / "episodes.json").read_text())["episodes"]
    cand_rows = (root / "data" / "test-other-objects-list.txt").read_text().split("\n")
    labels = [int(x) for x in (root / "data" / "test-labels.txt").read_text().split()]
    for k, e in enumerate(eps):
        assert e["candidates"] == [int(x) for x in cand_rows[k].split()]
        assert e["candidates"][e["answer_index"]] == labels[k] == e["query_object"]
        assert e["query_known"] == (names[labels[k]] in facts["known"])
        assert e["split"] == ("val" if k % 5 == 4 else "test")
        for c, imgs in zip(e["candidates"], e["candidate_images"]):
            assert imgs and all(p.startswith(f"products/{c:03d}-") for p in imgs)
    q = images.read_color(dest / eps[0]["query_image"])
    assert q.shape == (400, 400, 3)  # cropped to x 120-520, y 30-430 as the original
    orig = images.read_color(root / "data" / "test-imgs" / f"{test_classes[0]}-0.png")
    assert np.array_equal(q, orig[30:430, 120:520])


def test_eval_and_train_on_the_converted_set(matching, tmp_path):
    _, dest, _, _ = matching
    (tmp_path / "m.py").write_text(HIST)
    p = shelftote_cli("eval", "--task", "recognition", "--dataset", dest, "--method", tmp_path / "m.py",
                      "--out", tmp_path / "ev")
    assert p.returncode == 0, p.stderr
    res = json.loads((tmp_path / "ev" / "results.json").read_text())["result"]
    assert res["mixed"] == 100.0 and res["known"] == 100.0 and res["novel"] == 100.0  # flat colours: easy
    assert res["kvn_optimistic"] >= res["kvn"] or np.isnan(res["kvn"])
    p = shelftote_cli("train", "recognition", "--data", dest, "--variants", "nn", "--epochs", "1",
                      "--out", tmp_path / "model")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "model" / "model.pt").is_file()


def test_without_validation_every_image_is_a_test_episode(matching, tmp_path):
    root, _, _, _ = matching
    r = convert_arc2017_image_matching(root, tmp_path / "p0", val_fraction=0)
    assert (r["val"], r["test"]) == (0, 40)


@pytest.mark.parametrize("edit, message", [
    (("test-labels.txt", lambda t: t.replace("\n1\n", "\n99\n", 1)), "label 99 is outside 1..20"),
    (("test-other-objects-list.txt", lambda t: "\n".join(t.split("\n")[1:])), "has 39 rows for 40 test images"),
    (("test-imgs.txt", lambda t: t.replace(".png", ".jpg", 1)), "not found"),
    (("test-other-objects-list.txt", lambda t: "2 3 4\n" + "\n".join(t.split("\n")[1:])),
     "is not among its candidates"),
])
def test_bad_list_files(matching, tmp_path, edit, message):
    import shutil

    root, _, _, _ = matching
    tree = tmp_path / "im"
    shutil.copytree(root, tree)
    name, fn = edit
    f = tree / "data" / name
    f.write_text(fn(f.read_text()))
    p = shelftote_cli("convert", "arc2017-image-matching", tree, tmp_path / "out")
    assert p.returncode == 2 and message in p.stderr and name in p.stderr, p.stderr
    assert p.stderr.count("\n") == 1 and not (tmp_path / "out").exists()


def test_candidates_show_the_test_product_images_as_evaluateModel_does(tmp_path):
    """The fixture gives every test class 2 test product images and each known class one training product image:
    by default every candidate shows its 2 (the original's protocol); the option adds the known ones' third."""
    root = tmp_path / "image-matching"
    matching_tree(root)
    convert_arc2017_image_matching(root, tmp_path / "p")
    convert_arc2017_image_matching(root, tmp_path / "q", train_products_as_candidates=True)
    for dest, known_views in (("p", 2), ("q", 3)):
        eps = json.loads((tmp_path / dest / "episodes.json").read_text())["episodes"]
        for e in eps:
            for c, v in zip(e["candidates"], e["candidate_images"]):
                assert len(v) == 2 or (dest == "q" and len(v) == known_views), (dest, c, v)
        assert any(len(v) == known_views for e in eps for v in e["candidate_images"])
