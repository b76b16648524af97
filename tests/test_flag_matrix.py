"""Every command-line option that takes a value is accounted for: a number has a checking type (see
tests/test_hostile_input.py), a choice its choices, and every other value (a path, a name, a list) is classified
here with the test that damages it, or is listed among the known gaps. A new option without an entry fails
this test, so that it gets its hostile-input case before it lands."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# option -> (kind, the test function that feeds it damaged or hostile values). "eval[*]" stands for every task.
COVERED = {
    "annotate dataset": ("input", "test_a_damaged_scene_info_is_named_in_one_line"),
    "eval[*] --dataset": ("input", "test_a_damaged_dataset_through_show_and_eval_is_one_line"),
    "eval[*] --method": ("name", "test_eval_bad_method"),
    "eval[*] --out": ("output", "test_a_full_disk_is_one_line_and_leaves_no_part"),
    "eval[*] --predictions": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "eval[push-grasp] --dataset": ("input", "test_push_grasp_takes_the_download_folder_and_leaves_nothing_when_it_fails"),
    "export-bop-results pred": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "export-bop-results --dataset": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "generators run shelftote --config": ("input", "test_a_generator_config_of_the_wrong_type_is_one_line"),
    "predict --color": ("input", "test_a_png_claiming_a_huge_size_is_refused"),
    "predict --depth": ("input", "test_a_png_claiming_a_huge_size_is_refused"),
    "predict --intrinsics": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "predict --out": ("output", "test_predict_overwrite_never_deletes_its_inputs"),
    "predict --capture": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "predict --method": ("name", "test_damaged_input_is_one_line_and_exit_2"),
    "score grasp --labels": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "score grasp --pred": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "score suction --labels": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "score suction --pred": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "score pose --gt": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "score pose --pred": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "score pose --models-info": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "score pose --errors": ("output", "test_damaged_input_is_one_line_and_exit_2"),
    "score recognition --episodes": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "score recognition --pred": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "score push-grasp --actions": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "score throw --throws": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "shelftote convert src": ("input", "test_convert_overwrite_never_deletes_its_source"),
    "shelftote convert dest": ("output", "test_convert_overwrite_never_deletes_its_source"),
    "shelftote download name": ("name", "test_damaged_input_is_one_line_and_exit_2"),
    "shelftote download --mirror": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "shelftote download --dest": ("output", "test_damaged_input_is_one_line_and_exit_2"),
    "shelftote verify name": ("name", "test_damaged_input_is_one_line_and_exit_2"),
    "shelftote verify --dest": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "shelftote heightmap capture": ("input", "test_a_bin_position_far_away_is_refused"),
    "shelftote heightmap out": ("output", "test_heightmap_never_deletes_what_out_holds"),
    "shelftote info dataset": ("input", "test_a_scene_mid_save_is_refused_by_its_readers"),
    "shelftote show dataset": ("input", "test_a_damaged_dataset_through_show_and_eval_is_one_line"),
    "shelftote show --predictions": ("input", "test_damaged_input_is_one_line_and_exit_2"),
    "shelftote show --out": ("output", "test_a_damaged_dataset_through_show_and_eval_is_one_line"),
    "eval[throw] --objects": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run affordance --out": ("output", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run affordance --ray-address": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run products --episodes": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run products --objects": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run products --out": ("output", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run products --ray-address": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run selfsup --out": ("output", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run selfsup --ray-address": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run shelftote --out": ("output", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run shelftote --ray-address": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train fcn-seg --data": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train grasp-fcn --data": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train push-grasp --out": ("output", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train recognition --data": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train recognition --variants": ("name", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train suction-fcn --data": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train throw --out": ("output", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "annotate --host": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run affordance --config": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "generators run selfsup --objects": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "predict --background-color": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "predict --background-depth": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "predict --heightmap-color": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "predict --heightmap-depth": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "predict --products": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "predict --query": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "score segmentation --dataset": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "shelftote convert --calibration": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "shelftote convert --dataset": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "shelftote convert --labels": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "shelftote convert --models": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "shelftote convert --objects": ("input", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train fcn-seg --out": ("output", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train grasp-fcn --out": ("output", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train recognition --out": ("output", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "train suction-fcn --out": ("output", "test_a_hostile_value_of_each_former_gap_is_one_line"),
    "export-bop-results --dataset-name": ("name", "test_export_bop_results_names_stay_inside_out_and_are_said"),
    "export-bop-results --method": ("name", "test_export_bop_results_names_stay_inside_out_and_are_said"),
    "export-bop-results --out": ("output", "test_export_bop_results_names_stay_inside_out_and_are_said"),
    "score pose --intrinsics": ("input", "test_score_pose_refuses_intrinsics_that_are_no_camera_matrix"),
    "score segmentation --pred": ("input", "test_score_segmentation_names_a_prediction_folder_without_thresholds"),
}

# Options without a hostile-input case yet (none now). This list may only shrink: an entry moves to COVERED with
# its test.
KNOWN_GAPS: set[str] = set()


class _Parsed(Exception):
    pass


def _parsers_of(call) -> list[argparse.ArgumentParser]:
    """The parsers a command builds, caught at their parse_args (nothing runs)."""
    got, orig = [], argparse.ArgumentParser.parse_args

    def fake(self, *a, **k):
        got.append(self)
        raise _Parsed

    argparse.ArgumentParser.parse_args = fake
    try:
        call()
    except _Parsed:
        pass
    finally:
        argparse.ArgumentParser.parse_args = orig
    return got


def _options(p: argparse.ArgumentParser, prefix: str):
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sp in a.choices.items():
                if prefix == "shelftote" and name in ("eval", "score", "train", "predict", "export-bop-results",
                                                      "annotate", "methods"):
                    continue  # plug-in commands: their own parsers below
                yield from _options(sp, f"{prefix} {name}")
        elif a.nargs != 0 and a.type is None and not a.choices and not isinstance(a, argparse._HelpAction):
            yield f"{prefix} {a.option_strings[0] if a.option_strings else a.dest}"


def every_option() -> set[str]:
    pytest.importorskip("sapien")
    from annotate import cli as acli
    from baselines import train_cli
    from eval import bop_export, predict, tasks
    from eval import cli as ecli
    from generators import cli as gcli
    from shelftote.cli import build_parser

    out = set(_options(build_parser(), "shelftote"))
    common = ("--dataset", "--method", "--out", "--predictions", "--split")  # every task's: "eval[*]"

    def task_option(o: str, t: str) -> str:
        flag = o.split()[-1]
        own = t == "push-grasp" and flag == "--dataset"  # the vpg2018 folder, not a canonical dataset
        return f"eval[*] {flag}" if flag in common and not own else o

    for t in tasks.names():
        for p in _parsers_of(lambda t=t: ecli.eval_main(["--task", t])):
            out |= {task_option(o, t) for o in _options(p, f"eval[{t}]")}
    for p in _parsers_of(lambda: ecli.score_main(["pose"])):
        out |= set(_options(p, "score"))
    out |= set(_options(train_cli.parser(), "train"))
    for name, main in (("predict", predict.main), ("export-bop-results", bop_export.main), ("annotate", acli.main)):
        for p in _parsers_of(lambda main=main: main([])):
            out |= set(_options(p, name))
    for g in gcli.registry():
        for p in _parsers_of(lambda g=g: gcli._load(g).parse([])):
            out |= set(_options(p, f"generators run {g}"))
    return out


def test_every_option_is_covered_or_a_known_gap():
    options = every_option()
    assert sorted(options - set(COVERED) - KNOWN_GAPS) == [], "a new option needs its hostile-input test"
    assert sorted((set(COVERED) | KNOWN_GAPS) - options) == [], "an entry for an option that no longer exists"
    assert not set(COVERED) & KNOWN_GAPS


def test_every_named_test_exists():
    defined = set()
    for p in (ROOT / "tests").glob("test_*.py"):
        defined |= set(re.findall(r"^def (test_\w+)", p.read_text(), re.M))
    assert sorted({t for _, t in COVERED.values()} - defined) == []
