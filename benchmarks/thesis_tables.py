"""The thesis's tables on each task's documentation page (docs/tasks/*.md), written from `eval/reference.py`,
the one place the thesis's numbers are kept (the reports print the same data beside ours).

Run: python benchmarks/thesis_tables.py --readme"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def md_table(columns: list[str], rows: dict, first: str = "method") -> str:
    fmt = lambda v: "—" if v is None else f"{v:.1f}"  # noqa: E731
    lines = [f"| {first} | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    lines += [f"| {name} | " + " | ".join(fmt(v) for v in vals) + " |" for name, vals in rows.items()]
    return "\n".join(lines)


def pages() -> dict[str, str]:
    sys.path.insert(0, str(ROOT))
    from eval import reference as ref

    bd = [ref.COLUMN_TITLES[c] for c in ref.BREAKDOWN_COLUMNS]
    aff = [ref.AFFORDANCE_TITLES[c] for c in ref.AFFORDANCE_COLUMNS]
    pg = [ref.PUSH_GRASP_TITLES[c] for c in ref.PUSH_GRASP_COLUMNS]
    return {
        "segmentation": "Table 2.1, mean % F-score by the APC 2016 protocol, on the Shelf&Tote benchmark:\n\n"
                        + md_table(bd, ref.TABLE_2_1, "network"),
        "pose": "Table 2.2, % of poses within 15 degrees (rot.) and 5 cm (trans.), first six columns:\n\n"
                + md_table([ref.COLUMN_TITLES[c] for c in ref.TABLE_2_2_COLUMNS], ref.TABLE_2_2),
        "affordances": "Table 3.1, precision (%) at the confidence thresholds; suction:\n\n"
                       + md_table(aff, ref.TABLE_3_1["suction"]) + "\n\nparallel-jaw grasping:\n\n"
                       + md_table(aff, ref.TABLE_3_1["grasp"]),
        "recognition": "Table 3.3, % top-1 accuracy in 1-vs-20 episodes (K vs N: known-vs-novel accuracy):\n\n"
                       + md_table([ref.RECOGNITION_TITLES[c] for c in ref.RECOGNITION_COLUMNS], ref.TABLE_3_3),
        "push-grasp": "Mean %, simulation. Table 4.1, random arrangements of 30 objects:\n\n"
                      + md_table(pg, ref.TABLE_4_1) + "\n\nTable 4.2, the 11 challenging arrangements:\n\n"
                      + md_table(pg, ref.TABLE_4_2) + "\n\nTable 4.3, real robot, 7 challenging arrangements:\n\n"
                      + md_table(pg, ref.TABLE_4_3),
        "throw": "% per object set, simulation. Table 5.1, throwing success:\n\n"
                 + md_table(ref.THROW_COLUMNS, ref.TABLE_5_1) + "\n\nTable 5.2, grasping success:\n\n"
                 + md_table(ref.THROW_COLUMNS, ref.TABLE_5_2)
                 + "\n\nTable 5.5, throwing to unseen box locations, seen objects:\n\n"
                 + md_table(["simulation", "real"], ref.TABLE_5_5),
    }


def main() -> None:
    import readme

    for name, text in pages().items():
        text += "\n\nFrom `eval/reference.py` (`python benchmarks/thesis_tables.py --readme`); `shelftote eval` prints them beside ours."
        if "--readme" in sys.argv:
            readme.update(f"thesis-{name}", text)
        else:
            print(text, "\n")


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
