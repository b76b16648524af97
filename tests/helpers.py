"""Small scenes built in code, for tests that need a dataset with known poses and masks; the Vulkan check of
the rendering tests."""

import functools
import subprocess
import sys

import numpy as np
import pytest

from shelftote.camera import Intrinsics
from shelftote.scene import Frame, ObjectInstance, Scene
from shelftote.transforms import make


def rot_z(deg):
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


def tiny_scene(scene_id=0, n_frames=2, w=64, h=48, seed=0, environment="shelf", venue="synthetic"):
    rng = np.random.default_rng(seed)
    intr = Intrinsics(60.0, 60.0, w / 2 - 0.5, h / 2 - 0.5, w, h)
    objs = [ObjectInstance(22, "kleenex_tissue_box", make(rot_z(30), [0.01, 0.02, 0.5]), 0.1),
            ObjectInstance(8, "creativity_chenille_stems", make(rot_z(-10), [-0.05, 0.0, 0.6]), 0.3),
            ObjectInstance(29, "rawlings_baseball", None, None)]
    frames = []
    for k in range(n_frames):
        color = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
        depth = rng.uniform(0.3, 1.5, (h, w)).astype(np.float32)
        depth[0, :5] = 0
        depth = (np.round(depth * 10000) / 10000).astype(np.float32)  # representable at 0.1 mm
        label = np.zeros((h, w), np.uint8)
        label[5:15, 5:20] = 22
        label[20:30, 30:40] = 8
        full0 = np.zeros((h, w), np.uint8); full0[5:15, 5:25] = 1
        vis0 = np.zeros((h, w), np.uint8); vis0[5:15, 5:20] = 1
        full1 = np.zeros((h, w), np.uint8); full1[20:30, 30:40] = 1
        cam_to_world = make(rot_z(5 * k), [0.01 * k, 0, 0])
        frames.append(Frame(k, intr, cam_to_world, color, depth, label,
                            {0: (full0, vis0), 1: (full1, full1.copy())}))
    return Scene(scene_id, environment, "B" if environment == "shelf" else "tote", venue, objs, frames,
                 name=f"synthetic/scene-{scene_id:04d}")


@functools.cache
def vulkan() -> tuple[bool, str]:
    """(usable, why not) for SAPIEN rendering, probed once per test session."""
    from shelftote.doctor import vulkan_status

    return vulkan_status()


def skip_without_vulkan() -> None:
    ok, why = vulkan()
    if not ok:
        pytest.skip(f"no usable Vulkan device for SAPIEN: {why}")


def shelftote_cli(*args, env=None) -> subprocess.CompletedProcess:
    """`shelftote ARGS...` in a child process (text output captured; `env` replaces the environment)."""
    return subprocess.run([sys.executable, "-m", "shelftote.cli", *map(str, args)], capture_output=True, text=True,
                          env=env)


def run_in_process(argv, capsys):
    """`shelftote ARGV` (or `generators ...`) in this process: (exit code, stdout, stderr)."""
    argv = [str(a) for a in argv]
    try:
        if argv[0] == "generators":
            from generators.cli import main as generators_main

            rc = generators_main(argv[1:])
        else:
            from shelftote.cli import main

            rc = main(argv)
    except SystemExit as e:
        rc = e.code
    out = capsys.readouterr()
    return rc, out.out, out.err
