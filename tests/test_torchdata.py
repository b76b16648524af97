"""The torchvision-style datasets of shelftote.torchdata over the ARC layouts and the recognition episodes:
lazy items, transforms, and a DataLoader with workers giving the same batches as without."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from shelftote import arc2017  # noqa: E402
from shelftote.errors import InputError  # noqa: E402
from shelftote.torchdata import GraspHeightmaps, RecognitionEpisodes, SuctionImages  # noqa: E402

from tests.arc_fixtures import matching_tree, parallel_jaw_tree  # noqa: E402
from tests.test_affordance_fcn import _suction_set  # noqa: E402


def _batches(ds, workers):
    loader = torch.utils.data.DataLoader(ds, batch_size=2, shuffle=True, num_workers=workers,
                                         generator=torch.Generator().manual_seed(3))
    return [b for b in loader]


def test_suction_images(tmp_path):
    root = _suction_set(tmp_path / "s", n=5)
    ds = SuctionImages(root, "train")
    assert len(ds) == 3 and ds.names == ["000000", "000001", "000002"]
    inputs, label = ds[1]
    assert inputs["color"].shape == (480, 640, 3) and inputs["depth_m"].dtype == np.float32
    assert label.shape == (480, 640) and set(np.unique(label)) <= {0, 128, 255}
    assert np.array_equal(ds.label(1), label)
    assert len(SuctionImages(root, "test")) == 2
    # transforms as torchvision's: inputs and target separately
    t = SuctionImages(root, "train", transform=lambda x: torch.from_numpy(x["depth_m"]),
                      target_transform=lambda y: torch.from_numpy((y == 128).astype(np.int64)))
    a, b = _batches(t, 0), _batches(t, 2)
    assert len(a) == 2 and all(torch.equal(x[0], y[0]) and torch.equal(x[1], y[1]) for x, y in zip(a, b))
    assert a[0][0].shape[1:] == (480, 640)


def test_grasp_heightmaps(tmp_path):
    facts = parallel_jaw_tree(tmp_path / "pj", n=5)
    ds = GraspHeightmaps(tmp_path / "pj", "train")
    assert ds.names == [n for n in facts["names"] if n not in facts["test"]]
    inputs, labels = ds[0]
    assert inputs["color"].shape == (224, 320, 3) and inputs["height_m"].max() == pytest.approx(0.05, abs=1e-4)
    want = arc2017.GraspLabels(tmp_path / "pj" / "label", ds.names[0], (224, 320)).maps()
    assert labels.shape == (16, 224, 320) and np.array_equal(labels, want) and np.array_equal(ds.labels(0), want)
    assert (labels == 128).any() and (labels == 0).any()


def test_recognition_episodes(tmp_path):
    from shelftote.convert import convert_arc2017_image_matching

    matching_tree(tmp_path / "raw")
    convert_arc2017_image_matching(tmp_path / "raw", tmp_path / "p")
    ds = RecognitionEpisodes(tmp_path / "p", "test")
    assert len(ds) == len(ds.episodes) > 0
    inputs, answer = ds[0]
    e = ds.episodes[0]
    assert inputs["candidate_ids"] == e["candidates"] and inputs["candidate_ids"][answer] == e["candidates"][
        e["answer_index"]]
    assert inputs["query"].ndim == 3 and len(inputs["candidates"]) == len(e["candidates"])
    assert all(img.ndim == 3 for views in inputs["candidates"] for img in views)
    with pytest.raises(InputError, match="val or test"):
        RecognitionEpisodes(tmp_path / "p", "train")
