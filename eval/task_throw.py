"""The throwing task (thesis Chapter 5, Tables 5.1, 5.2 and 5.5): a method grasps from the bin of `Toss-v0`
(generators/envs/toss.py) and throws at the target box, `--steps` steps per object set (`--objects`: any of
balls, cubes, rods, hammers, seen, unseen, comma separated; all six by default), at the training box
locations or the unseen ones (`--boxes`), with or without air drag (`--drag`), the hand going on straight or
turning through the release (`--follow-through`). Every step is logged
(`throws.csv`, shelftote.tossing) and scored by eval/throw.py.

The method protocol (`task = "throw"`): `reset(info)` before each object set (`info`: {"objects", "boxes",
"seed"}), `act(obs)` -> (rotation 0-15, y, x, release speed in m/s) on the heightmap `obs` ({"color":
140x180x3 uint8, "depth": 140x180 float32 heights in m, "target_box", "target": the target point}),
`observe(transition)` after each step ({"obs", "action", "next_obs", "info"})."""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np

from shelftote import argtypes
from shelftote import tossing as T
from shelftote.errors import InputError
from shelftote.params import EvalParams, option

from . import reference as ref
from . import throw as metrics
from .methods import call

SETS = tuple(T.OBJECT_SETS)
SET_TITLES = {"balls": "balls", "cubes": "cubes", "rods": "rods", "hammers": "hammers", "seen": "seen",
              "unseen": "unseen"}


def parse_sets(text: str) -> list[str]:
    sets = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in sets if s not in SETS]
    if not sets or bad:
        raise InputError(None, f"--objects takes {', '.join(SETS)} (comma separated), got {text!r}")
    return sets


def _check_action(action, name: str, where: str):
    try:
        r, y, x = (int(v) for v in action[:3])
        v = float(action[3])
        ok = len(action) == 4 and 0 <= r < 16 and 0 <= y < T.HEIGHTMAP_SHAPE[0] and 0 <= x < T.HEIGHTMAP_SHAPE[1] \
            and np.isfinite(v) and 0 < v < 20
    except (TypeError, ValueError, IndexError):
        ok = False
    if not ok:
        raise InputError(None, f"method {name!r}, {where}: act must return (rotation 0-15, y 0-139, x 0-179, "
                               f"release speed 0-20 m/s), got {action!r}")
    return (r, y, x, v)


def run_method(method, sets: list[str], boxes: str, steps: int, seed: int, drag: bool,
               follow_through: str = "straight") -> tuple[list, dict]:
    """Every step of every set; returns (throw rows, successful grasp points per object in its frame)."""
    from shelftote import environments
    from shelftote.progress import track

    rows: list[T.ThrowRow] = []
    points: dict[str, list] = {}
    for s in sets:
        env = environments.make("Toss-v0", environments.config("Toss-v0", objects=s, boxes=boxes, drag=drag,
                                                               follow_through=follow_through))
        # from the set's place among all sets, not in this run's list: a set's steps are the same whichever
        # other sets are evaluated beside it
        set_seed = int(np.random.SeedSequence([seed, SETS.index(s)]).generate_state(1)[0])
        obs, _ = env.reset(seed=set_seed)
        call(method, "reset", f"set {s}", {"objects": s, "boxes": boxes, "seed": set_seed})
        for step in track(range(steps), total=steps, description=f"throw {method.name} {s}", unit="steps"):
            where = f"set {s} step {step}"
            a = _check_action(call(method, "act", where, obs), method.name, where)
            next_obs, _, _, _, info = env.step(a)
            rows.append(T.ThrowRow(s, step, info["object"], bool(info["grasp_success"]), int(info["target_box"]),
                                   int(info["landed_box"]),
                                   float("nan") if info["release_speed"] is None else float(info["release_speed"]),
                                   float(info["ballistic_speed"])))
            if info["grasp_success"] and info.get("grasp_point") is not None:
                points.setdefault(info["object"], []).append([round(float(v), 4) for v in info["grasp_point"]])
            call(method, "observe", where, {"obs": obs, "action": a, "next_obs": next_obs, "info": info})
            obs = next_obs
        env.close()
    return rows, points


