"""The reference models shipped with the package (`baselines/reference_models/NAME/`): put them there with their
measured scores, and check that retraining with a manifest's settings gives those scores again.

    # train the candidates (see TRAINING below: the data generators and `shelftote train` commands), then
    python benchmarks/reference_models.py ship --from MODELS --work WORK [--readme]
    python benchmarks/reference_models.py check fcn-seg-color --work WORK     # retrain and compare
    python benchmarks/reference_models.py rescore [--only NAMES]               # scores on this machine's mini benchmark

`ship` scores every candidate in MODELS (a folder of NAME/model.pt + manifest.json, as `shelftote train --out`
writes them; the networks' weights stored as float16, scored as stored) the way its task's `shelftote eval`
scores it, on the data named in SCORING (the embedded mini
benchmark for segmentation and pose; the test split of the generated training sets otherwise; the pushing and
throwing policies keep the scores of their table runs, `--scores-from`, since those take hours), copies model.pt
and the manifest with a `reference` entry (scores, the commands that made the data and the model, the command that
scored it) into the package, and writes the README block `reference-models`.

The mini benchmark is generated on the user's machine and its bytes depend on the CPU (shelftote/machine.py), so
a score on it is recorded per content sha256 (`mini_benchmarks` in the manifest's score entry, with the machine);
`rescore` adds this machine's. tests/test_reference_models.py holds a shipped model to the entry of the mini
benchmark it gets.

`check` regenerates the data (deterministic for a seed), retrains with the recorded command into WORK, scores the
new model as `ship` did and prints both; it fails when a score moves by more than TOLERANCE points."""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from evaluations import env_version, run_command  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "baselines" / "reference_models"
TOLERANCE = 3.0  # percentage points, the noise between machines stated in the README

CONFIGS = {"procedural.yaml": "use_scans: false\n"}  # the generator configs the data commands name
SEG_DATA = "generators run shelftote --config procedural.yaml --scenes 40 --seed 100 --split train --out train-data"
AFF_DATA = "generators run affordance --scenes 60 --seed 7 --suction-trials 100 --grasp-trials 100 --out aff"
PROD_DATA = "generators run products --seed 7 --observed 40 --out products"

RECOGNITION = ("recog-nn", "recog-siamese", "recog-two-stream", "recog-two-stream-ge", "recog-n-net", "recog-k-net",
               "recog-two-stage")
# NAME: (data command, train command, [(task, method, dataset, keys)]): dataset "minibench" = the default
TRAINING = {
    **{f"fcn-seg-{v.replace('+', '-')}": (SEG_DATA, f"shelftote train fcn-seg --data train-data --variant {v}", [
        ("segmentation", f"fcn-seg-{v.replace('+', '-')}", "minibench", [("table", "all", "f_score")])])
       for v in ("color", "color+depth", "depth", "color+hha", "hha")},
    **{f"fcn-seg-{v.replace('+', '-')}-pretrained": (
        SEG_DATA, f"shelftote train fcn-seg --data train-data --variant {v} --trunk efficientnet-lite0",
        [("segmentation", f"fcn-seg-{v.replace('+', '-')}-pretrained", "minibench", [("table", "all", "f_score")])])
       for v in ("color", "color+depth")},
    "suction-fcn": (AFF_DATA, "shelftote train suction-fcn --data aff/suction --epochs 30",
                    [("suction", "suction-fcn", "aff/suction", ["top1", "top1pct", "top5pct", "top10pct"])]),
    "grasp-fcn": (AFF_DATA, "shelftote train grasp-fcn --data aff/parallel-jaw --epochs 15",
                  [("grasp", "grasp-fcn", "aff/parallel-jaw", ["top1", "top1pct", "top5pct", "top10pct"])]),
    "suction-fcn-pretrained": (AFF_DATA, "shelftote train suction-fcn --data aff/suction --epochs 30 --trunk "
                                         "efficientnet-lite0",
                               [("suction", "suction-fcn-pretrained", "aff/suction",
                                 ["top1", "top1pct", "top5pct", "top10pct"])]),
    "grasp-fcn-pretrained": (AFF_DATA, "shelftote train grasp-fcn --data aff/parallel-jaw --epochs 15 --trunk "
                                       "efficientnet-lite0",
                             [("grasp", "grasp-fcn-pretrained", "aff/parallel-jaw",
                               ["top1", "top1pct", "top5pct", "top10pct"])]),
    "grasp-fcn-per-angle": (AFF_DATA, "shelftote train grasp-fcn --data aff/parallel-jaw --epochs 15 --per-angle",
                            [("grasp", "grasp-fcn-per-angle", "aff/parallel-jaw",
                              ["top1", "top1pct", "top5pct", "top10pct"])]),
    "recognition": (PROD_DATA, "shelftote train recognition --data products --epochs 30 --width 16",
                    [("recognition", m, "products", ["kvn", "known", "novel", "mixed"])
                     for m in RECOGNITION]),
    "recognition-pretrained": (PROD_DATA, "shelftote train recognition --data products --epochs 30 --trunk "
                                          "efficientnet-lite0",
                               [("recognition", f"{m}-pretrained", "products", ["kvn", "known", "novel", "mixed"])
                                for m in RECOGNITION]),
}
# the pose pipeline runs on fcn-seg-color's segmentation: scored with it, recorded in its manifest
DOWNSTREAM = {"fcn-seg-color": [("pose", "pose-icp", "minibench", [("table", "all", "rot_acc"),
                                                                   ("table", "all", "trans_acc")])]}


