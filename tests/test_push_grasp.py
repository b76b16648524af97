"""The pushing-for-grasping benchmark: the original test cases, the environment's primitives, the metrics on
hand-written logs, determinism, the CLI's one-line errors, and the VPG learner's pieces."""

import json
import os

import numpy as np
import pytest
from conftest import shared_path
from helpers import shelftote_cli

from eval import push_grasp as m
from shelftote import vpg
from shelftote.errors import InputError


def rows_of(spec):
    """[(case, run, [(primitive, success), ...])] -> ActionRows."""
    out = []
    for case, run, acts in spec:
        for step, (p, ok) in enumerate(acts):
            out.append(vpg.ActionRow(case, run, step, p, 0, 0, 0, ok, ok or p == "push"))
    return out


# --- metrics -------------------------------------------------------------------------------------------------

def test_metrics_on_a_hand_written_log():
    G, g, P = ("grasp", True), ("grasp", False), ("push", False)
    log = rows_of([
        ("a", 0, [G, g, G]),          # 2 objects: completed, 2/3 grasps, 2/3 efficiency, 3/3 grasps of actions
        ("a", 1, [P, G, G]),          # completed, 2/2, 2/3, 2/3
        ("a", 2, [g, g, P, g]),       # never completes
        ("b", 0, [P, P, G, g, G, G]),  # 3 objects: completed, 3/4, 3/6, 4/6
    ])
    s = m.run_stats(log, {"a": 2, "b": 3})
    assert [x.completed for x in s] == [True, True, False, True]
    res = m.summarize(s)
    assert res["runs"] == 4 and res["completed_runs"] == 3
    assert res["completion"] == pytest.approx(75.0)
    assert res["grasp_success"] == pytest.approx(100 * (2 / 3 + 1 + 3 / 4) / 3)
    assert res["action_efficiency"] == pytest.approx(100 * (2 / 3 + 2 / 3 + 3 / 6) / 3)
    assert res["grasp_to_push"] == pytest.approx(100 * (1 + 2 / 3 + 4 / 6) / 3)
    per = m.per_case(s)
    assert per["a"]["completion"] == pytest.approx(200 / 3) and per["b"]["completion"] == 100.0
    # the thesis's way: each case's rates, then their mean over the cases
    means = m.case_means(s)
    assert means["cases"] == 2 and means["completion"] == pytest.approx((200 / 3 + 100) / 2)
    assert means["grasp_success"] == pytest.approx(100 * ((2 / 3 + 1) / 2 + 3 / 4) / 2)


def test_repeated_runs_are_detected():
    from eval.task_push_grasp import repeated_runs

    def run(case, k, outcome):
        return [vpg.ActionRow(case, k, 0, "grasp", 3, 10, 20, outcome, True)]

    assert repeated_runs(run("a", 0, True) + run("a", 1, True) + run("b", 0, False) + run("b", 1, False)) is True
    assert repeated_runs(run("a", 0, True) + run("a", 1, False)) is False
    assert repeated_runs(run("a", 0, True) + run("b", 0, True)) is None


def test_metrics_when_nothing_completes():
    s = m.run_stats(rows_of([("a", 0, [("grasp", False)] * 3), ("a", 1, [("push", False)])]), {"a": 1})
    res = m.summarize(s)
    assert res["completion"] == 0.0 and res["grasp_success"] is None and res["action_efficiency"] is None
    assert s[1].grasp_success == 0.0  # no grasp at all: 0, where the original divides by zero


