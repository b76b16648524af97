"""The throwing benchmark: ballistics against the simulator, the off-centre grasp and drag effects, landing
detection, the metrics on hand-written logs, determinism, the CLI's one-line errors, training and eval."""

import json
import math
import os

import numpy as np
import pytest
from helpers import shelftote_cli

from eval import throw as m
from shelftote import tossing as T
from shelftote.errors import InputError

DOWN = np.diag([1.0, -1.0, -1.0])  # a grasp frame: fingers down


def test_ballistic_speed_passes_a_point_through_the_target():
    for boxes in ("train", "unseen"):
        for k in range(12):
            tgt = T.target_point(boxes, k)
            r = T.release_point(tgt)
            assert math.hypot(*r[:2]) == pytest.approx(T.RELEASE_DISTANCE_M) and r[2] == T.RELEASE_HEIGHT_M
            v = T.release_velocity(r, tgt, T.ballistic_speed(r, tgt))
            d = np.linalg.norm(tgt[:2] - r[:2])
            t = d / np.linalg.norm(v[:2])
            z = r[2] + v[2] * t - T.GRAVITY * t * t / 2
            assert z == pytest.approx(tgt[2], abs=1e-9)
            assert v[2] - T.GRAVITY * t < 0  # coming down into the box


def test_free_flight_crossing_continues_a_flight_to_the_target_plane():
    tgt = T.target_point("train", 7)
    r = T.release_point(tgt)
    v = T.release_velocity(r, tgt, T.ballistic_speed(r, tgt))
    p = T.free_flight_crossing(r, v, tgt[2])
    assert p[2] == tgt[2] and np.linalg.norm(p[:2] - tgt[:2]) < 0.02  # the simulator's stepping, not the parabola
    fine = T.free_flight_crossing(r, v, tgt[2], dt=1e-5)
    assert np.linalg.norm(fine[:2] - tgt[:2]) < 1e-3  # which it converges to
    u = (tgt[:2] - r[:2]) / np.linalg.norm(tgt[:2] - r[:2])
    assert (p[:2] - T.free_flight_crossing(r, v, tgt[2], drag_per_mass=0.2)[:2]) @ u > 0.05  # drag: short
    mid = r + v * 0.3 + np.array([0, 0, -T.GRAVITY * 0.09 / 2])  # a point of the same flight, 0.3 s on
    assert T.free_flight_crossing(mid, v - [0, 0, T.GRAVITY * 0.3], tgt[2]) == pytest.approx(p, abs=0.02)
    assert T.free_flight_crossing(np.array([1.0, 0, -0.2]), np.array([1.0, 0, -1.0]), -0.1) is None  # below, falling
    assert T.free_flight_crossing(np.array([1.0, 0, -0.2]), np.array([1.0, 0, 0.1]), -0.1) is None  # apex below


def test_box_of():
    for k, (x, y) in enumerate(T.BOXES["train"]):
        assert T.box_of(np.array([x, y, T.FLOOR_Z + 0.02]), "train") == k
        assert T.box_of(np.array([x + 0.075 + 0.0075, y, T.FLOOR_Z + 0.2]), "train") == -1  # on the rim
    assert T.box_of(np.array([1.125, 0.15, T.FLOOR_Z + 0.02]), "train") == -1  # the floor between boxes
    assert T.box_of(np.array([1.125, 0.15, T.FLOOR_Z + 0.02]), "unseen") == 1  # x 1.125 (first), y 0.15 (second)


def test_objects_mass_properties():
    mass, com = T.mass_properties("hammer")
    # a 2 x 12 cm rod (600 kg/m^3) and a 10 x 4 x 2.5 cm head (2400 kg/m^3) at its end
    rod = math.pi * 0.01 ** 2 * 0.12 * 600
    head = 0.1 * 0.04 * 0.025 * 2400
    assert mass == pytest.approx(rod + head)
    assert com[0] == pytest.approx((rod * -0.02 + head * 0.06) / (rod + head))
    for name in T.UNSEEN:
        _, c = T.mass_properties(name)
        assert np.linalg.norm(c) > 0.015  # off the centre


