"""The README's main job gives the README's numbers: the command run as written, its numbers held to the line
`benchmarks/main_job.py` wrote for the mini benchmark this machine generated (by content hash, with the same
shipped weights); a machine whose CPU makes a mini benchmark the README has no line for skips, naming it."""

import json
import os
import re
import sys
from pathlib import Path

import pytest

from tests.helpers import shelftote_cli

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import main_job  # noqa: E402


def _block() -> str:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- bench:main-job -->\n(.*?)\n<!-- /bench:main-job -->", text, re.S)
    assert m, "README.md has no main-job block (python benchmarks/main_job.py --readme)"
    return m.group(1)


def _numbers(text: str, method: str) -> tuple[str, str, str, str]:
    m = re.search(rf"{re.escape(method)}: rot (\S+) % / trans (\S+) % over (\d+) estimates, BOP AR (\S+?)[;.]?(?:\s|$)",
                  text)
    assert m, f"no numbers of {method} in {text!r}"
    return m.groups()


def test_the_main_job_gives_the_readmes_numbers(tmp_path):
    pytest.importorskip("sapien")
    block = _block()
    assert main_job.COMMAND[:4] == ["shelftote", "eval", "--task", "pose"]
    readme = (ROOT / "README.md").read_text()
    assert " ".join(main_job.COMMAND) + " --out results" in readme  # the set-up command is the one measured
    env = {k: v for k, v in os.environ.items() if k not in main_job.UNSET}
    p = shelftote_cli(*main_job.COMMAND[1:], "--out", tmp_path / "results", env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "the BOP 2019 protocol per view next" in p.stderr  # the apc16 numbers come before the long phase
    results = {m: json.loads((tmp_path / "results" / m / "results.json").read_text()) for m in main_job.METHODS}
    content = results[main_job.METHODS[0]]["config"]["dataset_content_sha256"][:12]
    lines = main_job.lines_of(block)
    if content not in lines:  # a CPU whose floating-point paths make another mini benchmark (shelftote/machine.py)
        pytest.skip(f"this machine ({results[main_job.METHODS[0]]['config']['machine']['cpu']}) generated mini "
                    f"benchmark {content}; the README has lines for {', '.join(lines)} only "
                    "(python benchmarks/main_job.py --readme adds this one)")
    line = lines[content]
    for m, r in results.items():
        assert r["config"]["dataset_content_sha256"][:12] == content  # both methods on the same data
        for w, sha in r["config"].get("weights_sha256", {}).items():
            assert sha[:12] in line, f"measured with other weights than {w}"
        ours = _numbers(main_job.numbers_line(m, r["result"]), m)
        theirs = _numbers(line, m)
        assert ours[:3] == theirs[:3]  # the apc16 accuracies and their counts, digit for digit
        # BOP AR to 0.01: its third decimal has moved between runs on one mini benchmark (the cause is not
        # isolated; the thresholded apc16 accuracies did not move)
        assert abs(float(ours[3]) - float(theirs[3])) < 0.01
        assert set(r["result"]["phase_time_s"]) == {"run", "match", "accumulate", "summarize"}


def test_pose_icp_gtseg_gives_the_same_estimates_alone_and_after_pose_icp(monkeypatch):
    """No state of one method leaks into the next in one process (as `--method pose-icp,pose-icp-gtseg` runs them):
    the oracle-segmentation variant's estimates on the first mini-benchmark scene are the same floats alone and
    after pose-icp has run on it."""
    pytest.importorskip("sapien")
    import numpy as np

    from eval.methods import load
    from eval.task_pose import attach_background, without_ground_truth
    from shelftote.bop import Dataset
    from shelftote.minibench import mini_benchmark
    from shelftote.show import load_models

    monkeypatch.delenv("SHELFTOTE_NO_REFERENCE_MODELS", raising=False)  # pose-icp on the shipped network
    ds = Dataset(mini_benchmark("pose"))
    models = load_models(ds, list(ds.models_info))
    sid = ds.scene_ids("test")[0]

    def run(name):
        sc = without_ground_truth(ds.scene("test", sid), keep_labels=name.endswith("gtseg"))
        attach_background(sc, ds.root, {})
        return load(name, "pose").predict(sc, models)

    alone = run("pose-icp-gtseg")
    run("pose-icp")
    after = run("pose-icp-gtseg")
    assert [(o, s) for o, _, s in alone] == [(o, s) for o, _, s in after] and len(alone) >= 2
    assert all(np.array_equal(a, b) for (_, a, _), (_, b, _) in zip(alone, after))