def test_how_a_run_ended_replays_the_environments_no_change_counters():
    def run(*acts):  # (primitive, changed); no grasp succeeds
        return [vpg.ActionRow("a", 0, k, p, 0, 0, 0, False, ch) for k, (p, ch) in enumerate(acts)]

    g, G, p, P = ("grasp", False), ("grasp", True), ("push", False), ("push", True)
    assert m.ending(run(*[g] * 11), 1) == "no change"  # more than 10 grasps without change
    assert m.ending(run(*[g] * 10), 1) == "other"
    assert m.ending(run(*[g] * 6, *[p] * 5), 1) == "no change"  # the two counters add up
    # a change resets only its own primitive's counter, as PushGrasp-v0 counts
    assert m.ending(run(*[g] * 10, P, g), 1) == "no change"
    assert m.ending(run(*[g] * 5, G, *[g] * 5), 1) == "other"
    assert m.ending(run(*[g] * 5, G, *[g] * 5), 1, cap=11) == "action cap"
    assert m.ending(run(*[g] * 3), 1, max_no_change=2) == "no change"
    done = [vpg.ActionRow("a", 0, 0, "grasp", 0, 0, 0, True, True)]
    assert m.ending(done, 1) == "completed"
    s = m.run_stats(run(*[g] * 11) + [vpg.ActionRow("a", 1, k, "grasp", 0, 0, 0, True, True) for k in range(2)],
                    {"a": 2}, caps={"a": 2})
    assert [x.ended for x in s] == ["no change", "completed"]
    assert m.summarize(s)["ended"] == {"completed": 1, "no change": 1, "action cap": 0, "other": 0}


def test_training_curves_follow_plot_py():
    prims = ["grasp", "push", "grasp", "grasp", "push", "grasp", "grasp"]
    ok = [True, False, False, True, False, True, True]
    c = m.training_curves(prims, ok, interval=2)
    # step s: successes among the last 2 grasps before s, / min(2, max(s, 1)), times s / 2 while s < 2
    want = [0.0, 0.5 * 1 / 1, 1 / 2, 1 / 2, 1 / 2, 1 / 2, 2 / 2]
    assert c["grasp_success"] == pytest.approx(want)
    # push-then-grasp: the grasps at steps 2 (failed) and 5 (succeeded)
    want_ptg = [0, 0, 0, 0, 0, 0, 1 / 2]
    assert c["push_then_grasp_success"] == pytest.approx(want_ptg)


# --- files ---------------------------------------------------------------------------------------------------

def test_the_eleven_cases_read_with_their_object_counts():
    d = shared_path("vpg2018", "test-cases")
    counts = [len(vpg.read_test_case(d / f"test-10-obj-{k:02d}.txt")) for k in range(11)]
    assert counts == [4, 5, 3, 5, 5, 6, 3, 6, 6, 5, 4] == list(vpg.CASE_OBJECTS)


def test_malformed_case_line_names_file_and_line(tmp_path):
    src = shared_path("vpg2018", "test-cases", "test-10-obj-02.txt").read_text().splitlines()
    src[3] = src[3].replace("e-01", "e-0x", 1)
    bad = tmp_path / "case.txt"
    bad.write_text("\n".join(src) + "\n")
    with pytest.raises(InputError) as e:
        vpg.read_test_case(bad)
    assert str(e.value).startswith(f"{bad}, row 4: non-numeric")


def test_actions_csv_round_trip_and_bad_rows(tmp_path):
    rows = rows_of([("test-10-obj-02", 0, [("push", False), ("grasp", True)])])
    p = tmp_path / "actions.csv"
    vpg.write_actions_csv(p, rows)
    back = vpg.read_actions_csv(p)
    assert [(r.case, r.run, r.step, r.primitive, r.grasp_success, r.changed) for r in back] == \
        [(r.case, r.run, r.step, r.primitive, r.grasp_success, r.changed) for r in rows]
    text = p.read_text().splitlines()
    text[2] = text[2].replace(",grasp,", ",lift,")
    p.write_text("\n".join(text) + "\n")
    r = shelftote_cli("score", "push-grasp", "--actions", p, "--cases", "challenging")
    assert r.returncode == 2, r.stderr
    lines = [x for x in r.stderr.strip().splitlines() if x]
    assert len(lines) == 1 and f"{p}, row 3: primitive must be push or grasp" in lines[0]


def test_score_cli_rescoring_a_log(tmp_path):
    rows = rows_of([("test-10-obj-02", 0, [("grasp", True)] * 3), ("test-10-obj-02", 1, [("grasp", False)] * 2),
                    ("test-10-obj-06", 0, [("push", False), ("grasp", True), ("grasp", True), ("grasp", True)])])
    p = tmp_path / "actions.csv"
    vpg.write_actions_csv(p, rows)
    r = shelftote_cli("score", "push-grasp", "--actions", p, "--cases", "challenging")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["completion"] == pytest.approx(200 / 3)
    assert res["action_efficiency"] == pytest.approx(100 * (1 + 3 / 4) / 2)
    # a case that is not in the set: one line naming the row
    vpg.write_actions_csv(p, rows_of([("random-30", 0, [("grasp", True)])]))
    r = shelftote_cli("score", "push-grasp", "--actions", p, "--cases", "challenging")
    assert r.returncode == 2 and "random-30" in r.stderr and len(r.stderr.strip().splitlines()) == 1


