"""Reports: the thesis-shaped table in the terminal (ours beside the thesis's rows), results.json, and
report.html with plots (matplotlib, embedded as PNG)."""

from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path

from shelftote.atomic import atomic_file
from shelftote.catalog import Catalog

from . import reference as ref


def _f(v, digits=1) -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"


def table_rows(result: dict, label: str) -> tuple[list[str], list[tuple[str, list]]]:
    """(column titles, [(row name, values)]): ours first, then the thesis's rows of the same table."""
    task, t = result["task"], result.get("table", {})
    if task == "segmentation":
        cols = ref.BREAKDOWN_COLUMNS
        rows = [(f"{label} (F)", [t[c].get("f_score") for c in cols])]
        rows += [(f"thesis: {k}", v) for k, v in ref.TABLE_2_1.items()]
        return [ref.COLUMN_TITLES[c] for c in cols], rows
    if task == "pose":
        cols = ref.BREAKDOWN_COLUMNS
        rows = [(f"{label} (rot.)", [t[c]["rot_acc"] for c in cols]),
                (f"{label} (trans.)", [t[c]["trans_acc"] for c in cols]),
                (f"{label} (rot., strict)", [t[c]["rot_acc_strict"] for c in cols]),
                (f"{label} (trans., strict)", [t[c]["trans_acc_strict"] for c in cols])]
        n = len(ref.TABLE_2_2_COLUMNS)
        rows += [(f"thesis: {k}", v + [None] * (len(cols) - n)) for k, v in ref.TABLE_2_2.items()]
        return [ref.COLUMN_TITLES[c] for c in cols], rows
    if task in ("suction", "grasp"):
        cols = ref.AFFORDANCE_COLUMNS
        rows = [(label, [result[c] for c in cols])]
        rows += [(f"thesis: {k}", v) for k, v in ref.TABLE_3_1[task].items()]
        return [ref.AFFORDANCE_TITLES[c] for c in cols], rows
    cols = ref.RECOGNITION_COLUMNS
    rows = [(label, [result.get(c) for c in cols]),
            (f"{label} (K vs N tuned on test, optimistic)", [result.get("kvn_optimistic"), None, None, None])]
    rows += [(f"thesis: {k}", v) for k, v in ref.TABLE_3_3.items()]
    return [ref.RECOGNITION_TITLES[c] for c in cols], rows


TITLES = {"segmentation": "Table 2.1-shaped: segmentation, mean % F-score (APC 2016 protocol)",
          "pose": "Table 2.2-shaped: % correct (rotation < 15 deg, translation < 5 cm)",
          "suction": "Table 3.1-shaped: suction precision (%)", "grasp": "Table 3.1-shaped: grasping precision (%)",
          "recognition": "Table 3.3-shaped: recognition, % top-1 accuracy"}


def print_table(result: dict, label: str, file=None) -> None:
    print_tables([(label, result)], file)


def print_tables(results: list[tuple[str, dict]], file=None) -> None:
    """One table for one or several methods of the same task: every method's rows, then the thesis's."""
    from rich.console import Console
    from rich.table import Table

    cols, rows = [], []
    for k, (label, result) in enumerate(results):
        cols, r = table_rows(result, label)
        rows += [row for row in r if not row[0].startswith("thesis")]
    rows += [row for row in table_rows(results[-1][1], results[-1][0])[1] if row[0].startswith("thesis")]
    result = results[0][1]
    tab = Table(title=TITLES[result["task"]], title_justify="left")
    tab.add_column("", no_wrap=True)
    for c in cols:
        tab.add_column(c, justify="right")
    for i, (name, vals) in enumerate(rows):
        style = "bold" if not name.startswith("thesis") else "dim"
        tab.add_row(name, *[_f(v) for v in vals], style=style)
    Console(file=file, width=max(100, 14 + 10 * len(cols))).print(tab)