# --- metrics -------------------------------------------------------------------------------------------------

def rows_of(spec):
    out = []
    for s, outcomes in spec:
        for step, (g, target, landed) in enumerate(outcomes):
            out.append(T.ThrowRow(s, step, "ball" if g else "", g, target, landed if g else -1,
                                  2.0 if g else float("nan"), 2.0))
    return out


def test_metrics_on_a_hand_written_log():
    log = rows_of([("balls", [(True, 3, 3), (True, 4, 5), (False, 1, -1), (True, 0, 0)]),
                   ("hammers", [(False, 2, -1), (True, 7, -1)])])
    per = m.by_set(log)
    assert per["balls"]["grasp_success"] == pytest.approx(75.0)
    assert per["balls"]["throw_success"] == pytest.approx(200 / 3)
    seconds = 4 * m.GRASP_S + 3 * m.THROW_S
    assert per["balls"]["mpph"] == pytest.approx(3600 * 2 / seconds)
    assert per["hammers"]["grasp_success"] == 50.0 and per["hammers"]["throw_success"] == 0.0
    none = m.summarize(rows_of([("rods", [(False, 0, -1)] * 3)]))
    assert none["grasp_success"] == 0.0 and none["throw_success"] is None and none["mpph"] == 0.0
    c = m.training_curves(log[:4], interval=2)
    # grasp success among the last 2 attempts made up to step s (every step an attempt)
    assert c["grasp_success"] == pytest.approx([1.0, 1.0, 0.5, 0.5])
    # throws at steps 0, 1, 3: successes 1, 0, 1
    assert c["throw_success"] == pytest.approx([1.0, 0.5, 0.5, 0.5])


def test_throw_curve_of_a_log_where_every_throw_lands_is_one_from_the_first_throw():
    steps = [(False, 0, -1)] * 5 + [(True, 2, 2), (False, 1, -1), (True, 4, 4)] * 600
    c = m.training_curves(rows_of([("seen", steps)]), interval=1000)["throw_success"]
    assert np.isnan(c[:5]).all() and (c[5:] == 1.0).all()


def test_throws_csv_round_trip_and_bad_rows(tmp_path):
    p = tmp_path / "throws.csv"
    rows = rows_of([("balls", [(True, 3, 3), (False, 1, -1)])])
    T.write_throws_csv(p, rows)
    back = T.read_throws_csv(p)
    assert [(r.set, r.step, r.grasp_success, r.target_box, r.landed_box) for r in back] == \
        [(r.set, r.step, r.grasp_success, r.target_box, r.landed_box) for r in rows]
    r = shelftote_cli("score", "throw", "--throws", p)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["per_set"]["balls"]["throw_success"] == 100.0
    lines = p.read_text().splitlines()
    lines[2] = lines[2].replace(",1,-1,", ",1,13,")
    p.write_text("\n".join(lines) + "\n")
    r = shelftote_cli("score", "throw", "--throws", p)
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and f"{p}, row 3: " in err[0] and "landed_box" in err[0]


# --- the environment -----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def env():
    pytest.importorskip("sapien")
    from generators.envs.toss import TossConfig, TossEnv

    e = TossEnv(TossConfig(objects="balls"))
    e.reset(seed=0)
    return e


def test_ballistic_release_lands_a_centred_ball_on_the_target(env):
    rng = np.random.default_rng(1)
    for _ in range(10):
        env.target_box = int(rng.integers(12))
        tgt = T.target_point("train", env.target_box)
        out = env.launch("ball", DOWN, np.eye(4), T.ballistic_speed(T.release_point(tgt), tgt))
        assert np.linalg.norm(np.array(out["landing"][:2]) - tgt[:2]) < 0.03
        assert out["landed_box"] == env.target_box
        assert out["free_flight_landing"] == out["landing"]  # it came down into the box touching nothing


