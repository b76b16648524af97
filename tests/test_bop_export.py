"""BOP result file names that bop_toolkit's own parser (eval_bop19_pose.py: the base name up to its first '.',
split at '_', then DATASET-SPLIT[-TYPE] at '-') splits into the right method, dataset and split."""

import pytest

from eval.bop_export import bop_result_name, parse_bop_result_name


@pytest.mark.parametrize("method,dataset,split,want", [
    ("pose-icp", "shelftote-synthetic-seed2016", "test", ("pose-icp", "shelftotesyntheticseed2016", "test")),
    ("pose_icp.v2", "my_dataset.v1", "test", ("pose-icp-v2", "mydatasetv1", "test")),
    ("ICP", "YCBV", "val_real", ("ICP", "ycbv", "valreal")),
    ("a b/c", "lm-o", "test", ("a-b-c", "lmo", "test")),
])
def test_bop_toolkits_parser_reads_back_what_we_name(method, dataset, split, want):
    name = bop_result_name(method, dataset, split)
    assert parse_bop_result_name(name) == (*want, None)


def test_the_old_name_was_misread():
    """The name before this rule: bop_toolkit read dataset 'shelftote', split 'synthetic', type 'seed2016'."""
    assert parse_bop_result_name("pose-icp_shelftote-synthetic-seed2016-test.csv") == (
        "pose-icp", "shelftote", "synthetic", "seed2016")


def test_export_names_the_file_and_says_the_dataset_name(tmp_path, capsys):
    from shelftote.cli import main
    from tests.test_fuzz_matrix import POSE_ROW, _dataset

    root = _dataset(tmp_path)
    pred = tmp_path / "pred.csv"
    pred.write_text("scene_id,im_id,obj_id,score,R,t,time\n" + POSE_ROW + "\n")
    assert main(["export-bop-results", str(pred), "--dataset", str(root), "--method", "pose-icp", "--out",
                 str(tmp_path / "out")]) == 0
    out = capsys.readouterr()
    assert out.out.strip().endswith("pose-icp_tiny-test.csv")
    assert (tmp_path / "out" / "pose-icp_tiny-test.csv").is_file() and "note:" not in out.err