def check_log(path, rows) -> None:
    expected: dict[str, int] = {}
    for r in rows:
        if r.step != expected.get(r.set, 0):
            raise InputError(path, f"set {r.set}: step {r.step} where step {expected.get(r.set, 0)} was expected "
                                   "(each set's steps 0, 1, 2, ... in order)", row=r.line or None)
        expected[r.set] = r.step + 1


def accumulate_log(rows) -> dict:
    """A throw log scored: grasp and throw success per object set (and their columns by name) and over all sets
    (each row is one step's outcome, matched already)."""
    per = metrics.by_set(rows)
    return {"per_set": per, **{f"{k}_{s}": v[k] for s, v in per.items() for k in ("grasp_success", "throw_success")},
            "overall": metrics.summarize(rows)}


@dataclass
class ThrowParams(EvalParams):
    objects: str = option(",".join(SETS), "object sets, comma separated")
    boxes: str = option("train", "the 12 boxes' locations: those trained on, or the unseen ones (Table 5.5)",
                        choices=tuple(T.BOXES))
    steps: int = option(1000, "steps per object set", parse=argtypes.count)
    drag: bool = option(False, "quadratic air drag on the objects")
    follow_through: str = option("straight", "the hand while the fingers open at the release point: straight on, "
                                             "or turning on with the swing", choices=T.FOLLOW_THROUGH)
    seed: int = option(0, "seed of the bin's drops and the policy's randomness", parse=argtypes.seed)


@dataclass
class ThrowScoreParams:
    throws: str = option(None, "throws.csv (shelftote eval --task throw --out)", required=True)