def test_off_centre_hammer_and_drag_change_the_flight(env):
    env.target_box = 4
    tgt = T.target_point("train", 4)
    v = T.ballistic_speed(T.release_point(tgt), tgt)
    _, com = T.mass_properties("hammer")
    err = {}
    for off in (0.0, 0.1):
        rel = np.eye(4)
        rel[:3, 3] = [-com[0] + off, 0.0, 0.0]  # the grasp point `off` from the centre of mass along the handle
        out = env.launch("hammer", DOWN, rel, v)
        err[off] = np.linalg.norm(np.array(out["landing"][:2]) - tgt[:2])
    assert err[0.0] < 0.03 and err[0.1] > 0.08
    free = env.launch("ball", DOWN, np.eye(4), v)
    drag = env.launch("ball", DOWN, np.eye(4), v, drag=True)
    u = (tgt[:2] - T.release_point(tgt)[:2]) / np.linalg.norm(tgt[:2] - T.release_point(tgt)[:2])
    assert (np.array(free["landing"][:2]) - np.array(drag["landing"][:2])) @ u > 0.005  # short of it


def _lone(objects: str, release: str = "fingers", seed: int = 0):
    from generators.envs.toss import TossConfig, TossEnv

    env = TossEnv(TossConfig(objects=objects, release=release))
    obs, _ = env.reset(seed=seed, options={"n_copies": 1})
    return env, obs


def test_a_ball_grasped_ideally_leaves_the_opening_fingers_at_the_commanded_velocity():
    """Carried through the swing in the fingers and let go by opening: when it no longer touches them its velocity
    is the commanded one, turned by gravity over the time the fingers took to let go, within 10 % of the speed;
    and it lands within 5 cm of the target."""
    env, obs = _lone("balls")
    tgt = np.asarray(obs["target"])
    v = T.ballistic_speed(T.release_point(tgt), tgt)
    _, reward, _, _, info = env.step((*env.ideal_grasp(0), v))
    assert info["grasp_success"] and info["separated_after_s"] is not None and info["separated_after_s"] < 0.1
    expected = (T.release_velocity(T.release_point(tgt), tgt, v)
                + np.array([0, 0, -T.GRAVITY]) * info["separated_after_s"])
    assert np.linalg.norm(np.array(info["release_velocity"]) - expected) < 0.1 * v
    assert np.linalg.norm(np.array(info["hand_velocity"]) - T.release_velocity(T.release_point(tgt), tgt, v)) < 0.05 * v
    assert np.linalg.norm(np.array(info["landing"][:2]) - tgt[:2]) < 0.05 and reward == 1.0


def test_a_rod_held_off_its_centre_of_mass_lands_off_the_ideal_point():
    """With the release simulated, where the fingers hold a rod along its length moves where it lands: held at its
    centre of mass it lands near the ballistic target, held 4 cm off it measurably further away."""
    err = {}
    for off in (0.0, 0.04):
        env, obs = _lone("rods", seed=2)
        e = env.objects[0]
        P = e.get_pose().to_transformation_matrix()
        r, _, _ = env.ideal_grasp(0)
        c = P @ np.array([off, 0.0, 0.0, 1.0])
        tgt = np.asarray(obs["target"])
        _, _, _, _, info = env.step((r, *env.world_to_pixel(c[0], c[1]), T.ballistic_speed(T.release_point(tgt), tgt)))
        assert info["grasp_success"] and info["landing"] is not None, off
        err[off] = float(np.linalg.norm(np.array(info["landing"][:2]) - tgt[:2]))
    assert err[0.0] < 0.04 and err[0.04] > err[0.0] + 0.03, err


