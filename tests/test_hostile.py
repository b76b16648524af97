"""Hostile input and faults (issue 17): what a careless or malicious user can do must not lose data, write
outside the output folder or leave files with surprising modes."""

import os
import stat

from shelftote.atomic import atomic_dir, atomic_file

from conftest import shared_path
from helpers import shelftote_cli


def test_heightmap_never_deletes_what_out_holds(tmp_path):
    import shutil

    cap = tmp_path / "capture"
    shutil.copytree(shared_path("arc2017", "parallel-jaw-demo"), cap)
    before = sorted(p.name for p in cap.iterdir())
    # OUT is the capture, inside it, or holds it: refused, the capture intact
    for out in (cap, cap / "hm", tmp_path):
        r = shelftote_cli("heightmap", cap, out)
        assert r.returncode == 2 and "capture" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert sorted(p.name for p in cap.iterdir()) == before
    # a non-empty OUT is kept unless --overwrite
    out = tmp_path / "out"
    out.mkdir()
    (out / "precious.txt").write_text("keep me")
    r = shelftote_cli("heightmap", cap, out)
    assert r.returncode == 2 and "--overwrite" in r.stderr
    assert (out / "precious.txt").read_text() == "keep me"
    r = shelftote_cli("heightmap", cap, out, "--overwrite")
    assert r.returncode == 0, r.stderr
    assert (out / "heightmap.depth.png").is_file() and not (out / "precious.txt").exists()


def test_atomic_writers_respect_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        with atomic_file(tmp_path / "a.json") as f:
            f.write("{}")
        assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o644
        os.chmod(tmp_path / "a.json", 0o640)  # a file's own mode survives a rewrite
        with atomic_file(tmp_path / "a.json") as f:
            f.write("{ }")
        assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o640
        with atomic_dir(tmp_path / "d") as d:
            (d / "x").write_text("x")
        assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755
        os.umask(0o077)
        with atomic_file(tmp_path / "b.json") as f:
            f.write("{}")
        assert stat.S_IMODE((tmp_path / "b.json").stat().st_mode) == 0o600
    finally:
        os.umask(old)


def test_generator_config_cannot_escape_out_or_take_wrong_types(tmp_path):
    import pytest

    from generators import shelftote_gen
    from shelftote.errors import InputError

    cfg = tmp_path / "c.yaml"
    for text, msg in (("split: a/b\n", "split must be a plain name"),
                      ("scenes: many\n", "scenes: expected int"),
                      ("use_scans: 3\n", "use_scans: expected bool"),
                      ("shelf_fraction: [1]\n", "shelf_fraction: expected float"),
                      ("sensor:\n  speckle: lots\n", "sensor.speckle: expected float")):
        cfg.write_text(text)
        with pytest.raises(InputError, match=msg.replace("[", r"\[")):
            shelftote_gen.config_from(str(cfg), {})
    cfg.write_text("split: ../escaped\n")  # end to end: one line, exit 2, nothing written
    r = _generators("run", "shelftote", "--out", tmp_path / "out", "--config", cfg)
    assert r.returncode == 2 and "split must be a plain name" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "escaped").exists() and not (tmp_path / "out").exists()


def _generators(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "generators.cli", *map(str, args)], capture_output=True, text=True)


def test_convert_refuses_nan_and_swapped_images(tmp_path):
    import shutil

    from apc_fixtures import copy_scene

    sample = shared_path("apc2016", "sample", "scene-0000")
    src = copy_scene(sample, tmp_path / "nan" / "scene-0000", n_frames=2)
    info = src / "cam.info.txt"
    lines = info.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.strip() and not line.startswith("#"))
    lines[k] = "nan " + " ".join(lines[k].split()[1:])
    info.write_text("\n".join(lines) + "\n")
    r = shelftote_cli("convert", "apc2016", src.parent, tmp_path / "out1", "--venue", "competition")
    assert r.returncode == 2 and "finite" in r.stderr and f"row {k + 1}" in r.stderr, r.stderr
    assert not (tmp_path / "out1").exists()
    src = copy_scene(sample, tmp_path / "swap" / "scene-0000", n_frames=2)
    shutil.copy(src / "frame-000001.depth.png", src / "frame-000001.color.png")
    r = shelftote_cli("convert", "apc2016", src.parent, tmp_path / "out2", "--venue", "competition")
    assert r.returncode == 2 and "frame-000001.color.png" in r.stderr and "8-bit RGB" in r.stderr, r.stderr
    r = shelftote_cli("convert", "apc2016", src.parent, tmp_path / "out3", "--venue", "competition", "--models",
                      tmp_path / "nonexistent")
    assert r.returncode == 2 and "models folder not found" in r.stderr