# --- the environment -----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def env():
    pytest.importorskip("sapien")
    pytest.importorskip("coacd")
    from generators.envs.push_grasp import PushGraspEnv

    data = shared_path("vpg2018")
    os.environ["SHELFTOTE_VPG_DATA"] = str(data)
    return PushGraspEnv(blocks_dir=data / "blocks")


def one_block(mesh, z, x=-0.5, y=0.0):
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return {"objects": [{"mesh": mesh, "pose": T.tolist()}]}


def test_cases_settle_on_the_table(env):
    import trimesh

    d = shared_path("vpg2018")
    for k, n in enumerate(vpg.CASE_OBJECTS):
        obs, info = env.reset(seed=0, options={"case": d / "test-cases" / f"test-10-obj-{k:02d}.txt"})
        assert info["objects_left"] == n
        for e, placed, (mesh, _) in zip(env.objects, env.placed, env.kinds):
            T = e.get_pose().to_transformation_matrix()
            moved = np.linalg.norm(T[:3, 3] - placed[:3, 3])
            assert moved <= 0.005, (k, mesh, moved)
            v = trimesh.load(d / "blocks" / mesh, process=False, force="mesh").vertices
            assert (v @ T[:3, :3].T + T[:3, 3])[:, 2].min() > -0.001, (k, mesh)
        assert obs["depth"].shape == (224, 224) and obs["depth"].max() > 0.04


def test_case_jitter_is_seeded_and_small(env):
    data = shared_path("vpg2018")
    from generators.envs.push_grasp import PushGraspConfig, PushGraspEnv

    case = data / "test-cases" / "test-10-obj-02.txt"
    written = [vpg.mesh_to_world(o) for o in vpg.read_test_case(case)]
    exact = PushGraspEnv(PushGraspConfig(case_jitter_m=0.0, case_jitter_deg=0.0, settle_s=0.1),
                         blocks_dir=data / "blocks")
    exact.reset(seed=5, options={"case": case})
    assert all(np.array_equal(p, w) for p, w in zip(exact.placed, written))
    env = PushGraspEnv(PushGraspConfig(settle_s=0.1), blocks_dir=data / "blocks")
    placements = {}
    for seed in (1, 2, 1):
        env.reset(seed=seed, options={"case": case})
        placements.setdefault(seed, []).append([p.copy() for p in env.placed])
        for p, w in zip(env.placed, written):
            assert np.abs(p[:2, 3] - w[:2, 3]).max() <= 0.001 + 1e-12 and p[2, 3] == w[2, 3]
            turn = np.degrees(np.arccos(np.clip((np.trace(p[:3, :3] @ w[:3, :3].T) - 1) / 2, -1, 1)))
            assert turn <= 1.0 + 1e-6
            assert np.allclose(p[:3, :3][2], w[:3, :3][2])  # turned about the vertical only
    assert all(np.array_equal(a, b) for a, b in zip(*placements[1]))
    assert not np.allclose(placements[1][0][0], placements[2][0][0])


def test_grasp_and_push_primitives(env):
    from generators.envs.push_grasp import world_to_pixel

    y, x = world_to_pixel(-0.5, 0.0)
    # 3.obj lies flat, 100 mm along x, 50 mm along y: close along y (rotation 4 = 90 degrees) at its centre
    env.reset(seed=0, options=one_block("3.obj", 0.0126))
    _, reward, done, _, info = env.step((1, 4, y, x))
    assert info["grasp_success"] and reward == 1.0 and info["objects_left"] == 0 and done
    env.reset(seed=0, options=one_block("4.obj", 0.0251))
    _, reward, _, _, info = env.step((1, 0, *world_to_pixel(-0.35, 0.12)))
    assert not info["grasp_success"] and reward == 0.0 and info["objects_left"] == 1
    for r in (0, 4, 12):
        env.reset(seed=0, options=one_block("4.obj", 0.0251))
        t = r * np.pi / 8
        d = np.array([np.cos(t), np.sin(t)])
        _, reward, _, _, info = env.step((0, r, *world_to_pixel(*(np.array([-0.5, 0.0]) - 0.045 * d))))
        p = np.array(info["object_poses"][0])[:2, 3] - [-0.5, 0.0]
        assert 0.07 < p @ d < 0.11 and abs(d[0] * p[1] - d[1] * p[0]) < 0.01, (r, p)
        assert info["changed"] and reward == 0.5


