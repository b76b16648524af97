"""What `generators run affordance` yields: seconds per scene and the share of successful trials, by outcome.

Generates N scenes (default 6, seed 0, default config) into a temporary folder with one worker and counts the
trials in trials/*.json. Run: python benchmarks/affordance_labels.py [N]"""

import collections
import json
import sys
import tempfile
from pathlib import Path


def main(n: int = 6) -> None:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "aff"
        import shelftote

        gen = shelftote.generate("affordance", scenes=n, seed=0, out=out)
        res = {"scenes": n, "s_per_scene": round(gen["wall_s"] / n, 2)}
        for sub, key in (("suction", "seal"), ("parallel-jaw", "reason")):
            trials = [t for f in sorted((out / sub / "trials").glob("*.json")) for t in json.loads(f.read_text())["trials"]]
            res[f"{sub}_trials"] = len(trials)
            res[f"{sub}_success_pct"] = round(100 * sum(t["success"] for t in trials) / len(trials), 1)
            res[f"{sub}_outcomes"] = dict(collections.Counter(
                (t.get("reason") if key == "seal" and t["seal"] == "sealed" else t[key]) for t in trials))
    print(json.dumps(res))
    if "--readme" in sys.argv:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update("affordance-labels", f"Affordance labels (`python benchmarks/affordance_labels.py {n} --readme`, "
                      f"default config): {res['s_per_scene']} s per scene of {res['suction_trials'] // n} suction and "
                      f"{res['parallel-jaw_trials'] // n} grasp trials; {res['suction_success_pct']} % of suction and "
                      f"{res['parallel-jaw_success_pct']} % of grasp trials succeeded.")


if __name__ == "__main__":
    from evaluations import run_main

    run_main(lambda: main(int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else 6), hard_exit=True)