def test_a_turning_follow_through_lets_the_ball_go_spinning_with_the_swing():
    """follow_through="turning": the hand keeps turning while the fingers open, so a ball held at its centre of
    mass leaves spinning at about the swing's angular speed (within 25 %) and still lands within 5 cm of the
    target; with the default straight follow-through it leaves spinning at under a third of it."""
    from generators.envs.gripper import swing_axis
    from generators.envs.toss import TossConfig, TossEnv

    spin = {}
    for ft in ("straight", "turning"):
        env = TossEnv(TossConfig(objects="balls", follow_through=ft))
        obs, _ = env.reset(seed=0, options={"n_copies": 1})
        tgt = np.asarray(obs["target"])
        r = T.release_point(tgt)
        v = T.ballistic_speed(r, tgt)
        _, reward, _, _, info = env.step((*env.ideal_grasp(0), v))
        assert info["grasp_success"] and info["separated_after_s"] is not None, ft
        omega = swing_axis(T.release_velocity(r, tgt, v), env.cfg.swing_radius_m)[2]
        spin[ft] = float(np.linalg.norm(info["release_angular_velocity"])) / omega
        if ft == "turning":
            assert np.linalg.norm(np.array(info["landing"][:2]) - tgt[:2]) < 0.05 and reward == 1.0
        env.close()
    assert abs(spin["turning"] - 1.0) < 0.25 and spin["straight"] < 1 / 3, spin
    with pytest.raises(InputError, match="follow_through must be one of straight, turning"):
        TossEnv(TossConfig(follow_through="sideways"))


def test_ideal_grasps_on_lone_training_objects_succeed():
    for objects in ("balls", "cubes", "rods", "hammers"):
        env, _ = _lone(objects, seed=2)
        _, _, _, _, info = env.step((*env.ideal_grasp(0), 2.0))
        assert info["grasp_success"], objects


def test_scripted_drops_land_in_their_boxes_and_on_the_floor(env):
    import sapien

    for k in (0, 5, 11):
        x, y = T.BOXES["train"][k]
        e = env._object_builder("cube", (0.5, 0.5, 0.5)).build(name="drop")
        e.set_pose(sapien.Pose([x, y, T.FLOOR_Z + 0.3]))
        out = env.fly(e, "cube", T.FLOOR_Z + T.BOX_HEIGHT_M)
        env.scene.remove_entity(e)
        assert out["landed_box"] == k and out["landing"] is not None
        assert out["free_flight_landing"] == out["landing"]
    e = env._object_builder("cube", (0.5, 0.5, 0.5)).build(name="drop")
    e.set_pose(sapien.Pose([1.125, 0.15, T.FLOOR_Z + 0.3]))
    out = env.fly(e, "cube", T.FLOOR_Z + T.BOX_HEIGHT_M)
    env.scene.remove_entity(e)
    assert out["landed_box"] == -1 and out["rest"][2] < T.FLOOR_Z + 0.03


def test_a_drop_onto_a_rim_has_a_free_flight_landing_where_it_was_headed(env):
    import sapien

    x, y = T.BOXES["train"][4]
    rim = x - T.BOX_OPENING_M[0] / 2 - T.BOX_WALL_M / 2  # the middle of the box's near wall
    e = env._object_builder("cube", (0.5, 0.5, 0.5)).build(name="drop")
    e.set_pose(sapien.Pose([rim, y, T.FLOOR_Z + 0.3]))
    top = T.FLOOR_Z + T.BOX_HEIGHT_M
    out = env.fly(e, "cube", top)
    env.scene.remove_entity(e)
    assert out["landed_box"] == -1 and out["rest"][2] > top  # it stayed on the rim
    assert out["landing"] is None  # its centre of mass never came down through the boxes' top
    assert out["free_flight_landing"] == pytest.approx([rim, y, top], abs=1e-3)  # straight down, where it fell


SCRIPTED = '''
import numpy as np
from shelftote import tossing as T


class Scripted:
    """Grasp at the highest pixel, throw at the ballistic speed."""
    task = "throw"
    name = "scripted"

    def reset(self, info):
        self.k = 0

    def act(self, obs):
        d = obs["depth"]
        y, x = np.unravel_index(int(np.argmax(d)), d.shape)
        self.k += 1
        tgt = np.asarray(obs["target"])
        return (self.k % 16, int(y), int(x), T.ballistic_speed(T.release_point(tgt), tgt))

    def observe(self, t):
        pass
'''


