"""Reports: the thesis-shaped table in the terminal (ours beside the thesis's rows), results.json, and
report.html with plots (matplotlib, embedded as PNG). What a table holds is each task's (eval/tasks.py)."""

from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path

from shelftote.atomic import atomic_file

from . import reference as ref


def fmt(v, digits=1) -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"


def nz(v):
    return 0.0 if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def print_tables(task, results: list[tuple[str, dict]], file=None, width: int = 100,
                 thesis: bool = True) -> None:
    """One table for one or several methods of the same task: every method's rows, then (with `thesis`) the
    thesis's. Columns that do not fit `width` are left out, the report.html has them all."""
    from rich.console import Console
    from rich.table import Table

    cols, rows = [], []
    for label, result in results:
        cols, r = task.table(result, label)
        rows += [row for row in r if not row[0].startswith("thesis")]
    if thesis:
        rows += [row for row in task.table(results[-1][1], results[-1][0])[1] if row[0].startswith("thesis")]
    name_w = max(len(r[0]) for r in rows) + 2
    fit = max(1, (width - name_w) // 9)
    shown = cols[:fit]
    title = task.title + ("" if len(shown) == len(cols) else f" (first {len(shown)} of {len(cols)} columns; "
                                                               "all in report.html)")
    tab = Table(title=title, title_justify="left")
    tab.add_column("", no_wrap=True)
    for c in shown:
        tab.add_column(c, justify="right")
    for name, vals in rows:
        tab.add_row(name, *[fmt(v) for v in vals[: len(shown)]], style="dim" if name.startswith("thesis") else "bold")
    Console(file=file, width=width).print(tab)


def json_safe(o):
    """NaN and infinities as null (JSON has no NaN), dict keys as strings, tuples as lists, numpy scalars as
    Python numbers."""
    import numpy as np

    if isinstance(o, np.generic):
        o = o.item()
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


def plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot


def figure_png(fig) -> str:
    """A matplotlib figure as base64 PNG (and closed)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    plt().close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def breakdown_plots(result: dict, key: str, ylabel: str, per_object_label: str) -> list[tuple[str, str]]:
    """Bars by clutter and occlusion, and per object (pose and segmentation tables)."""
    from shelftote.catalog import Catalog

    out = []
    t = result["table"]
    pose = result["task"] == "pose"
    groups = [("clutter", ["clutter_1_3", "clutter_4_5", "clutter_6"]),
              ("occlusion", ["occl_lt5", "occl_5_30", "occl_gt30"])]
    fig, axes = plt().subplots(1, 2, figsize=(9, 3.4), sharey=True)
    for ax, (name, cols) in zip(axes, groups):
        vals = [t[c].get(key) for c in cols]
        xs = range(len(cols))
        if pose:
            ax.bar([x - 0.2 for x in xs], [nz(v) for v in vals], 0.4, label="rotation")
            ax.bar([x + 0.2 for x in xs], [nz(t[c]["trans_acc"]) for c in cols], 0.4, label="translation")
            ax.legend(fontsize=8)
        else:
            ax.bar(list(xs), [nz(v) for v in vals], 0.6)
        for x, c in zip(xs, cols):
            if t[c].get(key) is None or not math.isfinite(t[c].get(key)):
                ax.text(x, 2, "no data", ha="center", fontsize=8, color="#888")
        ax.set_xticks(list(xs), [ref.COLUMN_TITLES[c] for c in cols])
        ax.set_title(f"by {name}")
        ax.set_ylim(0, 100)
    axes[0].set_ylabel(ylabel)
    out.append(("Accuracy by clutter and occlusion" if pose else "F-score by clutter and occlusion", figure_png(fig)))
    per = result.get("per_object", {})
    if per:
        cat = Catalog()
        ids = sorted(per, key=int)
        fig, ax = plt().subplots(figsize=(9, 0.28 * len(ids) + 1))
        names = [cat.by_id(int(i)).name if 1 <= int(i) <= len(cat) else str(i) for i in ids]
        ax.barh(names, [nz(per[i].get(key)) for i in ids], color="#4c72b0")
        ax.set_xlim(0, 100)
        ax.invert_yaxis()
        ax.set_xlabel(per_object_label)
        out.append(("Per object", figure_png(fig)))
    return out


def write_html(path: Path, task, result: dict, label: str, meta: dict) -> None:
    cols, rows = task.table(result, label)
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = ""
    for name, vals in rows:
        cls = "thesis" if name.startswith("thesis") else "ours"
        body += f'<tr class="{cls}"><th>{html.escape(name)}</th>' + "".join(f"<td>{fmt(v)}</td>" for v in vals) + "</tr>"
    figs = "".join(f'<figure><img src="data:image/png;base64,{b64}" alt="{html.escape(c)}"><figcaption>'
                   f"{html.escape(c)}</figcaption></figure>" for c, b64 in task.plots(result, label))
    extra = task.html_extra(result)
    meta_rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in meta.items())
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>shelftote eval: {html.escape(label)}</title>
<style>body{{font-family:system-ui,sans-serif;margin:2em;max-width:1200px;color:#222}}
table{{border-collapse:collapse;font-size:13px;margin:1em 0}}td,th{{padding:3px 8px;border-bottom:1px solid #ddd;text-align:right}}
tr th:first-child{{text-align:left}}tr.ours{{font-weight:600;background:#eef4ff}}tr.thesis{{color:#666}}
figure{{display:inline-block;margin:0.5em 1em 0.5em 0}}figcaption{{font-size:13px;color:#555}}
.meta td,.meta th{{text-align:left;font-weight:normal}}</style></head><body>
<h1>{html.escape(task.title)}</h1><p>Method <b>{html.escape(label)}</b>; thesis rows in grey.</p>
<table><tr><th></th>{head}</tr>{body}</table>{extra}{figs}
<h2>Run</h2><table class="meta">{meta_rows}</table></body></html>"""
    with atomic_file(path) as f:
        f.write(page)
