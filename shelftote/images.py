"""Image IO at the edge: color and depth PNGs and the depth encodings of the original systems.

Depth in memory is always float32 meters with 0 = missing.
"""

from __future__ import annotations

import contextlib
import os
import struct
import sys
import tempfile
import threading
import zlib
from pathlib import Path

import cv2
import numpy as np

from .errors import InputError


_STDERR_LOCK = threading.Lock()


@contextlib.contextmanager
def _libpng_messages(said: list[str]):
    """Collect what the C libraries print on file descriptor 2 while decoding (libpng writes its warnings and
    errors there itself, bypassing Python), into `said`; any line not from libpng is passed on to stderr."""
    with _STDERR_LOCK, tempfile.TemporaryFile() as tmp:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            for line in tmp.read().decode("utf-8", "replace").splitlines():
                if line.startswith("libpng"):
                    said.append(line.strip())
                elif line.strip():
                    print(line, file=sys.stderr)


MAX_PIXELS = 64_000_000  # 8000 x 8000: beyond any camera or heightmap the benchmarks use


def png_size(data: np.ndarray) -> tuple[int, int]:
    """(width, height) a PNG's header claims, (0, 0) for anything that is not a PNG."""
    b = data[:24].tobytes()
    if len(b) < 24 or b[:8] != b"\x89PNG\r\n\x1a\n" or b[12:16] != b"IHDR":
        return 0, 0
    return int.from_bytes(b[16:20], "big"), int.from_bytes(b[20:24], "big")


