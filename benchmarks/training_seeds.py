"""The thesis's two central comparisons over training seeds (issue 29): VPG against grasp-only on completion of
the 11 challenging cases, and residual physics against physics-only on throwing rods and hammers. Each policy is
trained once per seed (`shelftote train ... --seed N --out MODELS_N/METHOD`); this script evaluates every
(policy, seed) it is given, reports each seed, the mean and the spread over seeds, and whether the direction
holds in each seed and pooled over them, with both rates, their counts and the difference in standard errors.

    python benchmarks/training_seeds.py OUT --comparison push-grasp --models 0=MODELS_0 1=MODELS_1 2=MODELS_2 --readme

MODELS_N is a folder as SHELFTOTE_MODELS names one (METHOD/model.pt and manifest.json inside); the seed a policy
was trained with is read from its manifest and must be N, and every policy must have been trained for the same
number of steps. Evaluations are cached in OUT/seed-N/METHOD-SET (run again to add seeds). The throw comparison
tests `--test-steps` per object set (default the thesis's 1,000). The block written is
`seeds-COMPARISON-STEPS`, STEPS the training length (`seeds-throw-15000`), so that comparisons at different
training lengths stand side by side; throwing policies trained with `--follow-through turning` are evaluated
with it, and their block is `seeds-throw-STEPS-turning`; a residual trained with `--landing free-flight` adds
`-free-flight` to it. A cached evaluation of other weights than the policy's is refused."""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

from evaluations import cached_eval, environment, standard_errors, verdict

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from shelftote.errors import InputError  # noqa: E402

# comparison: (a, b, what the evaluation is given, [(title, rate key, count of what the rate is over)])
COMPARISONS = {
    "push-grasp": ("vpg", "grasp-only", {"cases": "challenging", "runs": 3},
                   [("completion of the challenging cases", lambda r: (r["completion"], r["runs"]), "runs")]),
    "throw": ("residual-physics", "physics-only", {"objects": "rods,hammers", "steps": 1000},
              [(f"throw success on {s}", (lambda s: lambda r: (r["per_set"][s]["throw_success"],
                                                               r["per_set"][s]["grasps"]))(s), "throws")
               for s in ("rods", "hammers")]),
}


def trained_manifest(method: str, seed: int, models: Path) -> dict:
    """MODELS/METHOD/manifest.json of a policy whose training finished with seed `seed` (else InputError)."""
    manifest = models / method / "manifest.json"
    if not manifest.is_file():
        raise InputError(models / method, "no manifest.json (its training has not finished)")
    man = json.loads(manifest.read_text())
    if int(man.get("seed", man.get("config", {}).get("seed", -1))) != seed:
        raise InputError(models / method, f"trained with seed {man.get('seed')}, not {seed}")
    return man


def evaluate(comparison: str, method: str, seed: int, models: Path, out: Path, params: dict, man: dict) -> dict:
    """The evaluation of the policy in MODELS/METHOD (its manifest `man`), cached in OUT/seed-SEED."""
    with environment(SHELFTOTE_MODELS=str(models), SHELFTOTE_NO_REFERENCE_MODELS="1"):
        tag = params.get("cases", params.get("objects", "")).replace(",", "-")
        tag += f"-{params['steps']}" if "steps" in params else ""
        tag += f"-{params['follow_through']}" if "follow_through" in params else ""
        r = cached_eval(out / f"seed-{seed}" / f"{method}-{tag}", comparison, method, params,
                        weights=models / method / "model.pt")
    final = man.get("final_throw_success" if comparison == "throw" else "final_grasp_success")
    return {"result": r, "steps": man.get("steps"), "final": final}


def training_length(results: dict) -> int:
    """The one number of training steps of every (seed, policy) in `results` ({seed: {method: {"steps": ...}}},
    manifests or evaluations); a comparison over seeds mixes no lengths (InputError naming each policy's steps
    where they differ)."""
    steps = {r["steps"] for per in results.values() for r in per.values()}
    if len(steps) != 1:
        trained = "; ".join(f"seed {s} {m} {r['steps']}" for s, per in sorted(results.items()) for m, r in per.items())
        raise InputError(None, f"the policies were trained for different numbers of steps ({trained}); "
                               "compare one length")
    return steps.pop()


def the_one(got: dict, differ: str, default: str) -> str:
    """The one value of `got` ({(seed, ...): value}; `default` when empty); InputError "`differ` (seed S ...
    value; ...); compare one" where they differ."""
    if len(set(got.values())) > 1:
        raise InputError(None, f"{differ} (" + "; ".join(f"seed {' '.join(map(str, k))} {v}"
                                                         for k, v in sorted(got.items())) + "); compare one")
    return next(iter(got.values()), default)


def follow_through(manifests: dict) -> str:
    """The one follow-through of the throw (shelftote.tossing.FOLLOW_THROUGH) every policy in `manifests`
    ({seed: {method: manifest}}) was trained with, which their evaluations then use (manifests written before the
    option existed: "straight"); InputError naming each where they differ."""
    return the_one({(s, m): man.get("environment", {}).get("follow_through", "straight")
                    for s, per in manifests.items() for m, man in per.items()},
                   "the policies were trained with different follow-throughs", "straight")


def landing(manifests: dict, method: str) -> str:
    """The one landing point (shelftote.tossing.LANDINGS) the throw labels of `method` came from over the seeds
    of `manifests` (configurations written before the option existed: "crossing"); InputError where they differ."""
    return the_one({(s,): per[method].get("config", {}).get("landing", "crossing")
                    for s, per in manifests.items()},
                   f"{method}'s seeds were trained with different landing points", "crossing")


