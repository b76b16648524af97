"""The toy blocks re-made from their dimensions (generators/envs/blocks.py): the same solids as the original
meshes, in the same frames, and what PushGrasp-v0 uses where vpg2018 is not downloaded."""

import numpy as np
import pytest

from shelftote import vpg
from tests.conftest import shared_path


@pytest.mark.parametrize("name", vpg.BLOCK_MESHES)
def test_a_made_block_is_the_original_solid_in_its_frame(name):
    pytest.importorskip("manifold3d")
    pytest.importorskip("rtree")
    import trimesh

    from generators.envs.blocks import block_mesh, compare

    v, f = block_mesh(name)
    assert v.dtype == np.float64 and f.dtype == np.int64
    assert trimesh.Trimesh(v, f, process=False).is_watertight
    c = compare(name, str(shared_path("vpg2018", "blocks", name)))
    made, orig = c["volume_cm3"]
    assert made > 0 and abs(made - orig) / orig < 0.015, c
    assert np.abs(np.subtract(*c["extents_m"])).max() < 0.0005, c
    assert c["centre_of_mass_mm"] < 0.5, c
    for way in ("made_to_original_mm", "original_to_made_mm"):
        assert c[way]["mean"] < 0.15 and c[way]["max"] < 2.0, (way, c)


def test_made_blocks_are_the_same_every_time():
    pytest.importorskip("manifold3d")
    from generators.envs.blocks import block_mesh

    for name in vpg.BLOCK_MESHES:
        (v1, f1), (v2, f2) = block_mesh(name), block_mesh(name)
        assert v1.tobytes() == v2.tobytes() and f1.tobytes() == f2.tobytes(), name


@pytest.fixture
def no_download(tmp_path, monkeypatch):
    monkeypatch.delenv("SHELFTOTE_VPG_DATA", raising=False)
    monkeypatch.setenv("SHELFTOTE_DATA", str(tmp_path / "data"))


def test_without_the_download_random_scenes_use_the_made_blocks(no_download):
    pytest.importorskip("sapien")
    pytest.importorskip("coacd")
    pytest.importorskip("manifold3d")
    from generators.envs.push_grasp import PushGraspConfig, PushGraspEnv

    env = PushGraspEnv(PushGraspConfig(settle_s=0.5))
    assert env.blocks()["source"] == "made"
    assert env.environment()["blocks"] == env.blocks()
    obs, info = env.reset(seed=0, options={"n_objects": 10})
    assert info["objects_left"] == 10 and all(env._inside(e) for e in env.objects)
    assert obs["depth"].max() > 0.02
    from tests.test_push_grasp import failed_ideal_grasps

    assert failed_ideal_grasps(env) == []  # a hand-placed grasp lifts each lone re-made block


def test_the_download_is_used_where_it_is_there_and_made_blocks_on_request(monkeypatch):
    pytest.importorskip("manifold3d")
    from generators.envs.push_grasp import PushGraspEnv
    from shelftote.errors import InputError

    data = shared_path("vpg2018")
    monkeypatch.setenv("SHELFTOTE_VPG_DATA", str(data))
    files, made = PushGraspEnv(), PushGraspEnv(made_blocks=True)
    assert files.blocks()["source"] == "files" and made.blocks()["source"] == "made"
    assert files.blocks()["sha256"] != made.blocks()["sha256"]
    with pytest.raises(InputError, match="give one"):
        PushGraspEnv(blocks_dir=data / "blocks", made_blocks=True)


def test_doctor_says_which_blocks_push_grasp_uses(no_download, monkeypatch):
    from generators.envs.push_grasp import doctor_check

    assert doctor_check()[:2] == ("vpg2018 blocks", "made")
    monkeypatch.setenv("SHELFTOTE_VPG_DATA", str(shared_path("vpg2018")))
    assert doctor_check()[1] == "files"