def _policies() -> dict:
    """The shipped policies of the two trial-and-error benchmarks (their `ships` in baselines/vpg.py and
    baselines/tossing.py): {name: (the table run's results.json relative to --scores-from, the command that made
    it, the keys recorded)}."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from baselines import tossing, vpg

    out = {m: (f"pg-tables/{m}-challenging/results.json",
               f"shelftote eval --task push-grasp --cases challenging --method {m}",
               ["completion", "grasp_success", "action_efficiency"])
           for m, cls in vpg.POLICIES.items() if cls.ships}
    for m, cls in tossing.POLICIES.items():
        if not cls.ships:
            continue
        if cls.config.drag:  # trained with air drag: scored with it
            out[m] = (f"throw-tables/{m}-drag/results.json",
                      f"shelftote eval --task throw --objects balls,seen --drag --method {m}",
                      ["grasp_success_seen", "throw_success_seen"])
        else:
            out[m] = (f"throw-tables/{m}-train/results.json",
                      f"shelftote eval --task throw --objects seen --method {m}",
                      ["grasp_success_seen", "throw_success_seen"])
    return out


POLICIES = _policies()


def _pick(result: dict, key):
    v = result
    for k in (key if isinstance(key, tuple) else (key,)):
        v = v[k]
    return None if v is None else round(float(v), 1)


def score(name: str, models: Path, work: Path) -> dict:
    """{method: {key: value}} of NAME's model in `models` (SHELFTOTE_MODELS), scored as SCORING says."""
    env = {"SHELFTOTE_MODELS": str(models), "SHELFTOTE_NO_REFERENCE_MODELS": "1"}
    out = {}
    for task, method, dataset, keys in _scoring(name):
        dest = work / "scores" / name / method
        cmd = f"shelftote eval --task {task} --method {method} --out {dest}"
        if task == "pose":
            cmd += " --no-bop"
        if dataset != "minibench":
            cmd += f" --dataset {dataset}"
        shutil.rmtree(dest, ignore_errors=True)
        run_command(cmd, work, env)
        res = json.loads((dest / "results.json").read_text())
        vals = _values(res["result"], keys)
        out[method] = {"command": cmd.replace(f" --out {dest}", ""), **vals}
        if dataset == "minibench":  # generated on this machine: the scores hold on its bytes (shelftote/machine.py)
            out[method]["mini_benchmarks"] = dict([_on_this_machine(vals, res["config"])])
    return out


def _scoring(name: str) -> list:
    """[(task, method, dataset, keys)] NAME is scored by: its own task, then the methods built on it."""
    return TRAINING[name][2] + DOWNSTREAM.get(name, [])


def _values(result: dict, keys) -> dict:
    """{key: value} of a results.json's result, each key a name or a path of names (named by its last)."""
    return {k[-1] if isinstance(k, tuple) else k: _pick(result, k) for k in keys}


def _on_this_machine(vals: dict, config: dict) -> tuple[str, dict]:
    """(the mini benchmark's content sha256 prefix, the manifest's entry for it: the scores and the machine)."""
    from shelftote import machine

    return config["dataset_content_sha256"][:12], {**vals, "machine": machine.summary(config.get("machine"))}


