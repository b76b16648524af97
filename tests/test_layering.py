"""The packages' imports point one way (docs: the design's layering): the core imports none of the others; eval,
generators, baselines and annotate import the core; baselines may import eval. Environments and methods are
found through entry points, not imports, so eval never imports generators or baselines."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("shelftote", "eval", "generators", "baselines", "annotate")
ALLOWED = {"shelftote": set(), "eval": {"shelftote"}, "generators": {"shelftote"},
           "baselines": {"shelftote", "eval"}, "annotate": {"shelftote"}}


def imports_of(path: Path, package: str) -> set[tuple[str, int]]:
    """(top-level package, line) of every import in `path`, relative ones resolved within `package`."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {(a.name.split(".")[0], node.lineno) for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            out.add((package if node.level else (node.module or "").split(".")[0], node.lineno))
    return out


def violations(root: Path = ROOT) -> list[str]:
    bad = []
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            for target, line in imports_of(path, pkg):
                if target in PACKAGES and target != pkg and target not in ALLOWED[pkg]:
                    bad.append(f"{path.relative_to(root)}:{line}: {pkg} -> {target}")
    return sorted(bad)


def test_imports_point_one_way():
    assert violations() == []


def test_the_check_catches_an_eval_to_generators_import(tmp_path):
    for pkg in PACKAGES:
        (tmp_path / pkg).mkdir()
    (tmp_path / "eval" / "x.py").write_text("def f():\n    from generators.envs.toss import TossEnv\n")
    (tmp_path / "baselines" / "y.py").write_text("from eval import metrics\nfrom . import z\n")
    assert violations(tmp_path) == ["eval/x.py:2: eval -> generators"]