def test_heightmap_refuses_bad_intrinsics_and_bin_position(tmp_path):
    import shutil

    for name, text, msg in (("camera-0.intrinsics.txt", "0 0 320\n0 0 240\n0 0 1\n", "camera matrix"),
                            ("camera-0.intrinsics.txt", "nan 0 320\n0 600 240\n0 0 1\n", "finite"),
                            ("bin-position.txt", "0.1 nan 0.2\n", "finite")):
        cap = tmp_path / f"cap-{len(list(tmp_path.iterdir()))}"
        shutil.copytree(shared_path("arc2017", "parallel-jaw-demo"), cap)
        (cap / name).write_text(text)
        r = shelftote_cli("heightmap", cap, tmp_path / f"out-{cap.name}")
        assert r.returncode == 2 and name in r.stderr and msg in r.stderr, r.stderr
        assert not (tmp_path / f"out-{cap.name}").exists()


def test_describe_prints_a_config_that_config_accepts(tmp_path):
    from generators import affordance_gen, executor, shelftote_gen

    for mod, cls in ((shelftote_gen, shelftote_gen.GenConfig), (affordance_gen, affordance_gen.AffordanceConfig)):
        p = tmp_path / f"{mod.__name__}.yaml"
        p.write_text(executor.config_yaml(cls()))
        assert mod.config_from(str(p), {}) == cls()
    p = tmp_path / "bad.yaml"
    p.write_text("suction:\n  cup_radius_m: wide\n")
    import pytest

    from shelftote.errors import InputError

    with pytest.raises(InputError, match="suction.cup_radius_m: expected float"):
        affordance_gen.config_from(str(p), {})


def _png_with(tmp_path, name, damage):
    import struct
    import zlib

    import cv2
    import numpy as np

    ok, buf = cv2.imencode(".png", np.full((48, 64, 3), 90, np.uint8))
    b = bytearray(buf.tobytes())
    if damage == "text-crc":  # an ancillary chunk with a bad CRC: libpng warns and decodes the image
        data = b"Comment\x00hello"
        crc = (zlib.crc32(b"tEXt" + data) ^ 1) & 0xFFFFFFFF
        b[33:33] = struct.pack(">I", len(data)) + b"tEXt" + data + struct.pack(">I", crc)
    elif damage == "idat":  # the compressed pixels damaged: libpng fails
        i = b.index(b"IDAT") + 8
        b[i] ^= 0xFF
    p = tmp_path / name
    p.write_bytes(bytes(b))
    return p


def test_libpng_messages_never_reach_stderr(tmp_path):
    """libpng prints its warnings and errors on stderr itself; a damaged PNG is one line naming the file and
    libpng's reason, a readable PNG with a warning is silent."""
    import cv2
    import numpy as np

    depth = tmp_path / "d.png"
    cv2.imwrite(str(depth), np.full((48, 64), 5000, np.uint16))
    warn = _png_with(tmp_path, "warn.png", "text-crc")
    r = shelftote_cli("predict", "--method", "suction-baseline", "--color", warn, "--depth", depth,
                      "--out", tmp_path / "ok")
    assert r.returncode == 0, r.stderr
    assert "libpng" not in r.stderr
    bad = _png_with(tmp_path, "bad.png", "idat")
    r = shelftote_cli("predict", "--method", "suction-baseline", "--color", bad, "--depth", depth,
                      "--out", tmp_path / "no")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "bad.png" in lines[0] and "not a readable image" in lines[0] and "libpng error" in lines[0]
    assert "Traceback" not in r.stderr and not (tmp_path / "no").exists()


def test_a_killed_writers_partial_folder_is_swept(tmp_path):
    """kill -9 inside atomic_dir leaves `.NAME.HOST-PID.*.partial` beside NAME; the next write of NAME removes
    it (the process is gone), and never a live process's."""
    import subprocess
    import sys

    dest = tmp_path / "canonical"
    code = ("import os, sys; from shelftote.atomic import atomic_dir\n"
            f"with atomic_dir({str(dest)!r}) as t:\n"
            "    (t / 'half').write_text('x'); os.kill(os.getpid(), 9)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == -9
    left = [p.name for p in tmp_path.iterdir()]
    assert len(left) == 1 and left[0].startswith(".canonical.") and left[0].endswith(".partial")
    import socket

    writer = subprocess.Popen(["sleep", "60"])  # a live process, as if it were writing NAME now
    try:
        live = tmp_path / f".canonical.{socket.gethostname()}-{writer.pid}.abcdefgh.partial"
        live.mkdir()
        with atomic_dir(dest) as t:
            (t / "done").write_text("y")
    finally:
        writer.kill()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["canonical", live.name])
    assert (dest / "done").is_file()