class ThrowTask:
    name = "throw"
    title = "Table 5.1-shaped: throwing success, simulation, %"
    dataset_help = "none (the throwing benchmark is simulated: Toss-v0)"
    simulated = True
    Params = ThrowParams
    ScoreParams = ThrowScoreParams

    def default_dataset(self, params):
        return "Toss-v0"

    def _title(self, boxes: str, drag: bool, follow_through: str = "straight") -> str:
        if boxes == "unseen":
            t = "Table 5.5-shaped: throwing to unseen box locations, simulation, %"
        else:
            t = self.title.split(",")[0] + ", simulation, %"
        return (t + (" (with air drag)" if drag else "")
                + (" (the hand turning through the release)" if follow_through == "turning" else ""))

    def run(self, params, method, out) -> tuple[list, dict]:
        """(the throw log, what the result records of how it was made): the method's steps in the environment on
        every object set (throws.csv under `out`), or the given log, checked."""
        self.title = self._title(params.boxes, params.drag, params.follow_through)
        if method is None:
            rows = T.read_throws_csv(params.predictions)
            check_log(params.predictions, rows)
            return rows, {"boxes": params.boxes, "drag": params.drag, "follow_through": params.follow_through}
        for attr in ("reset", "act", "observe"):
            if not callable(getattr(method, attr, None)):
                raise InputError(None, f"method {method.name!r} has no {attr}(); a throw method has reset(info), "
                                       "act(obs) and observe(transition)")
        if params.steps < 1:
            raise InputError(None, f"--steps must be at least 1, got {params.steps}")
        sets = parse_sets(params.objects)
        rows, points = run_method(method, sets, params.boxes, params.steps, params.seed, params.drag,
                                  params.follow_through)
        if out:
            T.write_throws_csv(out / "throws.csv", rows)
        from shelftote import environments

        return rows, {"boxes": params.boxes, "drag": params.drag, "follow_through": params.follow_through,
                      "steps_per_set": params.steps, "seed": params.seed,
                      "environment": environments.config("Toss-v0", boxes=params.boxes, drag=params.drag,
                                                         follow_through=params.follow_through).to_json(),
                      "durations_s": {"grasp": metrics.GRASP_S, "throw": metrics.THROW_S}, "grasp_points": points}

    def match(self, params, run) -> tuple[list, dict]:
        """The log's rows are the matched records already: one step's grasp and throw outcome each (the
        environment judged the landing box against the target)."""
        return run

    def accumulate(self, params, matched) -> tuple[dict, dict]:
        rows, info = matched
        return info, accumulate_log(rows)

    def summarize(self, params, accumulated) -> dict:
        info, acc = accumulated
        return {"task": self.name, **info, **acc}

    def score(self, params) -> dict:
        rows = T.read_throws_csv(params.throws)
        check_log(params.throws, rows)
        return accumulate_log(rows)

    def table(self, result: dict, label: str):
        cols = ref.THROW_COLUMNS
        per = result.get("per_set", {})
        if result.get("boxes") == "unseen":
            rows = [(label, [per.get(c, {}).get("throw_success") for c in cols] + [result["overall"]["throw_success"]])]
            rows += [(f"thesis: {k} (all objects)", [None] * len(cols) + [v[0]]) for k, v in ref.TABLE_5_5.items()]
            return [SET_TITLES[c] for c in cols] + ["all"], rows
        rows = [(label, [per.get(c, {}).get("throw_success") for c in cols])]
        rows += [(f"thesis: {k}", v) for k, v in ref.TABLE_5_1.items()]
        return [SET_TITLES[c] for c in cols], rows

    def plots(self, result: dict, label: str):
        from .report import figure_png, plt

        out = []
        pts = np.array(result.get("grasp_points", {}).get("hammer", []), np.float64).reshape(-1, 3)
        if len(pts):
            _, com = T.mass_properties("hammer")
            fig, ax = plt().subplots(figsize=(5, 3))
            ax.hist2d(pts[:, 0], pts[:, 1], bins=[32, 20], range=[[-0.09, 0.09], [-0.06, 0.06]], cmap="viridis")
            for p in T.OBJECTS["hammer"]:
                if p.kind == "box":
                    x0, y0 = p.offset[0] - p.size[0], p.offset[1] - p.size[1]
                    ax.add_patch(plt().Rectangle((x0, y0), 2 * p.size[0], 2 * p.size[1], fill=False, color="w"))
                else:
                    ax.add_patch(plt().Rectangle((p.offset[0] - p.size[1], -p.size[0]), 2 * p.size[1], 2 * p.size[0],
                                                 fill=False, color="w"))
            ax.plot([com[0]], [com[1]], "r+", ms=14, mew=2)
            ax.set_aspect("equal")
            ax.set_xlabel("x in the hammer's frame (m)")
            ax.set_ylabel("y (m)")
            out.append((f"Successful grasps on the hammer ({len(pts)}), centre of mass +", figure_png(fig)))
        return out

    def html_extra(self, result: dict) -> str:
        from .report import fmt

        per = result.get("per_set", {})
        cols = ref.THROW_COLUMNS
        head = "".join(f"<th>{SET_TITLES[c]}</th>" for c in cols)
        ours = "".join(f"<td>{fmt(per.get(c, {}).get('grasp_success'))}</td>" for c in cols)
        th = "".join(f'<tr class="thesis"><th>thesis: {html.escape(k)}</th>' + "".join(f"<td>{fmt(x)}</td>" for x in v)
                     + "</tr>" for k, v in ref.TABLE_5_2.items())
        parts = [f"<h2>Table 5.2-shaped: grasping success, simulation, %</h2><table><tr><th></th>{head}</tr>"
                 f'<tr class="ours"><th>ours</th>{ours}</tr>{th}</table>']
        mp = "".join(f"<td>{fmt(per.get(c, {}).get('mpph'), 0)}</td>" for c in cols)
        parts.append(f"<h2>Picks per hour (simulated; grasp {result.get('durations_s', {}).get('grasp', metrics.GRASP_S)}"
                     f" s, throw {result.get('durations_s', {}).get('throw', metrics.THROW_S)} s)</h2><table><tr><th></th>"
                     f"{head}</tr><tr class=\"ours\"><th>ours</th>{mp}</tr></table><p>The thesis's real system: 514 "
                     "mean picks per hour.</p>")
        return "".join(parts)