def rescore(only: list[str] | None = None) -> None:
    """Score the shipped models that are scored on the mini benchmark on the one this machine generates, and
    record those scores in their manifests under its content sha256 (the weights are not touched)."""
    import tempfile

    names = [n for n in (only or TRAINING) if any(d == "minibench" for _, _, d, _ in _scoring(n))]
    for name in names:
        path = SHIPPED / name / "manifest.json"
        if not path.is_file():
            print(f"{name}: not shipped; skipped", file=sys.stderr)
            continue
        man = json.loads(path.read_text())
        with tempfile.TemporaryDirectory() as tmp:
            env = {"SHELFTOTE_MODELS": str(Path(tmp) / "none"), "SHELFTOTE_NO_REFERENCE_MODELS": None}
            for task, method, dataset, keys in _scoring(name):
                if dataset != "minibench":
                    continue
                dest = Path(tmp) / method
                entry = man["reference"]["scores"][method]
                run_command(f"{entry['command']} --out {dest}", Path(tmp), env)
                res = json.loads((dest / "results.json").read_text())
                if res["config"].get("weights_sha256") and man["reference"]["model_sha256"] not in \
                        res["config"]["weights_sha256"].values():
                    raise SystemExit(f"{name}: {entry['command']} did not run the shipped weights")
                vals = _values(res["result"], keys)
                h, on = _on_this_machine(vals, res["config"])
                entry.setdefault("mini_benchmarks", {})[h] = on
                print(f"{name}: {method} on mini benchmark {h}: {vals}", file=sys.stderr)
        path.write_text(json.dumps(man, indent=1) + "\n")


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def stage(name: str, src: Path, staged: Path) -> Path:
    """NAME's model from `src` with its floating-point weights stored as float16 (half the size; loaded back as
    float32 by `load_checkpoint`), and its manifest, in `staged/NAME`: what is scored is what ships."""
    import torch

    from baselines.training import cast_floats

    dest = staged / name
    dest.mkdir(parents=True, exist_ok=True)
    ck = torch.load(src / name / "model.pt", map_location="cpu", weights_only=True)
    ck["state"] = cast_floats(ck["state"], torch.float16)
    torch.save(ck, dest / "model.pt")
    shutil.copyfile(src / name / "manifest.json", dest / "manifest.json")
    return dest


def ship(models: Path, work: Path, scores_from: Path | None, only: list[str] | None = None) -> dict:
    from baselines import tossing, vpg
    from baselines.trial_and_error import write_curve_log

    shipped = {}
    for name in only or [*TRAINING, *POLICIES]:
        src = models / name
        if not (src / "model.pt").is_file():
            print(f"{name}: no candidate in {models}; skipped", file=sys.stderr)
            continue
        man = json.loads((src / "manifest.json").read_text())
        if name in TRAINING:
            data_cmd, train_cmd, _ = TRAINING[name]
            src = stage(name, models, work / "staged")
            ref = {"data_command": data_cmd, "train_command": train_cmd, "stored": "float16",
                   **({"data_configs": {k: v for k, v in CONFIGS.items() if k in data_cmd}}
                      if any(k in data_cmd for k in CONFIGS) else {}),
                   "scores": score(name, work / "staged", work)}
        else:
            res_path, eval_cmd, keys = POLICIES[name]
            if scores_from is None or not (scores_from / res_path).is_file():
                print(f"{name}: no table results ({res_path}) under --scores-from; skipped", file=sys.stderr)
                continue
            r = json.loads((scores_from / res_path).read_text())["result"]
            kind = "push-grasp" if res_path.startswith("pg-") else "throw"
            # the command as the table run made the scores: its runs per case, or its test steps per set
            if kind == "push-grasp" and r.get("runs_per_case"):
                eval_cmd += f" --runs {r['runs_per_case']}"
            elif kind == "throw":
                n = sorted({v["steps"] for v in r.get("per_set", {}).values()})
                eval_cmd += f" --steps {n[0]}" if len(n) == 1 else ""
            cfg = man.get("config", {})
            flags = (" --explore-throws" if cfg.get("explore_throws") else "") + \
                "".join(f" --{k.replace('_', '-')} {cfg[k]}" for k, default in (("follow_through", "straight"),
                                                                              ("landing", "crossing"))
                        if cfg.get(k, default) != default)
            ref = {"train_command": f"shelftote train {kind} --method {name} --steps {man.get('steps')}{flags}",
                   "scores": {name: {"command": eval_cmd, **{k: _pick(r, k) for k in keys}}}}
        dest = SHIPPED / name
        dest.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src / "model.pt", dest / "model.pt")
        if name in POLICIES:  # the log's outcome columns, so that the learning curves redraw from a clone
            (dest / "training.csv.gz").unlink(missing_ok=True)
            if (src / "training.csv").is_file():
                family = vpg if kind == "push-grasp" else tossing
                write_curve_log(src / "training.csv", dest / "training.csv.gz", family.CURVE_COLUMNS)
        man["reference"] = {**ref, "model_sha256": _sha256(dest / "model.pt")}
        man.pop("data", None)  # a path on the machine that trained it; data_sha256 and the command identify it
        (dest / "manifest.json").write_text(json.dumps(man, indent=1) + "\n")
        shipped[name] = man
        print(f"{name}: {json.dumps(ref['scores'])}", file=sys.stderr)
    return shipped