def summarise(comparison: str, results: dict) -> tuple[dict, list[str]]:
    """{rate title: {method: {seed: (rate, n)}}} and the lines of the block."""
    a, b, _, rates = COMPARISONS[comparison]
    table, lines = {}, []
    seeds = sorted(results)
    for title, rate, unit in rates:
        per = {m: {s: rate(results[s][m]["result"]) for s in seeds} for m in (a, b)}
        table[title] = per
        rows = [f"| seed | {a} | {b} | {a} above {b} |", "|---|---|---|---|"]
        for s in seeds:
            (pa, na), (pb, nb) = per[a][s], per[b][s]
            rows.append(f"| {s} | {pa:.1f} ({na} {unit}) | {pb:.1f} ({nb} {unit}) | "
                        f"{verdict(pa, pb)}, {standard_errors(pa / 100, na, pb / 100, nb)} |")

        def mean_sd(m):
            v = [per[m][s][0] for s in seeds]
            return statistics.fmean(v), (statistics.stdev(v) if len(v) > 1 else 0.0), min(v), max(v)

        ma, mb = mean_sd(a), mean_sd(b)
        rows.append(f"| mean ± sd (min-max) | {ma[0]:.1f} ± {ma[1]:.1f} ({ma[2]:.1f}-{ma[3]:.1f}) | "
                    f"{mb[0]:.1f} ± {mb[1]:.1f} ({mb[2]:.1f}-{mb[3]:.1f}) | |")
        # pooled over seeds: the rates of all runs (throws) together
        na, nb = (sum(per[m][s][1] for s in seeds) for m in (a, b))
        pa = sum(per[a][s][0] * per[a][s][1] for s in seeds) / max(na, 1) / 100
        pb = sum(per[b][s][0] * per[b][s][1] for s in seeds) / max(nb, 1) / 100
        held = sum(per[a][s][0] > per[b][s][0] for s in seeds)
        lines += [f"{title.capitalize()}, {len(seeds)} training seed{'s' if len(seeds) > 1 else ''}:", "",
                  *rows, "",
                  f"{a} above {b}: in {held} of {len(seeds)} seeds; pooled {verdict(pa, pb)} "
                  f"({100 * pa:.1f} against {100 * pb:.1f} over {na} and {nb} {unit}, "
                  f"{standard_errors(pa, na, pb, nb)}).", ""]
    return table, lines


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("out", type=Path)
    p.add_argument("--comparison", choices=sorted(COMPARISONS), required=True)
    p.add_argument("--models", nargs="+", required=True, help="SEED=FOLDER, one per training seed")
    p.add_argument("--test-steps", type=int, help="throw: test steps per object set (default 1000, the thesis's)")
    p.add_argument("--readme", action="store_true")
    a = p.parse_args()
    first, second, params, _ = COMPARISONS[a.comparison]
    if a.test_steps is not None:
        if "steps" not in params:
            raise InputError(None, f"--test-steps: the {a.comparison} comparison runs the cases, not test steps")
        params = {**params, "steps": a.test_steps}
    folders = {}
    for item in a.models:
        seed, _, folder = item.partition("=")
        if not seed.isdigit() or not folder:
            raise InputError(None, f"--models {item!r}: expected SEED=FOLDER")
        folders[int(seed)] = Path(folder)
    manifests = {s: {m: trained_manifest(m, s, f) for m in (first, second)} for s, f in sorted(folders.items())}
    steps = training_length(manifests)  # before any evaluation is run
    suffix = ""  # of the block's key
    ft = follow_through(manifests) if a.comparison == "throw" else "straight"
    if ft != "straight":  # evaluated as they were trained
        params = {**params, "follow_through": ft}
        suffix = f"-{ft}"
    labels = landing(manifests, first) if a.comparison == "throw" else "crossing"  # physics-only learns no throw
    if labels != "crossing":
        suffix += f"-{labels}"
    results = {s: {m: evaluate(a.comparison, m, s, folders[s], a.out, params, man) for m, man in per.items()}
               for s, per in manifests.items()}
    table, lines = summarise(a.comparison, results)
    print(json.dumps({"steps": steps, "table": {t: {m: {str(s): v for s, v in d.items()} for m, d in per.items()}
                                                for t, per in table.items()}}))
    if a.readme:
        import readme

        how = ", ".join(f"{k} {v}" for k, v in params.items())
        test = f" --test-steps {params['steps']}" if "steps" in params else ""
        head = (f"Over training seeds (`python benchmarks/training_seeds.py OUT --comparison {a.comparison} --models "
                f"SEED=FOLDER ...{test} --readme`): each policy trained {steps} steps per seed"
                + (f", {first}'s throw labels from {labels} landings" if labels != "crossing" else "")
                + f", evaluated with {how}.\n\n")
        finals = "; ".join(f"{m} " + ", ".join(f"seed {sd} {100 * results[sd][m]['final']:.1f}"
                                               for sd in sorted(results) if results[sd][m]["final"] is not None)
                           for m in (first, second))
        what = "throw" if a.comparison == "throw" else "grasp"
        tail = (f"\nAt the end of training, {what} success (the training curve's last value, from each manifest): "
                f"{finals} %; a seed whose policy never learned shows here.") if finals.strip() else ""
        readme.update(f"seeds-{a.comparison}-{steps}{suffix}", head + "\n".join(lines) + tail)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
