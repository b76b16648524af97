import subprocess
import sys


def test_help_is_fast_and_light():
    code = ("import sys, time; t = time.time(); from shelftote.cli import build_parser; build_parser(); "
            "heavy = [m for m in ('torch', 'sapien', 'open3d', 'mani_skill', 'cv2', 'trimesh') if m in sys.modules]; "
            "print(heavy, time.time() - t)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    heavy, dt = p.stdout.rsplit(" ", 1)
    assert heavy == "[]", heavy
    assert float(dt) < 0.5
    p = subprocess.run(["shelftote", "--help"], capture_output=True, text=True)
    assert p.returncode == 0 and "convert" in p.stdout


def test_doctor_lists_packages():
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "doctor", "--no-vulkan"], capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "numpy" in p.stdout and "open3d" in p.stdout
    weights = next(line for line in p.stdout.splitlines() if line.startswith("model weights"))
    assert "shipped" in weights and "reference models" in weights and "yours in" in weights


def test_generators_cli_lists():
    p = subprocess.run(["generators", "list"], capture_output=True, text=True)
    assert p.returncode == 0
    p = subprocess.run(["generators", "run", "no-such-generator"], capture_output=True, text=True)
    assert p.returncode == 2 and "unknown generator" in p.stderr and "Traceback" not in p.stderr


def test_show_gives_an_object_one_color_whatever_the_order():
    from shelftote.show import object_colors
    from tests.helpers import tiny_scene

    sc = tiny_scene(0)
    a = {k: tuple(v) for k, v in object_colors(sc).items()}
    sc.objects = list(reversed(sc.objects))  # as predictions sorted by score would order them
    b = {k: tuple(v) for k, v in object_colors(sc).items()}
    assert a == b and len(set(a.values())) == len(a)


def test_a_reader_that_stops_early_gets_no_traceback(monkeypatch):
    """`shelftote methods | head -1` and `generators list | head -1`: the listing stops quietly, status 0, when
    its reader closes the pipe."""
    import os

    from generators import cli as generators_cli
    from shelftote import cli

    r, w = os.pipe()

    class ClosedPipe:  # what print meets once head has exited
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            pass

        def fileno(self):
            return w

    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    try:
        assert cli.main(["methods"]) == 0
        assert generators_cli.main(["list"]) == 0
    finally:
        os.close(r), os.close(w)


def _options_without_help(help_text: str) -> list[str]:
    """Options of an argparse --help listing that have no help text (nothing after the flag and no indented
    continuation line)."""
    lines = help_text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.rstrip().endswith(":") and "options" in line)
    bare = []
    for i in range(start + 1, len(lines)):
        line = lines[i]
        if not line.startswith("  -"):
            continue
        words = line.strip().split()
        flag_part = line.strip().split("  ")[0]
        has_text = len(line.strip()) > len(flag_part)
        continued = i + 1 < len(lines) and lines[i + 1].startswith(" " * 8) and not lines[i + 1].strip().startswith("-")
        if not has_text and not continued:
            bare.append(words[0])
    return bare


def test_every_generator_option_has_help_text():
    names = [line.split()[0] for line in subprocess.run([sys.executable, "-m", "generators.cli", "list"],
                                                         capture_output=True, text=True).stdout.splitlines() if line]
    assert {"shelftote", "affordance", "products", "selfsup"} <= set(names)
    for name in names:
        p = subprocess.run([sys.executable, "-m", "generators.cli", "run", name, "--help"], capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        assert _options_without_help(p.stdout) == [], name