def check(name: str, work: Path, to_readme: bool = False) -> int:
    """Regenerate NAME's data, retrain it with the recorded command into `work`, score it, compare."""
    man = json.loads((SHIPPED / name / "manifest.json").read_text())
    ref = man["reference"]
    work.mkdir(parents=True, exist_ok=True)
    for fname, text in ref.get("data_configs", {}).items():
        (work / fname).write_text(text)
    env = {"SHELFTOTE_NO_REFERENCE_MODELS": "1"}
    marker = ref["data_command"].split("--out ")[-1].split()[0]
    if not (work / marker).exists():
        run_command(ref["data_command"], work, env)
    models = work / "models"
    run_command(f"{ref['train_command']} --out {models / name}", work, env)
    stage(name, models, work / "staged")
    new = score(name, work / "staged", work)
    worst, lines = 0.0, []
    for method, vals in ref["scores"].items():
        for k, v in vals.items():
            if k in ("command", "mini_benchmarks") or v is None or new[method].get(k) is None:
                continue
            d = abs(new[method][k] - v)
            worst = max(worst, d)
            lines.append(f"{method} {k}: shipped {v}, retrained {new[method][k]} ({d:+.1f})")
    same = _sha256(work / "staged" / name / "model.pt") == ref["model_sha256"]
    summary = (f"{name}: largest difference {worst:.1f} points (tolerance {TOLERANCE}); weights "
               f"{'identical to' if same else 'different from'} the shipped ones")
    print("\n".join(lines + [summary]))
    if to_readme:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update("reference-check", f"Retrained from its manifest on this machine (`python "
                      f"benchmarks/reference_models.py check {name} --work DIR --readme`: data regenerated, model "
                      f"retrained and scored again): " + "; ".join(lines) + f". Weights "
                      f"{'identical to' if same else 'different from'} the shipped ones.")
    return 0 if worst <= TOLERANCE else 1


def readme_block() -> str:
    """The README's table of every model in the package, each with the megabytes of all it ships."""
    rows, total = [], 0
    order = [*TRAINING, *POLICIES]
    for folder in sorted((p for p in SHIPPED.iterdir() if (p / "manifest.json").is_file()),
                         key=lambda p: order.index(p.name) if p.name in order else len(order)):
        name, man = folder.name, json.loads((folder / "manifest.json").read_text())
        size = sum(f.stat().st_size for f in folder.iterdir() if f.is_file())  # all it ships: weights, manifest, log
        total += size
        ref = man["reference"]
        trained = (f"{man['config'].get('epochs')} epochs" if "epochs" in man.get("config", {})
                   else f"{man.get('steps')} steps")
        if name in POLICIES:  # the environment version it was trained and scored in
            trained += f" (environment version {env_version(man)})"

        scores = "; ".join(f"{m}: " + ", ".join(f"{k} {v}" for k, v in vals.items()
                                                if k not in ("command", "mini_benchmarks"))
                           for m, vals in ref["scores"].items())
        rows.append(f"| {name} | {size / 1e6:.1f} | {trained} | {man.get('wall_s', 0) / 60:.1f} | {scores} |")
    head = ("**Reference models** shipped with the package (`baselines/reference_models/`, "
            f"{total / 1e6:.1f} MB; a method uses them where the user has trained none; written by "
            "`python benchmarks/reference_models.py ship`). Each was trained here on generated data by the commands "
            "in its manifest; scores as the manifest's `shelftote eval` command gives them (segmentation and pose: "
            "the embedded mini benchmark; affordances and recognition: the test split of the generated set; "
            "pushing and throwing: the table runs above).\n\n"
            "| model | MB | trained | min | scores |\n|---|---|---|---|---|\n")
    return head + "\n".join(rows) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("ship")
    s.add_argument("--from", dest="models", required=True, type=Path)
    s.add_argument("--work", required=True, type=Path, help="the folder the data commands ran in")
    s.add_argument("--scores-from", type=Path, help="folder of the push-grasp and throw table runs")
    s.add_argument("--readme", action="store_true")
    s.add_argument("--only", help="comma separated names to (re)ship; the others stay as they are")
    r = sub.add_parser("rescore", help="score the shipped segmentation models on this machine's mini benchmark and "
                                       "record the scores in their manifests under its content sha256")
    r.add_argument("--only", help="comma separated names")
    c = sub.add_parser("check")
    c.add_argument("name", choices=sorted(TRAINING))
    c.add_argument("--work", required=True, type=Path)
    c.add_argument("--readme", action="store_true")
    a = ap.parse_args()
    if a.cmd == "check":
        raise SystemExit(check(a.name, a.work, a.readme))
    if a.cmd == "rescore":
        rescore(a.only.split(",") if a.only else None)
        return
    ship(a.models, a.work, a.scores_from, a.only.split(",") if a.only else None)
    if a.readme:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update("reference-models", readme_block())


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