def test_same_seed_same_outcomes():
    pytest.importorskip("sapien")
    from eval.task_throw import run_method

    ns = {}
    exec(SCRIPTED, ns)
    a, _ = run_method(ns["Scripted"](), ["cubes"], "train", 4, 3, False)
    b, _ = run_method(ns["Scripted"](), ["cubes"], "train", 4, 3, False)
    key = lambda rows: [tuple(None if isinstance(v, float) and math.isnan(v) else v for v in vars(r).values())  # noqa: E731
                        for r in rows]
    assert key(a) == key(b) and len(a) == 4 and any(r.grasp_success for r in a)
    # a set's steps do not depend on the other sets evaluated beside it
    c, _ = run_method(ns["Scripted"](), ["balls", "cubes"], "train", 4, 3, False)
    assert key([r for r in c if r.set == "cubes"]) == key(a) and key([r for r in c if r.set == "balls"]) != key(a)


def test_train_and_eval_cli(tmp_path):
    pytest.importorskip("sapien")
    pytest.importorskip("torch")
    env = {**os.environ, "SHELFTOTE_MODELS": str(tmp_path / "m")}
    r = shelftote_cli("train", "throw", "--method", "residual-physics", "--steps", "3", "--save-every", "2",
                      "--follow-through", "turning", "--landing", "free-flight", env=env)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1])["steps"] == 3
    assert (tmp_path / "m" / "residual-physics" / "learning-curve.png").is_file()
    manifest = json.loads((tmp_path / "m" / "residual-physics" / "manifest.json").read_text())
    assert manifest["config"]["follow_through"] == "turning" == manifest["environment"]["follow_through"]
    assert manifest["config"]["landing"] == "free-flight"
    out = tmp_path / "out"
    r = shelftote_cli("eval", "--task", "throw", "--objects", "hammers", "--steps", "3", "--method",
                      "residual-physics", "--follow-through", "turning", "--out", out, env=env)
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "results.json").read_text())["result"]["environment"]["follow_through"] == "turning"
    rows = T.read_throws_csv(out / "throws.csv")
    assert len(rows) == 3 and {x.set for x in rows} == {"hammers"}
    saved = json.loads((out / "results.json").read_text())
    res = saved["result"]
    assert res["per_set"]["hammers"]["steps"] == 3
    assert saved["config"]["method"] == "residual-physics"
    assert "split" not in saved["config"] and "predictions" not in saved["config"]  # a simulated task, a method run
    page = (out / "report.html").read_text()
    assert "Table 5.1" in page and "Table 5.2" in page
    method = tmp_path / "scripted.py"
    method.write_text(SCRIPTED)
    r = shelftote_cli("eval", "--task", "throw", "--objects", "balls,bad", "--method", method, env=env)
    assert r.returncode == 2 and "--objects" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = shelftote_cli("eval", "--task", "throw", "--follow-through", "sideways", "--method", method, env=env)
    assert r.returncode == 2 and "argument --follow-through: invalid choice: 'sideways'" in r.stderr  # argparse's


def test_training_resumes(tmp_path):
    pytest.importorskip("sapien")
    pytest.importorskip("torch")
    from dataclasses import replace

    from baselines import tossing

    cfg = replace(tossing.VARIANTS["regression-pop"], width=4, pretrain_steps=5)
    said = []
    tossing.train("regression-pop", tmp_path, 2, cfg, save_every=1, log=said.append)
    m2 = tossing.train("regression-pop", tmp_path, 4, cfg, save_every=1, log=said.append)
    assert any("resuming regression-pop at step 2" in s for s in said) and m2["steps"] == 4
    from baselines.trial_and_error import read_log_csv

    rows = read_log_csv(tmp_path / "training.csv")
    assert len(rows) == 4 and [r["step"] for r in rows] == ["0", "1", "2", "3"]
    with pytest.raises(InputError):
        tossing.train("regression-pop", tmp_path, 5, replace(cfg, width=8), log=said.append)


