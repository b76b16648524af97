"""Benchmark (issue 31): the README's main job end to end, as a user runs it after the mini benchmark exists,

    shelftote eval --task pose --method pose-icp,pose-icp-gtseg --out OUT

timed as that command in this process (the interpreter's start-up and the imports, a few seconds, not included),
with each method's phases from its results.json
(`phase_time_s`, the task's phases: run (the method), match (apc16's matching and the BOP errors per view, the long
part), accumulate, summarize) and the numbers it gives, beside the inputs
they come from (the mini benchmark's content sha256, the shipped weights' sha256). Target: under 90 s on 2 cores.

    python benchmarks/main_job.py [--readme]

`--readme` writes this machine's line of the block `main-job` (README.md), keeping the lines of other mini
benchmarks: the mini benchmark is generated on the user's machine, and its bytes depend on the CPU's floating-point
paths (shelftote/machine.py), so the block holds one line per content sha256, each naming the machine it was
measured on. tests/test_main_job.py runs the same command and holds its numbers to the line of the mini benchmark
it got.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
METHODS = ("pose-icp", "pose-icp-gtseg")
COMMAND = ["shelftote", "eval", "--task", "pose", "--method", ",".join(METHODS)]
# what a user's shell would not have set: the shipped models, the default mini benchmark
UNSET = ("SHELFTOTE_MODELS", "SHELFTOTE_NO_REFERENCE_MODELS", "SHELFTOTE_MINIBENCH")


def numbers_line(method: str, r: dict) -> str:
    """The numbers of one method as the block states them (tests/test_main_job.py reads them back)."""
    a, b = r["table"]["all"], r.get("bop", {})
    return (f"{method}: rot {a['rot_acc']:.1f} % / trans {a['trans_acc']:.1f} % over {a['n_scored']} estimates, "
            f"BOP AR {b.get('ar', float('nan')):.4f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--readme", action="store_true")
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from shelftote.minibench import mini_benchmark

    mini_benchmark("pose")  # exists before the clock starts, as the target says
    for k in UNSET:  # a user's shell: the shipped models, the default mini benchmark
        os.environ.pop(k, None)
    from shelftote.cli import main as shelftote_main
    from shelftote.protocol import PHASES

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "results"
        t = time.perf_counter()
        rc = shelftote_main(COMMAND[1:] + ["--out", str(out)])
        wall = time.perf_counter() - t
        if rc != 0:
            raise SystemExit(f"the main job failed ({rc})")
        res = {m: json.loads((out / m / "results.json").read_text()) for m in METHODS}
    phases, lines, inside = [], [], 0.0
    for m in METHODS:
        ph = res[m]["result"]["phase_time_s"]
        inside += sum(ph.values())
        phases.append(f"{m}: " + ", ".join(f"{k} {ph[k]:.1f} s" for k in PHASES))
        lines.append(numbers_line(m, res[m]["result"]))
    cfg = res[METHODS[0]]["config"]
    weights = cfg.get("weights_sha256", {})
    from shelftote import machine

    line = (f"- **mini benchmark {cfg['dataset_content_sha256'][:12]}** ({machine.summary(cfg.get('machine'))}; "
            f"weights {', '.join(f'{Path(w).parent.name} {s[:12]}' for w, s in sorted(weights.items()))}, "
            f"{cfg.get('threads')} torch threads): {wall:.0f} s (target under 90 s; start-up not included); "
            + "; ".join(phases) + f"; tables and reports {wall - inside:.1f} s. It gives "
            + "; ".join(lines) + ".")
    print(line)
    if a.readme:
        import readme

        readme.update("main-job", block(line, readme.block("main-job")))


HEAD = ("The main job (`" + " ".join(COMMAND) + " --out results`, the mini benchmark already made; `python "
        "benchmarks/main_job.py --readme`), one line per mini benchmark it was measured on: the mini benchmark is "
        "generated on your machine and its bytes depend on the CPU's floating-point paths "
        "([Numbers and the machine](docs/evaluation.md#numbers-and-the-machine)), so each line names the "
        "content sha256 that `results.json` records (`config.dataset_content_sha256`) and the machine.")


def lines_of(text: str) -> dict[str, str]:
    """{content sha256 prefix: line} of a main-job block."""
    out = {}
    for ln in text.splitlines():
        m = re.match(r"- \*\*mini benchmark ([0-9a-f]{12})\*\*", ln)
        if m:
            out[m.group(1)] = ln
    return out


def block(line: str, old: str) -> str:
    """The block with `line` in place of the line of its mini benchmark (or added), the others kept."""
    lines = lines_of(old)
    lines[re.match(r"- \*\*mini benchmark ([0-9a-f]{12})", line).group(1)] = line
    return HEAD + "\n\n" + "\n".join(lines.values())


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    from evaluations import run_main

    run_main(main, hard_exit=True)