def json_safe(o):
    """NaN and infinities as null (JSON has no NaN), dict keys as strings, tuples as lists."""
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {str(k): json_safe(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [json_safe(v) for v in o]
    return o


def write_json(path: Path, payload: dict) -> None:
    with atomic_file(path) as f:
        json.dump(json_safe(payload), f, indent=1, sort_keys=True)
        f.write("\n")


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode()


def plots(result: dict, label: str) -> list[tuple[str, str]]:
    """[(caption, base64 PNG)] for the task."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = []
    task = result["task"]
    if task in ("suction", "grasp"):
        fig, ax = plt.subplots(figsize=(6, 3.6))
        xs = [0, 1, 5, 10]
        ax.plot(xs, [result[c] for c in ref.AFFORDANCE_COLUMNS], "o-", lw=2.5, label=label)
        for k, v in ref.TABLE_3_1[task].items():
            ax.plot(xs, v, "--", alpha=0.6, label=f"thesis: {k}")
        ax.set_xticks(xs, ["Top-1", "1%", "5%", "10%"])
        ax.set_xlabel("confidence percentile")
        ax.set_ylabel("precision (%)")
        ax.set_ylim(0, 100)
        ax.legend(fontsize=8)
        out.append(("Precision vs confidence percentile", _png(fig)))
        plt.close(fig)
        return out
    if task in ("pose", "segmentation"):
        t = result["table"]
        key = "f_score" if task == "segmentation" else "rot_acc"
        groups = [("clutter", ["clutter_1_3", "clutter_4_5", "clutter_6"]),
                  ("occlusion", ["occl_lt5", "occl_5_30", "occl_gt30"])]
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), sharey=True)
        for ax, (name, cols) in zip(axes, groups):
            vals = [t[c].get(key) for c in cols]
            xs = range(len(cols))
            if task == "pose":
                ax.bar([x - 0.2 for x in xs], [_nz(v) for v in vals], 0.4, label="rotation")
                ax.bar([x + 0.2 for x in xs], [_nz(t[c]["trans_acc"]) for c in cols], 0.4, label="translation")
                ax.legend(fontsize=8)
            else:
                ax.bar(list(xs), [_nz(v) for v in vals], 0.6)
            for x, c in zip(xs, cols):
                if t[c].get(key) is None or not math.isfinite(t[c].get(key)):
                    ax.text(x, 2, "no data", ha="center", fontsize=8, color="#888")
            ax.set_xticks(list(xs), [ref.COLUMN_TITLES[c] for c in cols])
            ax.set_title(f"by {name}")
            ax.set_ylim(0, 100)
        axes[0].set_ylabel("% correct" if task == "pose" else "F-score (%)")
        out.append(("Accuracy by clutter and occlusion" if task == "pose" else "F-score by clutter and occlusion",
                    _png(fig)))
        plt.close(fig)
        per = result.get("per_object", {})
        if per:
            cat = Catalog()
            ids = sorted(per, key=int)
            fig, ax = plt.subplots(figsize=(9, 0.28 * len(ids) + 1))
            names = [cat.by_id(int(i)).name if 1 <= int(i) <= 39 else str(i) for i in ids]
            vals = [_nz(per[i].get(key)) for i in ids]
            ax.barh(names, vals, color="#4c72b0")
            ax.set_xlim(0, 100)
            ax.invert_yaxis()
            ax.set_xlabel("rotation % correct" if task == "pose" else "F-score (%)")
            out.append(("Per object", _png(fig)))
            plt.close(fig)
    if task == "recognition":
        fig, ax = plt.subplots(figsize=(6, 3.4))
        cols = ref.RECOGNITION_COLUMNS
        ax.bar(range(4), [_nz(result.get(c)) for c in cols], 0.5, label=label)
        best = ref.TABLE_3_3["two-stage K-net + N-net"]
        ax.plot(range(4), best, "k_", ms=30, mew=2, label="thesis: two-stage K-net + N-net")
        ax.set_xticks(range(4), [ref.RECOGNITION_TITLES[c] for c in cols])
        ax.set_ylim(0, 100)
        ax.legend(fontsize=8)
        out.append(("Top-1 accuracy", _png(fig)))
        plt.close(fig)
    return out


def _nz(v):
    return 0.0 if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def write_html(path: Path, result: dict, label: str, meta: dict) -> None:
    cols, rows = table_rows(result, label)
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = ""
    for name, vals in rows:
        cls = "thesis" if name.startswith("thesis") else "ours"
        body += f'<tr class="{cls}"><th>{html.escape(name)}</th>' + "".join(f"<td>{_f(v)}</td>" for v in vals) + "</tr>"
    figs = "".join(f'<figure><img src="data:image/png;base64,{b64}" alt="{html.escape(c)}"><figcaption>'
                   f"{html.escape(c)}</figcaption></figure>" for c, b64 in plots(result, label))
    extra = ""
    if result["task"] == "pose" and "bop" in result:
        b = result["bop"]
        extra = (f"<p>BOP: AR<sub>MSSD</sub> {_f(b['mssd_ar'], 3)}, AR<sub>MSPD</sub> {_f(b['mspd_ar'], 3)}, "
                 f"ADD-S recall at 0.1 d {_f(b['add_s_recall'], 3)}, ADD recall {_f(b['add_recall'], 3)}.</p>")
    if result["task"] == "segmentation":
        p = result["pixel"]
        extra = (f"<p>Pooled pixels: precision {_f(p['precision'])} %, recall {_f(p['recall'])} %, "
                 f"F {_f(p['f_score'])} %, IoU {_f(p['iou'])} %.</p>")
    meta_rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in meta.items())
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>shelftote eval: {html.escape(label)}</title>
<style>body{{font-family:system-ui,sans-serif;margin:2em;max-width:1200px;color:#222}}
table{{border-collapse:collapse;font-size:13px;margin:1em 0}}td,th{{padding:3px 8px;border-bottom:1px solid #ddd;text-align:right}}
tr th:first-child{{text-align:left}}tr.ours{{font-weight:600;background:#eef4ff}}tr.thesis{{color:#666}}
figure{{display:inline-block;margin:0.5em 1em 0.5em 0}}figcaption{{font-size:13px;color:#555}}
.meta td,.meta th{{text-align:left;font-weight:normal}}</style></head><body>
<h1>{html.escape(TITLES[result['task']])}</h1><p>Method <b>{html.escape(label)}</b>; thesis rows in grey.</p>
<table><tr><th></th>{head}</tr>{body}</table>{extra}{figs}
<h2>Run</h2><table class="meta">{meta_rows}</table></body></html>"""
    with atomic_file(path) as f:
        f.write(page)
