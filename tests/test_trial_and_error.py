"""The robot-learning skeleton shared by pushing and throwing (baselines/trial_and_error.py): one rule for a
checkpoint's configuration, no code run from a checkpoint, one table of policies per benchmark."""

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from shelftote.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class _Cfg:
    a: int = 1
    added: int = field(default=5, metadata={"absent": 2})
    plain_added: int = 7
    RETIRED: ClassVar[tuple[str, ...]] = ("gone",)


def test_one_rule_for_a_checkpoints_configuration():
    from baselines.training import config_from

    assert config_from(_Cfg, {"a": 3}) == _Cfg(a=3, added=2, plain_added=7)  # absent: the old behaviour
    assert config_from(_Cfg, {"a": 3, "added": 5}) == _Cfg(a=3)
    assert config_from(_Cfg, {"a": 3, "gone": 0.1}) == _Cfg(a=3, added=2)  # retired: dropped
    with pytest.raises(InputError, match="does not know: future"):
        config_from(_Cfg, {"a": 3, "future": 1}, "ck.pt")
    with pytest.raises(InputError, match="not a mapping"):
        config_from(_Cfg, [1, 2], "ck.pt")


def test_shipped_policies_keep_the_resolution_they_were_trained_at():
    pytest.importorskip("torch")
    from baselines import tossing, vpg

    for cls in (*vpg.POLICIES.values(), *tossing.POLICIES.values()):
        if not cls().checkpoint.is_file():
            continue
        policy = cls()
        cfg = policy.loaded()["config"]
        if isinstance(cfg, vpg.VpgConfig):
            assert cfg.frame_scale in (1, 2)
            policy.reset({"name": "a case", "n_objects": 3, "run": 0, "seed": 0})
            assert policy._load().optimizer.param_groups[0]["lr"] == vpg.PushGraspPolicy.test_lr
        else:
            assert cfg.cell_mm in (20, 40)
    # the test-time learning rate is the evaluation's (the original code's), whatever a checkpoint recorded
    assert all(cls.test_lr == 1e-4 for cls in vpg.POLICIES.values())
    # new training runs: the originals' resolutions
    assert vpg.VpgConfig().frames.padded == 320 and vpg.VpgConfig().frame_scale == 1
    assert tossing.TossNetConfig().cell_mm == 20


def test_perception_features_are_20_mm_cells():
    torch = pytest.importorskip("torch")
    from baselines import tossing

    for cell in (20, 40):
        net = tossing.make_net(tossing.TossNetConfig(width=4, cell_mm=cell))
        x = torch.zeros(1, 4, tossing.FRAMES.padded, tossing.FRAMES.padded)
        f = net.perception(x)
        # the frames' pixels are 10 mm: a feature cell is cell_mm
        assert f.shape[-1] * cell // 10 == tossing.FRAMES.padded
    with pytest.raises(ValueError):
        tossing.TossNetConfig(cell_mm=30)


def test_a_crafted_training_checkpoint_runs_no_code(tmp_path):
    torch = pytest.importorskip("torch")
    from baselines.trial_and_error import LearnerConfig, TrainingRun

    marker = tmp_path / "ran"

    class Evil:
        def __reduce__(self):
            return (Path.touch, (marker,))

    torch.save({"name": "x", "config": {}, "state": Evil(), "log": [], "scene": {}, "rng": {}, "torch_rng": None,
                "wall_s": 0.0, "extra": {}}, tmp_path / "checkpoint.pt")
    run = TrainingRun(tmp_path, "x", LearnerConfig(), ("a",))
    with pytest.raises(InputError, match="checkpoint.pt"):
        run.resume(None, None)
    assert not marker.exists()


def test_every_torch_load_is_weights_only():
    """A checkpoint is data: no `torch.load` in the package may unpickle code."""
    offenders = []
    for p in ROOT.glob("*/**/*.py"):
        if p.parts[len(ROOT.parts)] in ("build", "tests", ".git"):
            continue
        for i, line in enumerate(p.read_text().splitlines(), 1):
            if "torch.load(" in line and "weights_only=True" not in line:
                offenders.append(f"{p.relative_to(ROOT)}:{i}")
    assert not offenders, offenders


def test_one_table_of_policies_gives_methods_train_choices_and_reference_models():
    from baselines import tossing, vpg
    from eval import methods

    reg = methods.registered()
    for table, task in ((vpg.POLICIES, "push-grasp"), (tossing.POLICIES, "throw")):
        for name, cls in table.items():
            assert reg[name].load() is cls and cls.task == task and cls.config is not None
            assert (ROOT / "baselines" / "reference_models" / name / "model.pt").is_file() == cls.ships
    # pyproject.toml lists the tables, not the policies one by one
    text = (ROOT / "pyproject.toml").read_text()
    assert not re.search(r'^vpg = "baselines', text, re.M) and 'push-grasp = "baselines.vpg:POLICIES"' in text


def test_replay_draws_the_other_outcome_by_surprise():
    from baselines.trial_and_error import replay_other_outcome

    outcomes = np.array([0, 1, 0, 1, 1], float)
    labels = outcomes.copy()
    predicted = np.array([0.9, 0.5, 0.1, 0.5, 0.5])
    picks = {replay_other_outcome(outcomes, labels, predicted, np.random.default_rng(s)) for s in range(50)}
    assert picks == {0, 2}
    assert replay_other_outcome(np.ones(3), np.ones(3), np.zeros(3), np.random.default_rng(0)) is None
    among = np.array([False, True, True, True, True])
    assert {replay_other_outcome(outcomes, labels, predicted, np.random.default_rng(s), among)
            for s in range(20)} == {2}


def test_training_log_csv():
    from baselines.trial_and_error import log_csv, plain

    text = log_csv(("a", "b", "c"), [plain({"a": np.float64(0.5), "b": [1, np.int64(2)], "c": None}),
                                     {"a": True, "b": "x", "c": 1.0}])
    assert text.splitlines() == ["step,a,b,c", "0,0.5,1;2,", "1,1,x,1"]


def test_a_shipped_curve_log_draws_the_curves_of_the_whole_log(tmp_path):
    """write_curve_log keeps the step and the curves' columns; the curves drawn from it are those of the whole
    training log, and the same log gives the same bytes."""
    from baselines import tossing
    from baselines.trial_and_error import log_csv, read_log_csv, write_curve_log
    from eval.throw import training_curves

    rng = np.random.default_rng(0)
    rows = [{"rotation": int(rng.integers(16)), "grasp_success": int(g), "throw_success": int(g and rng.random() < .8),
             "release_speed": float(rng.random())} for g in rng.random(300) < 0.6]
    (tmp_path / "training.csv").write_text(log_csv(("rotation", "grasp_success", "throw_success", "release_speed"),
                                                   rows))
    write_curve_log(tmp_path / "training.csv", tmp_path / "a.csv.gz", tossing.CURVE_COLUMNS)
    write_curve_log(tmp_path / "training.csv", tmp_path / "b.csv.gz", tossing.CURVE_COLUMNS)
    assert (tmp_path / "a.csv.gz").read_bytes() == (tmp_path / "b.csv.gz").read_bytes()
    kept = read_log_csv(tmp_path / "a.csv.gz")
    assert list(kept[0]) == ["step", "grasp_success", "throw_success"] and len(kept) == 300

    def curves(log):
        return training_curves([{k: r[k] == "1" for k in ("grasp_success", "throw_success")} for r in log])

    full, small = curves(read_log_csv(tmp_path / "training.csv")), curves(kept)
    for k in full:
        np.testing.assert_array_equal(full[k], small[k])
