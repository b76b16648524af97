"""benchmarks/throw_labels.py's summary of the labels that hindsight gives, on hand-made throws."""

import sys
from pathlib import Path

import pytest

from shelftote import tossing as T

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import throw_labels as tl  # noqa: E402

TGT = T.target_point("train", 4)
V = T.ballistic_speed(T.release_point(TGT), TGT)


def _row(hit, crossing, free_flight):
    return {"hit": hit, "speed": V, "ballistic": V, "target": TGT.tolist(), "crossing": crossing,
            "free_flight": free_flight}


def test_labels_and_counts_per_landing_point():
    on = TGT.tolist()
    far = (TGT + [0.3, 0.0, 0.0]).tolist()  # crossed after a bounce off the far rim
    short = (TGT - [0.1, 0.0, 0.0]).tolist()  # headed for the near rim
    rows = [_row(True, on, on), _row(False, far, on), _row(False, None, short)]
    assert tl.label_pct(rows[0], "crossing") == pytest.approx(0.0, abs=1e-9)
    assert tl.label_pct(rows[1], "crossing") < -5 and tl.label_pct(rows[1], "free_flight") == pytest.approx(0, abs=1e-9)
    assert tl.label_pct(rows[2], "crossing") is None and tl.label_pct(rows[2], "free_flight") > 2
    s = tl.summarise(rows)
    assert (s["throws"], s["hits"], s["touched"], s["no_crossing"]) == (3, 1, 2, 1)
    assert s["crossing"]["labels"] == 2 and s["free_flight"]["labels"] == 3
    c, f = s["crossing"], s["free_flight"]
    assert (c["misses_long"], c["misses_short"], c["misses_none"]) == (1, 0, 1)  # the short one leaves no label
    assert (f["misses_long"], f["misses_short"], f["misses_none"]) == (0, 2, 0)  # a miss on target reads short (0)
    assert s["speed_pct"] == 0.0
    text = tl.block({"hand-placed": {"rods": s}}, 3, "turning", 2)
    assert "| hand-placed | rods | 3 | 1 | +0.0 % | 2 | 1 | crossing | 2 |" in text
    assert "| | | | | | | | free-flight | 3 |" in text