def test_a_resumed_training_is_reproducible_from_its_checkpoint(tmp_path):
    """Two resumptions of one checkpoint give the same bytes; before the resumption the log is an uninterrupted
    run's (after it, it is not: the physics engine's own state is not in the checkpoint, docs/tasks/push-grasp.md)."""
    pytest.importorskip("sapien")
    pytest.importorskip("torch")
    import shutil
    from dataclasses import replace

    from baselines import tossing
    from baselines.trial_and_error import read_log_csv

    cfg = replace(tossing.VARIANTS["regression"], width=4)
    tossing.train("regression", tmp_path / "whole", 4, cfg, save_every=1, log=lambda s: None)
    tossing.train("regression", tmp_path / "a", 2, cfg, save_every=1, log=lambda s: None)
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    for run in ("a", "b"):
        tossing.train("regression", tmp_path / run, 4, cfg, save_every=1, log=lambda s: None)
    a, b = (tmp_path / "a" / "training.csv").read_bytes(), (tmp_path / "b" / "training.csv").read_bytes()
    assert a == b and (tmp_path / "a" / "model.pt").read_bytes() == (tmp_path / "b" / "model.pt").read_bytes()
    whole, resumed = read_log_csv(tmp_path / "whole" / "training.csv"), read_log_csv(tmp_path / "a" / "training.csv")
    def actions(rows):
        return [(r["rotation"], r["y"], r["x"]) for r in rows[:2]]

    assert len(resumed) == 4 and actions(resumed) == actions(whole)


def test_bin_refilled_after_failed_grasps_in_a_row(env):
    from dataclasses import replace

    cfg = env.cfg
    env.cfg = replace(cfg, max_failed_grasps=2)
    env.failed = 0
    try:
        env.obs["depth"][:] = 0.0  # the grasp goes to the empty corner pixel
        _, _, _, _, a = env.step((0, 0, 0, 2.0))
        _, _, _, _, b = env.step((0, 0, 0, 2.0))
        assert not a["grasp_success"] and not a["refilled"] and not b["grasp_success"] and b["refilled"]
        assert len(env.objects) == T.N_COPIES
    finally:
        env.cfg = cfg


def test_step_counts_its_physics_time(env):
    """The engine's own seconds inside a step (what benchmarks/throw_speed.py sets beside the step's wall time)."""
    import time

    s0, p0, t0 = env.physics_steps, env.physics_s, time.perf_counter()
    env.step((0, 70, 90, 2.0))
    wall = time.perf_counter() - t0
    assert env.physics_steps - s0 > 100  # a grasp at least: descend, close, lift, settle
    assert 0.0 < env.physics_s - p0 < wall


