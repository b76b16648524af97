"""The manual (docs/, mkdocs) builds with --strict, and every measured block has one home that its benchmark
script writes."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_mkdocs_builds_strict(tmp_path):
    pytest.importorskip("mkdocs")
    p = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                       cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-3000:]
    assert (tmp_path / "site" / "tasks" / "push-grasp" / "index.html").is_file()


def test_every_block_has_one_home_and_a_script_that_writes_it():
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    homes: dict[str, list[str]] = {}
    for p in docs:
        for key in re.findall(r"<!-- bench:([\w-]+) -->", p.read_text()):
            homes.setdefault(key, []).append(str(p.relative_to(ROOT)))
    assert {k: v for k, v in homes.items() if len(v) != 1} == {}
    literal, prefixes = set(), set()
    for script in (ROOT / "benchmarks").glob("*.py"):
        text = script.read_text()
        literal |= set(re.findall(r'readme\.update\(\s*"([\w-]+)"', text))
        prefixes |= set(re.findall(r'readme\.update\(\s*f"([\w-]+)\{', text))  # f"thesis-{name}"
    written = {k for k in homes if k in literal or any(k.startswith(p) for p in prefixes)}
    assert sorted(set(homes) - written) == []


def test_the_readme_is_a_front_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 160
    for link in re.findall(r"\]\((docs/[^)#]+)", text):
        assert (ROOT / link).is_file(), link