def test_a_block_pushed_over_the_workspace_edge_is_counted_outside(env):
    from generators.envs.push_grasp import world_to_pixel

    # 4.obj (a 5 cm cube) 2 cm from the workspace's +y edge (0.224), pushed 10 cm towards it (rotation 4: +y)
    _, info = env.reset(seed=0, options=one_block("4.obj", 0.0251, y=0.18))
    assert info["objects_outside"] == 0
    _, _, _, _, info = env.step((0, 4, *world_to_pixel(-0.5, 0.18 - 0.045)))
    assert np.array(info["object_poses"][0])[1, 3] > 0.2 and info["objects_outside"] == 1


def test_a_grasp_closing_on_nothing_over_a_packed_pair_leaves_it_and_the_same_grasp_takes_a_lone_block(env):
    """The gripper's guarded descent lands on the pair (10 cm wide: more than the 8.5 cm opening), backs off and
    closes just clear of its top: the heightmap changes by less than the push threshold. The same grasp over one
    block of the pair, alone, lifts it."""
    from generators.envs.push_grasp import world_to_pixel

    pair = []
    for y in (-0.0255, 0.0255):  # two 100 x 50 x 25 mm cuboids side by side, long sides touching
        T = np.eye(4)
        T[:3, 3] = [-0.5, y, 0.0126]
        pair.append({"mesh": "3.obj", "pose": T.tolist()})
    obs, _ = env.reset(seed=0, options={"objects": pair})
    before = obs["depth"].copy()
    _, reward, _, _, info = env.step((1, 4, *world_to_pixel(-0.5, 0.0)))  # closing along y, across both
    assert not info["grasp_success"] and reward == 0.0 and info["objects_left"] == 2
    assert info["change_value"] < env.cfg.change_px and not info["changed"]
    assert np.abs(env.obs["depth"] - before).max() < 0.03
    env.reset(seed=0, options={"objects": pair[:1]})
    _, reward, _, _, info = env.step((1, 4, *world_to_pixel(-0.5, -0.0255)))
    assert info["grasp_success"] and reward == 1.0 and info["objects_left"] == 0


def failed_ideal_grasps(env) -> list[str]:
    """The blocks that a hand-placed grasp did not lift, each dropped alone at a random pose (seeded)."""
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    failed = []
    for mesh in vpg.BLOCK_MESHES:
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("xyz", rng.uniform(0, 2 * np.pi, 3)).as_matrix()
        T[:3, 3] = [-0.5, 0.0, 0.1]
        env.reset(seed=0, options={"objects": [{"mesh": mesh, "pose": T.tolist()}]})
        _, _, _, _, info = env.step(env.ideal_grasp(0))
        if not info["grasp_success"]:
            failed.append(mesh)
    return failed


def test_ideal_grasps_on_isolated_blocks_succeed(env):
    assert failed_ideal_grasps(env) == []


def test_random_scenes_keep_every_block_inside_the_workspace(env):
    (x0, x1), (y0, y1), _ = vpg.WORKSPACE_M
    redrops = 0
    for seed in range(20):
        _, info = env.reset(seed=seed, options={"n_objects": 30})
        assert info["objects_left"] == 30
        for e in env.objects:
            assert env._inside(e), (seed, e.get_name())
            p = e.get_pose().p
            assert x0 <= p[0] <= x1 and y0 <= p[1] <= y1
        redrops += info["redrops"]
    assert redrops > 0  # 30 blocks do knock some out: the re-drop is exercised


