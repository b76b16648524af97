"""benchmarks/throw_exploration.py on made training logs: it reads the first STEPS steps of each, counts over the
last LAST only the throws the policy chose (not the explored ones), shows the speeds by row of boxes and the
direction with both rates, and refuses a folder trained with another configuration."""

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
HEADER = "step,release_speed,ballistic_speed,object,grasp_success,target_box,landed_box,throw_success,speed_explored\n"


def _run(folder: Path, explore: bool, rows: list[str]) -> None:
    folder.mkdir(parents=True)
    (folder / "manifest.json").write_text(json.dumps({"config": {"seed": 0, "explore_throws": explore}}))
    (folder / "training.csv").write_text(HEADER + "".join(f"{i},{r}\n" for i, r in enumerate(rows)))


def test_exploration_block_from_made_logs(tmp_path):
    out = tmp_path / "out"
    # without: a flat 1.5 m/s, box 0 (row 1) hit, box 3 (row 2) missed; the 5th step is past --steps 4
    _run(out / "plain", False, ["1.5,1.55,ball,1,0,0,1,0", "1.5,2.15,ball,1,3,0,0,0", "1.5,1.55,ball,1,0,0,1,0",
                                "1.5,2.15,ball,1,3,0,0,0", "1.5,2.15,ball,1,3,3,1,0"])
    # with: step 0 explored (not counted), step 1 a failed grasp, steps 2-3 its own throws, both in the box
    _run(out / "explore", True, ["3.0,1.55,ball,1,0,-1,0,1", ",2.15,,0,3,-1,0,1", "1.6,1.55,ball,1,0,0,1,0",
                                 "2.1,2.15,ball,1,3,3,1,0"])
    p = subprocess.run([sys.executable, str(BENCH / "throw_exploration.py"), str(out), "--steps", "4",
                        "--last", "3"], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert p.returncode == 0, p.stderr
    res, text = p.stdout.split("\n", 1)
    res = json.loads(res)
    assert res["plain"]["own_throws"] == 3 and res["plain"]["own_hits"] == 1  # steps 1-3 of the first 4
    assert res["explore"]["own_throws"] == 2 and res["explore"]["explored_throws"] == 1
    assert "| without | 3 (3) | 33.3 % | 1.50 / 1.55 | 1.50 / 2.15 | - | - |" in text
    assert "| with --explore-throws | 2 (2) | 100.0 % | 1.60 / 1.55 | 2.10 / 2.15 | - | - |" in text
    assert "with the option 1 of its 3 throws in 4 steps were at a random speed" in text
    assert "With the exploration above without: yes (100.0 against 33.3 over 2 and 3 throws" in text
    (out / "explore" / "manifest.json").write_text(json.dumps({"config": {"seed": 0, "explore_throws": False}}))
    p = subprocess.run([sys.executable, str(BENCH / "throw_exploration.py"), str(out), "--steps", "4", "--last",
                        "3"], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert p.returncode == 2 and "with --explore-throws" in p.stderr and len(p.stderr.strip().splitlines()) == 1
