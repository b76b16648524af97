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
    with pytest.raises(InputError, match="no train episodes .its splits: test, val."):
        RecognitionEpisodes(tmp_path / "p", "train")  # the converted ARC set has no train episodes


def test_default_collate_batches_every_dataset_with_workers(tmp_path):
    """DataLoader(batch_size=2) with default_collate, at 0 and 2 workers, the same batches, for the suction,
    grasp and segmentation datasets (intrinsics as arrays), with the to-tensor transform."""
    from shelftote import bop
    from shelftote.catalog import Catalog
    from shelftote.convert import write_models
    from shelftote.torchdata import SegmentationFrames, to_tensors
    from tests.helpers import tiny_scene

    root = _suction_set(tmp_path / "s", n=5)
    parallel_jaw_tree(tmp_path / "pj", n=5)
    seg = tmp_path / "seg"
    bop.write_scene(seg / "test" / "000000", tiny_scene(0))
    bop.write_dataset_info(seg, "tiny", ["test"])
    write_models(seg / "models", Catalog(), [8, 22, 29])
    for ds in (SuctionImages(root, "train"), GraspHeightmaps(tmp_path / "pj", "train"), SegmentationFrames(seg),
               SuctionImages(root, "train", transform=to_tensors)):
        a, b = _batches(ds, 0), _batches(ds, 2)
        assert a and len(a) == len(b)
        for x, y in zip(a, b):
            xi, yi = x[0], y[0]
            for k, v in xi.items():
                assert (torch.equal(v, yi[k]) if isinstance(v, torch.Tensor) else v == yi[k]), k
    inputs, _ = _batches(SuctionImages(root, "train", transform=to_tensors), 0)[0]
    assert inputs["color"].shape == (2, 3, 480, 640) and inputs["color"].dtype == torch.float32
    assert inputs["depth_m"].shape == (2, 1, 480, 640) and inputs["intrinsics"].shape == (2, 3, 3)


def test_an_empty_split_names_the_split(tmp_path):
    root = _suction_set(tmp_path / "s", n=5)
    (root / "test-split.txt").write_text("")
    with pytest.raises(InputError, match="test split of this suction set is empty"):
        SuctionImages(root, "test")


def test_a_small_affordance_run_still_gets_a_test_split(tmp_path, monkeypatch):
    pytest.importorskip("sapien")
    from generators import affordance_gen, executor

    monkeypatch.setattr(executor, "files_done", lambda out, i: True)
    for n, test in ((3, ["000002"]), (5, ["000004"]), (10, ["000004", "000009"]), (1, [])):
        affordance_gen.write_splits(tmp_path / str(n), n)
        for sub in ("suction", "parallel-jaw"):
            got = (tmp_path / str(n) / sub / "test-split.txt").read_text().split()
            train = (tmp_path / str(n) / sub / "train-split.txt").read_text().split()
            assert got == test and len(train) == n - len(test), (n, sub, got)