SCRIPTED = """
import numpy as np


class Scripted:
    \"\"\"Grasp at the highest pixel, turning through the rotations; push there every third step.\"\"\"
    task = "push-grasp"
    name = "scripted"

    def reset(self, case):
        self.k = 0

    def act(self, obs):
        d = obs["depth"]
        y, x = np.unravel_index(int(np.argmax(d)), d.shape)
        self.k += 1
        return (0 if self.k % 3 == 0 else 1, self.k % 16, int(y), int(x))

    def observe(self, t):
        pass
"""
_ns = {}
exec(SCRIPTED, _ns)
Scripted = _ns["Scripted"]


def test_same_seed_same_actions_and_outcomes(env):
    from eval.task_push_grasp import case_list, run_method

    cases = case_list("challenging", shared_path("vpg2018"))[2:3]
    a = run_method(Scripted(), cases, 1, 7, 6, env, None)
    b = run_method(Scripted(), cases, 1, 7, 6, env, None)
    assert a == b and len(a) >= 3


def test_an_interrupted_evaluation_resumes_with_the_same_log(env, tmp_path):
    from eval.task_push_grasp import case_list, open_journal, run_method

    cases = case_list("challenging", shared_path("vpg2018"))[2:4]
    whole_outside: dict = {}
    whole = run_method(Scripted(), cases, 2, 7, 3, env, None, outside=whole_outside)
    assert sorted(whole_outside) == sorted((c["name"], r) for c in cases for r in range(2))
    assert all(isinstance(n, int) and n >= 0 for n in whole_outside.values())

    class Interrupted(Scripted):
        calls = 0

        def reset(self, case):
            Interrupted.calls += 1
            if Interrupted.calls == 3:  # killed as the third run starts
                raise KeyboardInterrupt
            super().reset(case)

    journal = open_journal(tmp_path, {"method": "scripted"})
    with pytest.raises(KeyboardInterrupt):
        run_method(Interrupted(), cases, 2, 7, 3, env, None, journal=journal)
    assert len(list(journal.glob("*.csv"))) == 2
    seen = []

    class Counting(Scripted):
        def reset(self, case):
            seen.append((case["name"], case["run"]))
            super().reset(case)

    resumed_outside: dict = {}
    resumed = run_method(Counting(), cases, 2, 7, 3, env, None, journal=open_journal(tmp_path, {"method": "scripted"}),
                         outside=resumed_outside)
    assert resumed_outside == whole_outside  # the journal keeps each finished run's count
    assert [(r.case, r.run, r.step, r.primitive, r.rotation, r.y, r.x, r.grasp_success, r.changed) for r in resumed] \
        == [(r.case, r.run, r.step, r.primitive, r.rotation, r.y, r.x, r.grasp_success, r.changed) for r in whole]
    assert seen == [(cases[1]["name"], 0), (cases[1]["name"], 1)]  # only the runs not yet done
    # another method (or other weights): the journal starts again
    assert not list(open_journal(tmp_path, {"method": "other"}).glob("*.csv"))


def test_eval_cli_writes_the_log_results_and_report(tmp_path):
    pytest.importorskip("sapien")
    pytest.importorskip("coacd")
    method = tmp_path / "scripted.py"
    method.write_text(SCRIPTED)
    env = {**os.environ, "SHELFTOTE_VPG_DATA": str(shared_path("vpg2018"))}
    out = tmp_path / "out"
    r = shelftote_cli("eval", "--task", "push-grasp", "--cases", "challenging", "--runs", "1", "--max-actions", "2",
                      "--method", method, "--out", out, env=env)
    assert r.returncode == 0, r.stderr
    rows = vpg.read_actions_csv(out / "actions.csv")
    assert {x.case for x in rows} == {f"test-10-obj-{k:02d}" for k in range(11)} and len(rows) <= 22
    res = json.loads((out / "results.json").read_text())["result"]
    assert res["runs"] == 11 and res["change_threshold_px"] == 300 and res["test_lr"] is None  # not a policy's
    assert res["ended"] == {"completed": 0, "no change": 0, "action cap": 11, "other": 0}
    assert all(r["ended"] == "action cap" for r in res["per_run"])
    # two actions on the cases leave their blocks inside the workspace: counted, and none outside
    assert all(r["objects_outside"] == 0 for r in res["per_run"]) and res["objects_outside_at_end"] == 0
    assert not (out / "runs.partial").exists()  # the journal goes once the log is written
    page = (out / "report.html").read_text()
    assert "Table 4.2" in page and "Table 4.3" in page and page.count("data:image/png") >= 12
    assert "How the runs ended" in page and "action cap 11" in page
    left = sum(r["objects"] - r["successes"] for r in res["per_run"])
    assert f"Of the {left} blocks the runs left unpicked, 0 lay outside the workspace" in page
    again = shelftote_cli("score", "push-grasp", "--actions", out / "actions.csv", "--cases", "challenging")
    assert json.loads(again.stdout)["completion"] == res["completion"]


