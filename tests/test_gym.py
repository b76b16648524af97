"""The environments as Gymnasium users expect them: made by `gymnasium.make` in a fresh interpreter that imported
only gymnasium (Gymnasium 1.x imports the module named before the colon), with nothing downloaded, passing its
environment checker, with rgb_array rendering and time limits."""

import subprocess
import sys

import pytest

SCRIPT = """
import gymnasium
from gymnasium.utils.env_checker import check_env
for env_id, limit in (("Toss-v0", 1000), ("PushGrasp-v0", 50)):
    env = gymnasium.make("shelftote.environments:" + env_id, render_mode="rgb_array")
    check_env(env.unwrapped)  # (its advice to normalise Box actions aside: Toss-v0's are pixels and m/s)
    assert env.spec.max_episode_steps == limit, env.spec
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype.name == "uint8" and frame.any()
    if env_id == "PushGrasp-v0":
        assert env.unwrapped.blocks()["source"] == "made"  # no vpg2018 download: the re-made blocks
    print(env_id, "ok")
"""


def test_check_env_passes_for_both_in_a_fresh_interpreter(tmp_path):
    pytest.importorskip("sapien")
    pytest.importorskip("gymnasium")
    import os

    env = {k: v for k, v in os.environ.items() if k != "SHELFTOTE_VPG_DATA"}
    env.update(SHELFTOTE_DATA=str(tmp_path / "data"), OMP_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.split() == ["Toss-v0", "ok", "PushGrasp-v0", "ok"]


def test_a_render_mode_it_does_not_have_is_refused():
    pytest.importorskip("sapien")
    from shelftote import environments
    from shelftote.errors import InputError

    with pytest.raises(InputError, match="render_mode must be one of"):
        environments.make("Toss-v0", render_mode="human")
