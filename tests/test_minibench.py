"""The embedded mini benchmark's cache: reused while the installed generator's version matches, regenerated
when it does not or when asked (generation itself is tested in test_generators.py)."""

from __future__ import annotations

import json

from shelftote import minibench


class _FakeGenerator:
    version = 3
    made: list = []

    @staticmethod
    def make_minibench(dest):
        _FakeGenerator.made.append(dest)


class _EP:
    name = "shelftote"

    @staticmethod
    def load():
        return _FakeGenerator


def _cache(tmp_path, version):
    from shelftote.hashing import MARKER, tree_sha256

    dest = tmp_path / "shelftote"
    dest.mkdir(parents=True)
    (dest / "dataset_info.json").write_text("{}")
    (dest / "generator_run.json").write_text(json.dumps({"generator": "shelftote", "version": version}))
    (dest / MARKER).write_text(tree_sha256(dest)["sha256"] + "\n")  # as generation records it
    return dest


def test_cache_reused_regenerated_when_older_or_asked(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SHELFTOTE_MINIBENCH", str(tmp_path))
    monkeypatch.setattr(minibench.md, "entry_points", lambda group: [_EP()])
    _FakeGenerator.made.clear()
    dest = _cache(tmp_path, 3)
    assert minibench.mini_benchmark("pose") == dest and _FakeGenerator.made == []
    assert minibench.mini_benchmark("pose", regenerate=True) == dest and _FakeGenerator.made == [dest]
    (dest / "generator_run.json").write_text(json.dumps({"version": 2}))
    minibench.mini_benchmark("segmentation")
    assert len(_FakeGenerator.made) == 2 and "version 2" in capsys.readouterr().err


def test_cache_checked_by_what_it_holds(tmp_path, monkeypatch, capsys):
    """The same generator version but other bytes (a cache made by other code, or edited): regenerated."""
    from shelftote.hashing import MARKER, tree_sha256

    monkeypatch.setenv("SHELFTOTE_MINIBENCH", str(tmp_path))
    monkeypatch.setattr(minibench.md, "entry_points", lambda group: [_EP()])
    _FakeGenerator.made.clear()
    dest = _cache(tmp_path, 3)
    (dest / "dataset_info.json").write_text('{"edited": true}')
    minibench.mini_benchmark("pose")
    assert _FakeGenerator.made == [dest] and "other bytes" in capsys.readouterr().err
    assert (dest / MARKER).read_text().strip() == tree_sha256(dest)["sha256"]  # recorded anew
    (dest / MARKER).unlink()
    minibench.mini_benchmark("pose")
    assert len(_FakeGenerator.made) == 2 and "no record of its content" in capsys.readouterr().err