# --- the learner's pieces ------------------------------------------------------------------------------------

def test_q_targets_and_replay_choice():
    pytest.importorskip("torch")
    from baselines import vpg as bv

    agent = bv.Agent(bv.VARIANTS["vpg"])
    nxt = {"push": np.full((16, 4, 4), 0.4), "grasp": np.full((16, 4, 4), 0.8)}
    assert agent.target(1, True, True, nxt) == (pytest.approx(1 + 0.5 * 0.8), 1.0)
    assert agent.target(0, False, True, nxt) == (pytest.approx(0.5 + 0.5 * 0.8), 0.5)
    assert agent.target(0, False, False, nxt) == (0.0, 0.0)  # nothing changed: no future value
    assert agent.target(1, True, True, None) == (1.0, 1.0)  # end of the run
    noreward = bv.Agent(bv.VARIANTS["vpg-noreward"])
    assert noreward.target(0, False, True, nxt) == (pytest.approx(0.4), 0.5)
    reactive = bv.Agent(bv.VARIANTS["pg-reactive"])
    assert reactive.target(0, False, True, None) == (1.0, 1.0) and reactive.target(1, False, False, None) == (0.0, 0.0)
    rows = [{"primitive": p, "reward": rew, "predicted": pred, "label": lab}
            for p, rew, pred, lab in [("grasp", 0.0, 0.9, 0.0), ("grasp", 1.0, 0.2, 1.2), ("grasp", 0.0, 0.1, 0.0),
                                      ("push", 0.0, 0.5, 0.0), ("grasp", 1.0, 0.0, 1.0)]]
    # after the grasp success at step 4: the failed grasps 0 (surprise 0.9) and 2 (0.1) are the candidates,
    # drawn towards the more surprising
    picks = [bv.replay_pick(rows, np.random.default_rng(s)) for s in range(200)]
    assert set(picks) == {0, 2} and picks.count(0) > picks.count(2)
    rows[-1] = {"primitive": "push", "reward": 0.0, "predicted": 0.1, "label": 0.0}
    assert bv.replay_pick(rows, np.random.default_rng(0)) is None  # no push with reward 0.5


def test_registered_with_gymnasium():
    gymnasium = pytest.importorskip("gymnasium")
    import shelftote.environments  # noqa: F401  (registers on import)
    from generators.envs.push_grasp import PushGraspEnv

    env = gymnasium.make("PushGrasp-v0")
    assert isinstance(env.unwrapped, PushGraspEnv)
    assert env.action_space.nvec.tolist() == [2, 16, 224, 224]


def test_training_resumes_from_its_checkpoint(tmp_path):
    pytest.importorskip("sapien")
    pytest.importorskip("torch")
    os.environ["SHELFTOTE_VPG_DATA"] = str(shared_path("vpg2018"))
    from dataclasses import replace

    from baselines import vpg as bv

    cfg = replace(bv.VARIANTS["vpg"], n_objects=4, width=4)
    said = []
    bv.train("vpg", tmp_path / "a", 3, cfg, save_every=2, log=said.append)
    ck = tmp_path / "a" / "checkpoint.pt"
    assert ck.is_file() and (tmp_path / "a" / "model.pt").is_file()
    first = (tmp_path / "a" / "training.csv").read_text().splitlines()
    m = bv.train("vpg", tmp_path / "a", 5, cfg, save_every=2, log=said.append)
    assert any("resuming vpg at step 3" in s for s in said)
    rows = (tmp_path / "a" / "training.csv").read_text().splitlines()
    # the same first steps (but for "predicted", which replay refreshes)
    drop = lambda lines: [",".join(x.split(",")[:10]) for x in lines]  # noqa: E731
    assert len(rows) == 1 + 5 and drop(rows[:4]) == drop(first) and m["steps"] == 5
    assert (tmp_path / "a" / "learning-curve.png").stat().st_size > 1000
    # the same seed from scratch: the same first steps
    bv.train("vpg", tmp_path / "b", 3, cfg, save_every=2, log=said.append)
    assert (tmp_path / "b" / "training.csv").read_text().splitlines() == first
    with pytest.raises(InputError):  # another configuration in the same folder
        bv.train("vpg", tmp_path / "a", 6, replace(cfg, gamma=0.2), log=said.append)


