"""The pushing-for-grasping task (thesis Chapter 4, Tables 4.1-4.3): a method acts in `PushGrasp-v0`
(generators/envs/push_grasp.py) on a set of cases, run after run; every executed action is logged
(`actions.csv`, shelftote.vpg) and scored as the original evaluator (eval/push_grasp.py).

Case sets (`--cases`):
- `challenging`: the 11 hand-made arrangements of the original (`test-10-obj-00` ... `-10`, 3 to 6 blocks), read
  from the vpg2018 data (`--dataset`, else $SHELFTOTE_VPG_DATA, else `shelftote download vpg2018`); 10 runs each by
  default;
- `random-30`, `random-10`: random drops of 30 / 10 blocks, one scene per run (30 runs by default).

A run ends when the environment ends it (the workspace clear, or 10 actions in a row without a change) or after
`--max-actions` actions (default 5 per object, at least 50; the original had no such cap). Beside the rates, the
result says how each run ended (`ended`) and, for the runs made in the environment, how many of the blocks a
run left lay not wholly inside the workspace at its end (`per_run[].objects_outside`, summed in
`objects_outside_at_end`: pushed out of it, they can only show as a sliver at the heightmap's edge; a given
log does not have them). `test_lr`: the learning rate a reference policy keeps learning at during the runs.

The method protocol (`task = "push-grasp"`): `reset(case)` before each run (`case`: {"name", "n_objects", "run",
"seed"}), `act(obs)` -> (primitive 0 push | 1 grasp, rotation 0-15, y, x) on the heightmap `obs` ({"color":
224x224x3 uint8, "depth": 224x224 float32 heights in m}), `observe(transition)` after each action (`transition`:
{"obs", "action", "reward", "next_obs", "done", "grasp_success", "changed"}), so that a method can keep learning
at test time."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shelftote import argtypes, vpg
from shelftote.errors import InputError
from shelftote.params import EvalParams, option

from . import push_grasp as metrics
from . import reference as ref
from .methods import call

CASE_SETS = ("challenging", "random-30", "random-10")
DEFAULT_RUNS = {"challenging": 10, "random-30": 30, "random-10": 30}
THESIS_TABLES = {"random-30": ("Table 4.1-shaped: 30 random objects, simulation", ref.TABLE_4_1),
                 "challenging": ("Table 4.2-shaped: the 11 challenging arrangements, simulation", ref.TABLE_4_2),
                 "random-10": ("10 random objects, simulation (no thesis table: Table 4.1 is with 30)", {})}


def case_name(k: int) -> str:
    return f"test-10-obj-{k:02d}"


def case_objects(cases: str) -> dict[str, int]:
    """Objects per case name of a case set."""
    if cases == "challenging":
        return {case_name(k): n for k, n in enumerate(vpg.CASE_OBJECTS)}
    if cases in CASE_SETS:
        return {cases: int(cases.split("-")[1])}
    raise InputError(None, f"--cases must be one of {', '.join(CASE_SETS)}, got {cases!r}")


def vpg_data(folder: Path) -> Path:
    """The folder holding blocks/ and test-cases/: `folder`, or the `raw/` inside a `shelftote download vpg2018`
    destination."""
    for d in (folder, folder / "raw"):
        if (d / "blocks").is_dir() and (d / "test-cases").is_dir():
            return d
    raise InputError(folder, "holds no vpg2018 data (blocks/ and test-cases/, here or in raw/): run `shelftote "
                             "download vpg2018` and pass its folder")


def case_list(cases: str, data: Path | None) -> list[dict]:
    if cases == "challenging":
        out = []
        for k, n in enumerate(vpg.CASE_OBJECTS):
            f = data / "test-cases" / f"{case_name(k)}.txt"
            objs = vpg.read_test_case(f)
            if len(objs) != n:
                raise InputError(f, f"holds {len(objs)} objects in the workspace, the original case {n}")
            out.append({"name": case_name(k), "n_objects": n, "file": str(f)})
        return out
    n = case_objects(cases)[cases]
    return [{"name": cases, "n_objects": n, "file": None}]


def run_seed(seed: int, case_index: int, run: int) -> int:
    return int(np.random.SeedSequence([seed, case_index, run]).generate_state(1)[0])


def _check_action(action, name: str, where: str) -> tuple[int, int, int, int]:
    try:
        a = tuple(int(v) for v in action)
        ok = len(a) == 4 and a[0] in (0, 1) and 0 <= a[1] < 16 and 0 <= a[2] < vpg.HEIGHTMAP_SIZE \
            and 0 <= a[3] < vpg.HEIGHTMAP_SIZE
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(None, f"method {name!r}, {where}: act must return (primitive 0 push | 1 grasp, rotation "
                               f"0-15, y 0-223, x 0-223), got {action!r}")
    return a


def action_cap(max_actions: int | None, n_objects: int) -> int:
    """The most actions a run may take: `max_actions`, by default 5 per object and at least 50."""
    return max_actions or max(50, 5 * n_objects)


def run_method(method, cases: list[dict], runs: int, seed: int, max_actions: int | None, env, pictures: dict | None,
               log=None, journal: Path | None = None, outside: dict | None = None) -> list[vpg.ActionRow]:
    """Every run of every case; returns the action log. `pictures` gets each case's first heightmap (run 0);
    `outside` gets, per (case name, run), how many of the objects left at the run's end lay not wholly inside
    the workspace (the environment's `objects_outside`). With `journal` (a folder), each finished run's actions
    are written there as it ends and runs found there are not run again: an interrupted evaluation resumes where
    it stopped, with the same result (each run starts from its own seed and, for the reference policies, from
    the trained weights)."""
    from shelftote.progress import track

    per_job: dict[tuple[int, int], list[vpg.ActionRow]] = {}
    ends: dict[tuple[int, int], int | None] = {}
    jobs = [(ci, c, r) for ci, c in enumerate(cases) for r in range(runs)]
    if journal is not None:
        for ci, case, run in jobs:
            f = journal / f"{ci:03d}-{run:04d}.csv"
            done = _journal_run(f)
            if done is not None:
                per_job[(ci, run)], ends[(ci, run)] = done
                if pictures is not None and run == 0:  # the first heightmap of a case whose run 0 is done
                    obs, _ = env.reset(seed=run_seed(seed, ci, 0), options=_reset_options(case))
                    pictures[case["name"]] = {"color": obs["color"].copy(), "depth": obs["depth"].copy()}
    todo = [j for j in jobs if (j[0], j[2]) not in per_job]
    for ci, case, run in track(todo, total=len(todo), description=f"push-grasp {method.name}", unit="runs"):
        rows: list[vpg.ActionRow] = []
        per_job[(ci, run)] = rows
        s = run_seed(seed, ci, run)
        obs, info = env.reset(seed=s, options=_reset_options(case))
        if pictures is not None and run == 0:
            pictures[case["name"]] = {"color": obs["color"].copy(), "depth": obs["depth"].copy()}
        where = f"case {case['name']} run {run}"
        call(method, "reset", where, {"name": case["name"], "n_objects": case["n_objects"], "run": run, "seed": s})
        cap = action_cap(max_actions, case["n_objects"])
        for step in range(cap):
            a = _check_action(call(method, "act", f"{where} step {step}", obs), method.name, f"{where} step {step}")
            next_obs, reward, done, _, info = env.step(a)
            rows.append(vpg.ActionRow(case["name"], run, step, vpg.PRIMITIVES[a[0]], a[1], a[2], a[3],
                                      bool(info["grasp_success"]), bool(info["changed"])))
            call(method, "observe", f"{where} step {step}",
                  {"obs": obs, "action": a, "reward": float(reward), "next_obs": next_obs, "done": bool(done),
                   "grasp_success": bool(info["grasp_success"]), "changed": bool(info["changed"])})
            obs = next_obs
            if done:
                break
        ends[(ci, run)] = info.get("objects_outside")
        if journal is not None:
            _journal_write(journal / f"{ci:03d}-{run:04d}.csv", rows, ends[(ci, run)])
        if log:
            log(f"{where}: {sum(r.grasp_success for r in rows)} of {case['n_objects']} grasped in {step + 1} actions")
    if outside is not None:
        outside.update({(c["name"], run): ends[(ci, run)] for ci, c, run in jobs})
    return [r for ci, _, run in jobs for r in per_job[(ci, run)]]


def _journal_write(f: Path, rows: list[vpg.ActionRow], outside: int | None) -> None:
    """A finished run's actions, then its seal (`.sha256`: the CSV's hash and row count, and the objects left
    outside the workspace at its end), each written whole."""
    import json

    from shelftote.atomic import atomic_file
    from shelftote.hashing import file_sha256

    vpg.write_actions_csv(f, rows)
    with atomic_file(f.with_suffix(".sha256")) as out:
        json.dump({"sha256": file_sha256(f), "rows": len(rows), "objects_outside": outside}, out)


def _journal_run(f: Path) -> tuple[list[vpg.ActionRow], int | None] | None:
    """A run the journal holds whole (its CSV matches its seal): its actions and the objects it left outside
    the workspace; else None (it is run again)."""
    import json

    from shelftote.hashing import file_sha256

    seal = f.with_suffix(".sha256")
    if not (f.is_file() and seal.is_file()):
        return None
    try:
        want = json.loads(seal.read_text())
        if not isinstance(want, dict) or file_sha256(f) != want.get("sha256"):
            return None
        rows = vpg.read_actions_csv(f)
    except (OSError, ValueError, InputError):
        return None
    return (rows, want.get("objects_outside")) if len(rows) == want.get("rows") else None


def _reset_options(case: dict) -> dict:
    return {"case": case["file"]} if case["file"] else {"n_objects": case["n_objects"]}


def open_journal(out: Path, key: dict) -> Path:
    """OUT/runs.partial: the finished runs of an evaluation under way, kept while `key` (method, its weights,
    cases, seed, cap, environment) is the same; emptied when it is not."""
    import json
    import shutil

    from shelftote.atomic import atomic_file

    d = out / "runs.partial"
    cfg = d / "key.json"
    try:
        same = cfg.is_file() and json.loads(cfg.read_text() or "null") == key
    except (OSError, ValueError):  # unreadable or not JSON: not this evaluation's
        same = False
    if d.is_dir() and not same:
        shutil.rmtree(d)
    d.mkdir(parents=True, exist_ok=True)
    if not cfg.is_file():
        with atomic_file(cfg) as f:
            f.write(json.dumps(key, sort_keys=True))
    return d


def check_log(path, rows: list[vpg.ActionRow], objects: dict[str, int]) -> None:
    """Case names known to the case set; steps of each run 0, 1, 2, ... in order."""
    expected: dict[tuple[str, int], int] = {}
    for r in rows:
        if r.case not in objects:
            raise InputError(path, f"case {r.case!r} is not in the case set ({', '.join(list(objects)[:3])} ...)",
                             row=r.line or None)
        k = (r.case, r.run)
        if r.step != expected.get(k, 0):
            raise InputError(path, f"case {r.case} run {r.run}: step {r.step} where step {expected.get(k, 0)} was "
                                   "expected (each run's steps 0, 1, 2, ... in order)", row=r.line or None)
        expected[k] = r.step + 1


def repeated_runs(rows: list[vpg.ActionRow]) -> bool | None:
    """Whether every case's runs executed exactly the same actions with the same outcomes (a deterministic
    policy in the deterministic simulator: more runs of a case then add nothing); None with one run a case."""
    by_run: dict[tuple[str, int], list] = {}
    for r in rows:
        by_run.setdefault((r.case, r.run), []).append((r.primitive, r.rotation, r.y, r.x, r.grasp_success, r.changed))
    per_case: dict[str, list] = {}
    for (case, _), acts in by_run.items():
        per_case.setdefault(case, []).append(acts)
    if all(len(v) < 2 for v in per_case.values()):
        return None
    return all(all(a == v[0] for a in v) for v in per_case.values())


def score_log(rows: list[vpg.ActionRow], objects: dict[str, int]) -> dict:
    """An action log scored: its runs matched (`metrics.run_stats`), then `accumulate_log`."""
    return accumulate_log(rows, metrics.run_stats(rows, objects))


def accumulate_log(rows: list[vpg.ActionRow], stats: list) -> dict:
    """The runs' rates pooled and per case (and their means over the cases, as the thesis reports them), the
    repeated runs, and each run's counts."""
    return {**metrics.summarize(stats), "per_case": metrics.per_case(stats), "case_means": metrics.case_means(stats),
            "repeated_runs": repeated_runs(rows),
            "per_run": [{"case": s.case, "run": s.run, "objects": s.objects, "actions": s.actions, "grasps": s.grasps,
                         "successes": s.successes, "completed": s.completed, "ended": s.ended} for s in stats]}


