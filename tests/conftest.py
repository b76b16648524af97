import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SHELFTOTE_SHARED", REPO.parent / "shared")) / "data"


def shared_path(*parts) -> Path:
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real data not found at {p} (set SHELFTOTE_SHARED to the folder holding data/)")
    return p


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    # meshes are cached per session, never in the user's cache
    monkeypatch.setenv("SHELFTOTE_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))
    # methods use the weights a test trains, never the shipped reference models (tests/test_reference_models.py
    # checks those)
    monkeypatch.setenv("SHELFTOTE_NO_REFERENCE_MODELS", "1")


@pytest.fixture(scope="session")
def sample_scene():
    return shared_path("apc2016", "sample", "scene-0000")


@pytest.fixture(scope="session")
def models_dir():
    return shared_path("apc2016", "models")