def test_train_and_eval_cli_with_a_trained_policy(tmp_path):
    pytest.importorskip("sapien")
    pytest.importorskip("torch")
    env = {**os.environ, "SHELFTOTE_VPG_DATA": str(shared_path("vpg2018")), "SHELFTOTE_MODELS": str(tmp_path / "m")}
    r = shelftote_cli("train", "push-grasp", "--method", "grasp-only", "--steps", "2", "--objects", "3", env=env)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1])["steps"] == 2
    out = tmp_path / "out"
    r = shelftote_cli("eval", "--task", "push-grasp", "--cases", "random-10", "--runs", "1", "--max-actions", "2",
                      "--method", "grasp-only", "--out", out, env=env)
    assert r.returncode == 0, r.stderr
    rows = vpg.read_actions_csv(out / "actions.csv")
    assert len(rows) == 2 and all(x.primitive == "grasp" for x in rows)  # grasp-only never pushes
    assert 'class="thesis"' not in (out / "report.html").read_text()  # random-10: no thesis table
    r = shelftote_cli("eval", "--task", "push-grasp", "--method", "vpg", "--runs", "1", env=env)
    assert r.returncode == 2 and "no trained model" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_failing_method_is_one_line_naming_it():
    from eval.methods import call
    from shelftote.errors import InputError

    class Broken:
        name = "broken"

        def act(self, obs):
            raise ZeroDivisionError("division by zero")

    with pytest.raises(InputError) as e:
        call(Broken(), "act", "case c run 0 step 3", {})
    assert "method 'broken', case c run 0 step 3: act failed: ZeroDivisionError: division by zero" in str(e.value)


def test_the_heuristic_push_and_grasp_follow_the_original_rules():
    """The original's --heuristic_bootstrap rules: a grasp on an object with room for the fingers across its
    narrow side, a push from free space towards an object 5 cm ahead."""
    from baselines.vpg import VpgConfig, heuristic_action

    frames = VpgConfig().frames
    h = np.zeros((224, 224), np.float32)
    h[100:116, 60:120] = 0.03  # a bar 12 cm along x, 3.2 cm across
    r, y, x = heuristic_action(frames, h, 1)
    assert h[y, x] > 0 and r % 8 != 0  # on the bar, closing across it (not along it: no room for the fingers)
    r, y, x = heuristic_action(frames, h, 0)
    t = np.deg2rad(r * 22.5)
    ahead = int(round(y + 25 * np.sin(t))), int(round(x + 25 * np.cos(t)))
    assert h[y, x] == 0 and h[ahead] > 0  # from free space, the bar 25 pixels (5 cm) ahead
    assert heuristic_action(frames, np.zeros((224, 224), np.float32), 1)[0] in range(16)  # an empty table: any


def test_training_with_the_heuristic_bootstrap_places_the_first_action_by_hand(tmp_path):
    pytest.importorskip("sapien")
    pytest.importorskip("torch")
    os.environ["SHELFTOTE_VPG_DATA"] = str(shared_path("vpg2018"))
    from dataclasses import replace

    from baselines import vpg as bv
    from baselines.trial_and_error import read_log_csv

    cfg = replace(bv.VARIANTS["vpg"], n_objects=4, width=4, heuristic_bootstrap=True)
    bv.train("vpg", tmp_path / "a", 2, cfg, log=lambda s: None)
    rows = read_log_csv(tmp_path / "a" / "training.csv")
    assert rows[0]["heuristic"] == "1"  # the counts start at 2 and 2, as the original's
    plain = replace(cfg, heuristic_bootstrap=False)
    bv.train("vpg", tmp_path / "b", 1, plain, log=lambda s: None)
    assert read_log_csv(tmp_path / "b" / "training.csv")[0]["heuristic"] == "0"