def _read(path: Path, flags: int) -> np.ndarray:
    """Decode an image file; libpng's own stderr lines never reach the terminal: an unreadable file raises one
    InputError that quotes libpng's error, a readable one's warnings are dropped."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as e:
        raise InputError(path, f"cannot read ({e.strerror or e})") from None
    said: list[str] = []
    w, h = png_size(data)
    if w * h > MAX_PIXELS:  # refuse before decoding: a header can claim any size
        raise InputError(path, f"the image claims {w} x {h} pixels, more than the {MAX_PIXELS:,} accepted")
    with _libpng_messages(said):
        try:
            img = cv2.imdecode(data, flags) if data.size else None
        except cv2.error as e:  # OpenCV's own limits (a header claiming more pixels than it decodes)
            raise InputError(path, f"not a readable image ({str(e).strip().splitlines()[-1][:120]})") from None
    if img is None:
        why = next((m for m in said if "error" in m), None)
        raise InputError(path, "not a readable image" + (f" ({why})" if why else ""))
    return img


def read_color(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """HxWx3 uint8 RGB. `shape` = (height, width) to check."""
    img = _read(Path(path), cv2.IMREAD_COLOR)
    img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    _check_shape(path, img, shape)
    return img


def png_header(path: str | Path) -> tuple[int, int, int, int] | None:
    """(width, height, bit depth, color type) from a PNG file's IHDR chunk, or None when the file does not start
    like a PNG. Color type 2 is RGB, 0 gray, 6 RGBA, 3 palette."""
    with open(path, "rb") as f:
        head = f.read(33)
    if len(head) < 33 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    w, h, depth, ctype = struct.unpack(">IIBB", head[16:26])
    return w, h, depth, ctype


def png_intact(data: bytes) -> bool:
    """True when `data` is a whole PNG: the signature, IHDR first, every chunk's CRC right, IEND last and
    nothing after it. (A truncated or damaged file fails; the zlib stream inside is not decoded.)"""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return False
    i, first = 8, True
    while i + 12 <= len(data):
        n = struct.unpack(">I", data[i:i + 4])[0]
        kind = data[i + 4:i + 8]
        end = i + 12 + n
        if end > len(data) or (first and kind != b"IHDR"):
            return False
        if zlib.crc32(data[i + 4:i + 8 + n]) != struct.unpack(">I", data[i + 8 + n:end])[0]:
            return False
        if kind == b"IEND":
            return end == len(data)
        i, first = end, False
    return False


def is_rgb8_png(path: str | Path, shape: tuple[int, int] | None = None) -> bool:
    """True when `path` starts as a PNG of 8-bit RGB pixels (of `shape` = (height, width), where given), so that
    it can be kept as it is where an RGB PNG is wanted (once `png_intact` says its bytes are whole)."""
    hdr = png_header(path)
    return hdr is not None and hdr[2:] == (8, 2) and (shape is None or (hdr[1], hdr[0]) == tuple(shape))


def write_color(path: str | Path, rgb: np.ndarray) -> None:
    """Write HxWx3 uint8 RGB as PNG (fixed compression for byte-identical output)."""
    Path(path).write_bytes(_encode(cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2BGR), "color"))


def _read_single_channel(path: str | Path, dtype, shape) -> np.ndarray:
    img = _read(Path(path), cv2.IMREAD_UNCHANGED)
    if img.ndim != 2 or img.dtype != dtype:
        bits = np.dtype(dtype).itemsize * 8
        raise InputError(path, f"expected a single-channel {bits}-bit PNG, got {img.dtype} with shape {img.shape}")
    _check_shape(path, img, shape)
    return img


def read_uint16(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """A single-channel 16-bit PNG (depth, confidences) as HxW uint16; anything else is an InputError."""
    return _read_single_channel(path, np.uint16, shape)


def read_uint8(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """A single-channel 8-bit PNG (label images, masks) as HxW uint8."""
    return _read_single_channel(path, np.uint8, shape)


def write_png(path: str | Path, img: np.ndarray, content: str | None = None) -> None:
    """Write a uint8 or uint16 single-channel image as PNG. `content` picks the encoder settings (see
    PNG_MODES): by default "sparse" for 8-bit images (labels, masks) and "smooth" for 16-bit ones (clean
    depth); "noisy" for sensor depth."""
    Path(path).write_bytes(encode_png(img, content))


def encode_png(img: np.ndarray, content: str | None = None) -> bytes:
    """The PNG bytes of a uint8 or uint16 single-channel image (see write_png)."""
    if img.dtype not in (np.uint8, np.uint16) or img.ndim != 2:
        raise TypeError(f"PNG images here are single-channel uint8 or uint16, got {img.dtype} {img.shape}")
    return _encode(np.ascontiguousarray(img), content or ("sparse" if img.dtype == np.uint8 else "smooth"))


# zlib level 1 with one fixed row filter and zlib strategy per kind of content, so output is byte-identical.
# libpng's default tries all five row filters on every row; a fixed pair, chosen per kind on generated 640x480
# frames, takes about half the encoding time at about the same size.
PNG_MODES = {
    "color": (cv2.IMWRITE_PNG_FILTER_NONE, cv2.IMWRITE_PNG_STRATEGY_DEFAULT),
    "smooth": (cv2.IMWRITE_PNG_FILTER_UP, cv2.IMWRITE_PNG_STRATEGY_DEFAULT),
    "noisy": (cv2.IMWRITE_PNG_FILTER_SUB, cv2.IMWRITE_PNG_STRATEGY_RLE),
    "sparse": (cv2.IMWRITE_PNG_FILTER_NONE, cv2.IMWRITE_PNG_STRATEGY_RLE),
}


def _encode(img: np.ndarray, content: str) -> bytes:
    png_filter, strategy = PNG_MODES[content]
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, strategy,
                                         cv2.IMWRITE_PNG_FILTER, png_filter])
    if not ok:
        raise OSError("PNG encoding failed")
    return buf.tobytes()


def _check_shape(path, img, shape) -> None:
    if shape is not None and tuple(img.shape[:2]) != tuple(shape):
        raise InputError(path, f"image is {img.shape[1]}x{img.shape[0]}, expected {shape[1]}x{shape[0]}")


# --- depth encodings -------------------------------------------------------------------------------------------

def decode_apc2016_depth(raw: np.ndarray) -> np.ndarray:
    """APC 2016 depth PNG values -> float32 meters.

    The original system stored deci-millimetres circularly shifted right by 3 bits:
    depth_m = (((d << 13) | (d >> 3)) & 0xFFFF) / 10000.
    """
    return (unshift_apc2016_depth(raw).astype(np.float32) / 10000.0).astype(np.float32)


def unshift_apc2016_depth(raw: np.ndarray) -> np.ndarray:
    """APC 2016 shifted PNG values -> plain uint16 deci-millimetres."""
    d = np.asarray(raw, dtype=np.uint16)
    return (d << np.uint16(13)) | (d >> np.uint16(3))  # uint16 arithmetic drops the bits shifted out


def encode_apc2016_depth(depth_m: np.ndarray) -> np.ndarray:
    """Inverse of `decode_apc2016_depth` (meters -> shifted uint16), for exporting to the original layout."""
    d = np.round(np.clip(depth_m, 0, 6.5535) * 10000.0).astype(np.uint32)
    return (((d >> 13) | (d << 3)) & 0xFFFF).astype(np.uint16)


def decode_deci_mm(raw: np.ndarray, dtype=np.float32) -> np.ndarray:
    """ARC 2017 depth PNG (plain uint16 deci-millimetres) -> meters, float32 by default; float64 where the
    original decoded in double (`getHeightmap.m`'s `double(imread(...)) / 10000`)."""
    if np.dtype(dtype) == np.float64:
        return raw.astype(np.float64) / 10000.0
    return (raw.astype(np.float32) / 10000.0).astype(np.float32)


def encode_deci_mm(depth_m: np.ndarray) -> np.ndarray:
    """Meters -> uint16 deci-millimetres (ARC 2017 layout, and the canonical depth PNG); values past 6.5535 m
    saturate, NaN is 0. float32 arithmetic: exact for depth decoded from whole deci-millimetres."""
    d = np.fmin(np.fmax(np.asarray(depth_m, np.float32) * np.float32(10000.0), 0), 65535)  # fmax(NaN, 0) = 0
    return np.rint(d, out=d).astype(np.uint16)


def read_depth_apc2016(path: str | Path, shape=None) -> np.ndarray:
    return decode_apc2016_depth(read_uint16(path, shape))


def read_deci_mm_apc2016(path: str | Path, shape=None) -> np.ndarray:
    """An APC 2016 depth PNG as plain uint16 deci-millimetres (what a canonical depth PNG stores)."""
    return unshift_apc2016_depth(read_uint16(path, shape))


def read_depth_deci_mm(path: str | Path, shape=None, dtype=np.float32) -> np.ndarray:
    return decode_deci_mm(read_uint16(path, shape), dtype)


def read_affordance_label(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """An ARC 2017 affordance label PNG: uint8, 0 negative / 128 positive / 255 unlabeled (anything else: error)."""
    lab = read_uint8(path)
    if shape is not None and lab.shape != tuple(shape):
        raise InputError(path, f"label is {lab.shape[1]}x{lab.shape[0]}, expected {shape[1]}x{shape[0]}")
    from .constants import AFFORDANCE_NEGATIVE, AFFORDANCE_POSITIVE, AFFORDANCE_UNLABELED

    bad = ~np.isin(lab, (AFFORDANCE_NEGATIVE, AFFORDANCE_POSITIVE, AFFORDANCE_UNLABELED))
    if bad.any():
        raise InputError(path, f"label value {int(lab[bad][0])} is not 0, 128 or 255")
    return lab