def _bin_obs(seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    H, W = T.HEIGHTMAP_SHAPE
    return {"color": rng.integers(0, 255, (H, W, 3), dtype=np.uint8),
            "depth": np.where(rng.uniform(size=(H, W)) < 0.2, 0.04, 0.0).astype(np.float32)}


def test_residual_physics_starts_as_physics_only_and_learns_its_residual():
    pytest.importorskip("torch")
    from dataclasses import replace

    from baselines import tossing

    agent = tossing.Agent(replace(tossing.VARIANTS["residual-physics"], width=4, lr=1e-2))
    obs = {**_bin_obs(), "target": T.target_point("train", 3)}
    v_hat = T.ballistic_speed(T.release_point(obs["target"]), obs["target"])
    assert np.array_equal(agent.maps(obs)["speed"], np.full((16, *T.HEIGHTMAP_SHAPE), v_hat, np.float32))
    action = (5, 70, 90)
    label = {"grasp": 1.0, "throw": 0.1, "control": tossing.control(agent.cfg, T.release_point(obs["target"]),
                                                                      obs["target"])}
    for _ in range(20):
        agent.learn(obs, action, label)
    residual = agent.maps(obs)["speed"][action] - v_hat
    assert 0.05 * tossing.SPEED_UNIT < residual < 0.15 * tossing.SPEED_UNIT


def test_throw_labels_come_from_the_configured_landing_point():
    pytest.importorskip("torch")
    from dataclasses import replace

    from baselines import tossing

    tgt = T.target_point("train", 5)
    r = T.release_point(tgt)
    v = T.ballistic_speed(r, tgt)
    far = tgt + [0.3, 0.0, 0.0]  # where a bounce off the far rim took it down through the plane
    info = {"grasp_success": True, "throw_success": False, "target": tgt.tolist(), "release_speed": v,
            "landing": far.tolist(), "free_flight_landing": tgt.tolist()}
    cfg = replace(tossing.VARIANTS["residual-physics"], width=4)
    crossing = tossing.Agent(cfg).labels((0, 1, 2, v), info)
    free = tossing.Agent(replace(cfg, landing="free-flight")).labels((0, 1, 2, v), info)
    assert free["throw"] == pytest.approx(0.0, abs=1e-9)  # the executed speed was the ballistic speed of where it went
    assert free["control"] == pytest.approx(v / tossing.SPEED_UNIT)
    assert crossing["throw"] == pytest.approx((v - T.ballistic_speed(r, far)) / tossing.SPEED_UNIT)
    assert crossing["throw"] < -0.05  # as if it had been thrown too fast
    on_rim = tossing.Agent(cfg).labels((0, 1, 2, v), {**info, "landing": None})
    assert on_rim["throw"] is None  # no crossing, no label: what the free-flight landing fixes
    with pytest.raises(ValueError, match="landing"):
        replace(cfg, landing="rest")


def test_regression_pop_pretraining_fits_the_ballistic_speeds():
    torch = pytest.importorskip("torch")
    from dataclasses import replace

    from baselines import tossing

    obs = _bin_obs()
    errors = {}
    for steps in (0, 400):
        agent = tossing.Agent(replace(tossing.VARIANTS["regression-pop"], width=4))
        before = [p.detach().clone() for p in agent.net.perception.parameters()]
        agent.pretrain_ballistics(obs, steps, np.random.default_rng(1))
        assert all(torch.equal(a, b) for a, b in zip(before, agent.net.perception.parameters()))  # the grasps' features
        e = []
        for b in range(12):
            o = {**obs, "target": T.target_point("train", b)}
            e.append(abs(float(np.median(agent.maps(o)["speed"])) - T.ballistic_speed(T.release_point(o["target"]),
                                                                                       o["target"])))
        errors[steps] = float(np.mean(e))
    assert errors[0] > 1.0 and errors[400] < 0.25  # m/s, over the 12 training boxes


def test_explored_throws_draw_their_speeds_and_leave_the_default_untouched(tmp_path):
    pytest.importorskip("sapien")
    pytest.importorskip("torch")
    from dataclasses import replace

    from baselines import tossing
    from baselines.trial_and_error import read_log_csv

    agent = tossing.Agent(replace(tossing.VARIANTS["regression"], width=4))
    rng = np.random.default_rng(0)
    state = dict(rng.bit_generator.state)
    assert agent.explore_speed((1, 2, 3, 1.5), 0.0, rng) == ((1, 2, 3, 1.5), False)
    assert rng.bit_generator.state == state  # no throw exploration: the random stream as before the option
    speeds = [agent.explore_speed((1, 2, 3, 1.5), 1.0, rng) for _ in range(200)]
    assert all(e and a[:3] == (1, 2, 3) for a, e in speeds)
    lo, hi = tossing.EXPLORE_SPEEDS_M_S
    v = np.array([a[3] for a, _ in speeds])
    assert v.min() >= lo and v.max() <= hi and v.max() - v.min() > 0.8 * (hi - lo)
    cfg = tossing.VARIANTS["regression"]
    assert cfg.throw_explore_prob(0) == 0.0
    on = replace(cfg, explore_throws=True)
    assert on.throw_explore_prob(0) == 0.5 and on.throw_explore_prob(10_000) < 0.07 < on.explore_prob(10_000)

    cfg = replace(on, width=4, explore_start=1.0, explore_decay=1.0)  # every throw explored
    tossing.train("regression", tmp_path, 6, cfg, save_every=6, log=lambda s: None)
    rows = read_log_csv(tmp_path / "training.csv")
    thrown = [float(r["release_speed"]) for r in rows if r["release_speed"]]
    assert {r["speed_explored"] for r in rows} == {"1"} and thrown and all(lo <= s <= hi for s in thrown)
    assert json.loads((tmp_path / "manifest.json").read_text())["config"]["explore_throws"] is True