def _png_b64(img: np.ndarray) -> str:
    import cv2

    ok, buf = cv2.imencode(".png", img)
    return base64.b64encode(buf.tobytes()).decode()


def heightmap_picture(color: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """The color heightmap beside the heights (viridis, 0-10 cm), BGR for cv2."""
    import cv2

    d = (np.clip(depth / 0.1, 0, 1) * 255).astype(np.uint8)
    return np.concatenate([color[:, :, ::-1], cv2.applyColorMap(d, cv2.COLORMAP_VIRIDIS)], 1)


@dataclass
class PushGraspParams(EvalParams):
    cases: str = option("challenging", "which cases: the 11 hand-made arrangements, or random scenes of 30 or 10 "
                                       "blocks", choices=CASE_SETS)
    runs: int | None = option(None, "runs per case (default: 10 for challenging, 30 for random-N)",
                              parse=argtypes.count)
    max_actions: int | None = option(None, "cap on a run's actions (default: 5 per object, at least 50)",
                                     parse=argtypes.count)
    seed: int = option(0, "seed of the runs (the scenes' drops and the policy's randomness)", parse=argtypes.seed)


@dataclass
class PushGraspScoreParams:
    actions: str = option(None, "actions.csv (shelftote eval --task push-grasp --out)", required=True)
    cases: str = option("challenging", "the cases the log is of", choices=CASE_SETS)


class PushGraspTask:
    name = "push-grasp"
    title = THESIS_TABLES["challenging"][0] + ", mean %"
    dataset_help = "the vpg2018 data (blocks/, test-cases/)"
    Params = PushGraspParams
    ScoreParams = PushGraspScoreParams

    def default_dataset(self, params) -> Path:
        d = vpg.data_dir()
        if not (d / "test-cases").is_dir() or not (d / "blocks").is_dir():
            raise InputError(d, "no vpg2018 data here: run `shelftote download vpg2018` (or set SHELFTOTE_VPG_DATA, "
                                "or pass --dataset)")
        return d

    def _set_title(self, cases: str) -> None:
        self.title = THESIS_TABLES[cases][0] + ", mean %"

    def run(self, params, method, out) -> tuple[list, dict]:
        """(the action log, what the result records of how it was made): the method's runs of every case in the
        environment (actions.csv and the first heightmaps under `out`), or the given log, checked."""
        from shelftote import environments

        cases = params.cases
        self._set_title(cases)
        objects = case_objects(cases)
        if method is None:
            rows = vpg.read_actions_csv(params.predictions)
            check_log(params.predictions, rows, objects)
            return rows, {}
        for attr in ("reset", "act", "observe"):
            if not callable(getattr(method, attr, None)):
                raise InputError(None, f"method {method.name!r} has no {attr}(); a push-grasp method has reset(case), "
                                       "act(obs) and observe(transition)")
        data = vpg_data(Path(params.dataset))
        runs = params.runs or DEFAULT_RUNS[cases]
        if runs < 1:
            raise InputError(None, f"--runs must be at least 1, got {runs}")
        case_files = case_list(cases, data)  # read first: a bad case file stops before anything is written
        env = environments.make("PushGrasp-v0", blocks_dir=data / "blocks")
        pictures: dict = {}
        journal = None
        if out:
            from shelftote import protocol

            journal = open_journal(out, {"method": method.name, "weights": protocol.optional(method, "fingerprint")(),
                                         "cases": cases, "seed": params.seed, "max_actions": params.max_actions,
                                         "environment": env.environment()})
        outside: dict = {}
        try:
            rows = run_method(method, case_files, runs, params.seed, params.max_actions, env, pictures,
                              journal=journal, outside=outside)
        except BaseException:
            if journal is not None and not any(journal.glob("*.csv")):  # nothing finished to resume from
                import shutil

                shutil.rmtree(journal, ignore_errors=True)
            raise
        env.close()
        self._pictures = {k: heightmap_picture(v["color"], v["depth"]) for k, v in pictures.items()}
        if out:
            vpg.write_actions_csv(out / "actions.csv", rows)
            import shutil

            shutil.rmtree(journal)
            import cv2

            (out / "first-heightmaps").mkdir(exist_ok=True)
            for k, img in self._pictures.items():
                cv2.imwrite(str(out / "first-heightmaps" / f"{k}.png"), img)
        return rows, {"runs_per_case": runs, "seed": params.seed, "max_actions": params.max_actions,
                      "environment": env.environment(), "change_threshold_px": env.cfg.change_px,
                      "test_lr": getattr(method, "test_lr", None), "objects_outside": outside}

    def match(self, params, run) -> tuple[list, dict, list]:
        """Each test run's counts (objects, actions, grasps, successes, completed) from the log."""
        rows, info = run
        objects = case_objects(params.cases)
        if "environment" not in info:  # a given log: how its runs were stopped is not known beyond the defaults
            return rows, info, metrics.run_stats(rows, objects)
        caps = {c: action_cap(params.max_actions, n) for c, n in objects.items()}
        return rows, info, metrics.run_stats(rows, objects, info["environment"]["max_no_change"], caps)

    def accumulate(self, params, matched) -> tuple[dict, dict]:
        rows, info, stats = matched
        info = dict(info)
        outside = info.pop("objects_outside", None)  # {(case, run): n} of the runs made here; a given log has none
        acc = accumulate_log(rows, stats)
        if outside:
            for r in acc["per_run"]:
                r["objects_outside"] = outside.get((r["case"], r["run"]))
            acc["objects_outside_at_end"] = sum(r["objects_outside"] or 0 for r in acc["per_run"])
        return info, acc

    def summarize(self, params, accumulated) -> dict:
        info, acc = accumulated
        return {"task": self.name, "cases": params.cases, **info, **acc}

    def score(self, params) -> dict:
        objects = case_objects(params.cases)
        rows = vpg.read_actions_csv(params.actions)
        check_log(params.actions, rows, objects)
        return {"cases": params.cases, **score_log(rows, objects)}

    def table(self, result: dict, label: str):
        cols = ref.PUSH_GRASP_COLUMNS
        rows = [(label, [result.get(c) for c in cols])]
        means = result.get("case_means")
        if means and means.get("cases", 0) > 1:  # the thesis's way: each case's rates, averaged over the cases
            rows.append((f"{label} (mean over cases)", [means.get(c) for c in cols]))
        rows += [(f"thesis: {k}", v) for k, v in THESIS_TABLES[result.get("cases", "challenging")][1].items()]
        return [ref.PUSH_GRASP_TITLES[c] for c in cols], rows

    def plots(self, result: dict, label: str):
        from .report import figure_png, nz, plt

        per = result.get("per_case", {})
        if len(per) < 2:
            return []
        fig, ax = plt().subplots(figsize=(7, 3.2))
        names = list(per)
        ax.bar(range(len(names)), [nz(per[n]["completion"]) for n in names], 0.6, color="#4e79a7")
        ax.set_xticks(range(len(names)), [n.replace("test-10-obj-", "") for n in names])
        ax.set_ylim(0, 100)
        ax.set_xlabel("case")
        ax.set_ylabel("completion %")
        return [("Completion per case", figure_png(fig))]

    def html_extra(self, result: dict) -> str:
        from .report import fmt

        parts = []
        ended = result.get("ended")
        if ended:
            parts.append("<h2>How the runs ended</h2><p>" + html.escape(", ".join(
                f"{k} {v}" for k, v in ended.items())) + f" (of {result.get('runs')} runs; no change: more than "
                f"{result.get('environment', {}).get('max_no_change', vpg.MAX_NO_CHANGE)} pushes and grasps "
                "without change since their last change, the environment's stop)</p>")
        if result.get("objects_outside_at_end") is not None:
            left = metrics.unpicked(result.get("per_run", []))
            parts.append(f"<p>Of the {left} blocks the runs left unpicked, {result['objects_outside_at_end']} lay "
                         "outside the workspace (wholly or in part) at their run's end.</p>")
        per = result.get("per_case", {})
        if per:
            body = "".join(f"<tr><th>{html.escape(n)}</th><td>{v['runs']}</td><td>{fmt(v['completion'])}</td>"
                           f"<td>{fmt(v['grasp_success'])}</td><td>{fmt(v['action_efficiency'])}</td></tr>"
                           for n, v in per.items())
            parts.append("<h2>Per case</h2><table><tr><th>case</th><th>runs</th><th>completion</th><th>grasp "
                         f"success</th><th>action efficiency</th></tr>{body}</table>")
        if result.get("cases") == "challenging":
            cols = ref.PUSH_GRASP_COLUMNS
            ours = "".join(f"<td>{fmt(result.get(c))}</td>" for c in cols)
            th = "".join(f'<tr class="thesis"><th>thesis (real robot, 7 cases): {html.escape(k)}</th>'
                         + "".join(f"<td>{fmt(x)}</td>" for x in v) + "</tr>" for k, v in ref.TABLE_4_3.items())
            parts.append("<h2>Table 4.3-shaped: challenging arrangements, the thesis's real robot beside our "
                         "simulation</h2><table><tr><th></th>" + "".join(f"<th>{ref.PUSH_GRASP_TITLES[c]}</th>"
                                                                          for c in cols)
                         + f'</tr><tr class="ours"><th>ours (simulation, 11 cases)</th>{ours}</tr>{th}</table>')
        pics = getattr(self, "_pictures", {})
        if pics:
            figs = "".join(f'<figure><img src="data:image/png;base64,{_png_b64(img)}" alt="{html.escape(k)}">'
                           f"<figcaption>{html.escape(k)}</figcaption></figure>" for k, img in pics.items())
            parts.append(f"<h2>First heightmap of each case (color, heights 0-10 cm)</h2>{figs}")
        return "".join(parts)

