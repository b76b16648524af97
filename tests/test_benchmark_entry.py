"""How a benchmark script leaves: through `evaluations.run_main`, so that bad input is one line and exit code 2
(never a traceback), as for the CLIs, and a SAPIEN script's successful run leaves before interpreter teardown."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from shelftote.errors import InputError

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

import readme  # noqa: E402


def _main_block(path: Path) -> list[ast.stmt] | None:
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.If) and ast.unparse(node.test) == "__name__ == '__main__'":
            return node.body
    return None


@pytest.mark.parametrize("script", sorted(p.name for p in BENCH.glob("*.py") if _main_block(p)))
def test_every_script_leaves_through_run_main(script):
    body = _main_block(BENCH / script)
    calls = [ast.unparse(s.value.func) for s in body if isinstance(s, ast.Expr) and isinstance(s.value, ast.Call)]
    assert calls[-1:] == ["run_main"], f"{script}: its __main__ block ends in {calls[-1:] or 'no call'}"


def _script(*args, cwd):
    return subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    p = _script(BENCH / "training_seeds.py", tmp_path / "out", "--comparison", "throw", "--models",
                f"0={tmp_path / 'none'}", cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    assert p.stderr == f"training_seeds: {tmp_path / 'none' / 'residual-physics'}: no manifest.json " \
                       "(its training has not finished)\n"
    assert not (tmp_path / "out").exists()


def test_a_missing_block_is_bad_input_naming_the_file(tmp_path):
    doc = tmp_path / "page.md"
    doc.write_text("no blocks here\n")
    with pytest.raises(InputError, match=f"^{doc}: no block <!-- bench:k -->"):
        readme.update("k", "text", doc)
    assert doc.read_text() == "no blocks here\n"
    with pytest.raises(InputError, match="block <!-- bench:no-such-key --> is in 0 files"):
        readme.where("no-such-key")


@pytest.mark.parametrize("hard_exit", [False, True])
def test_a_successful_run_flushes_its_output_and_exits_0(tmp_path, hard_exit):
    code = (f"import sys; sys.path.insert(0, {str(BENCH)!r}); from evaluations import run_main; "
            f"run_main(lambda: print('done', end=''), hard_exit={hard_exit})")
    p = _script("-c", code, cwd=tmp_path)
    assert (p.returncode, p.stdout, p.stderr) == (0, "done", "")
