"""Benchmark (issues 7, 34): Table 3.3 on a products set for every recognition network, from scratch and on the
ImageNet-pretrained trunk side by side, the thesis's numbers beside them, whether its directions hold, and the
time per episode.

    generators run products --out products --seed 7 --observed 40 --workers 2
    shelftote train recognition --data products --epochs 30 --width 16
    shelftote train recognition --data products --epochs 30 --trunk efficientnet-lite0
    python benchmarks/recognition_nets.py --data products --readme

Prints one JSON object: per method, known / novel / mixed top-1 and K vs N (threshold chosen on validation, and
the optimistic one tuned on test), and seconds per episode (a 1-vs-20 episode, 6 product views per candidate;
product-image embeddings are cached across episodes, as a picking system would compute them once). A trunk whose
checkpoint cannot be loaded (no extra installed, none trained) is left out and named."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval import methods  # noqa: E402
from eval.recognition import accuracies, choose_threshold, kvn_accuracy, top1_correct  # noqa: E402
from shelftote.episodes import episode_inputs  # noqa: E402
from shelftote.errors import InputError  # noqa: E402

VARIANTS = ["recog-nn", "recog-siamese", "recog-two-stream", "recog-two-stream-ge", "recog-n-net", "recog-k-net",
            "recog-two-stage"]
TRUNKS = {"from scratch": "", "ImageNet-pretrained (EfficientNet-Lite0, frozen)": "-pretrained"}
# Table 3.3 of the thesis (K vs N, known, novel, mixed), ../shared/docs/REFERENCE.md
THESIS = {"recog-nn": (69.2, 27.2, 52.6, 35.0), "recog-siamese": (70.3, 76.9, 68.2, 74.2),
          "recog-two-stream": (70.8, 85.3, 75.1, 82.2), "recog-two-stream-ge": (69.2, 64.3, 79.8, 69.0),
          "recog-n-net": (69.2, 56.8, 82.1, 64.6), "recog-k-net": (93.2, 99.7, 29.5, 78.1),
          "recog-two-stage": (93.2, 93.6, 77.5, 88.6)}


def score(m, inputs: dict) -> dict:
    res, t_all, n_all = {}, 0.0, 0
    for split in ("val", "test"):
        S, N, A, K = [], [], [], []
        for e, ep in inputs[split]:
            t = time.perf_counter()
            s, nov = m.predict(ep)
            t_all += time.perf_counter() - t
            n_all += 1
            S.append(np.asarray(s)), N.append(nov), A.append(e["answer_index"]), K.append(e["query_known"])
        res[split] = (np.array(S), np.array(N), np.array(A), np.array(K, bool))
    S, N, A, K = res["test"]
    acc = accuracies(top1_correct(S, A), K)
    thr = choose_threshold(res["val"][1], res["val"][3])
    return {"known": round(acc["known"], 1), "novel": round(acc["novel"], 1), "mixed": round(acc["mixed"], 1),
            "n_known": acc["n_known"], "n_novel": acc["n_novel"],
            "kvn": round(kvn_accuracy(N, K, thr), 1),
            "kvn_optimistic": round(kvn_accuracy(N, K, choose_threshold(N, K)), 1),
            "s_per_episode": round(t_all / max(n_all, 1), 4), "test_episodes": len(A)}


def directions(r: dict, suffix: str) -> list[str]:
    """The thesis's directions on one trunk's rows: two-stage best on mixed; K-net and N-net above the nearest
    neighbour on novel; each with both rates, their episodes and the difference in standard errors."""
    from evaluations import standard_errors, verdict

    def vs(a: str, b: str, col: str) -> str:
        ra, rb = r[a + suffix], r[b + suffix]
        n = "n_novel" if col == "novel" else None
        na = ra[n] if n else ra["test_episodes"]
        nb = rb[n] if n else rb["test_episodes"]
        pa, pb = ra[col] / 100, rb[col] / 100
        rel = {"yes": "above", "tied": "tied with", "no": "not above"}[verdict(pa, pb)]
        return (f"{a} {rel} {b} on {col}: {100 * pa:.1f} against {100 * pb:.1f} "
                f"over {na} and {nb} episodes, {standard_errors(pa, na, pb, nb)}")

    others = [v for v in VARIANTS if v != "recog-two-stage"]
    best = max(others, key=lambda v: r[v + suffix]["mixed"])
    return [f"two-stage best on mixed: {verdict(r['recog-two-stage' + suffix]['mixed'], r[best + suffix]['mixed'])} "
            f"({vs('recog-two-stage', best, 'mixed')})",
            vs("recog-k-net", "recog-nn", "novel"), vs("recog-n-net", "recog-nn", "novel")]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--readme", action="store_true", help="write the table into its docs block")
    a = ap.parse_args()
    inputs = dict(zip(("val", "test"), ([*episode_inputs(a.data, (sp,))] for sp in ("val", "test"))))  # read once
    out, skipped = {}, {}
    for trunk, suffix in TRUNKS.items():
        try:
            for name in VARIANTS:
                out[name + suffix] = score(methods.load(name + suffix, "recognition"), inputs)
        except InputError as e:
            skipped[trunk] = str(e)
            for name in VARIANTS:
                out.pop(name + suffix, None)
    print(json.dumps({"results": out, "left_out": skipped}, indent=1))
    if a.readme:
        import readme

        from shelftote.hashing import tree_sha256

        fmt = lambda v: "—" if v is None else f"{v:.1f}"  # noqa: E731
        rows = ["| method | trunk | K vs N | known | novel | mixed | thesis (K vs N / known / novel / mixed) |",
                "|---|---|---|---|---|---|---|"]
        checks = []
        for trunk, suffix in TRUNKS.items():
            if trunk in skipped:
                continue
            for n in VARIANTS:
                r = out[n + suffix]
                rows.append(f"| {n}{suffix} | {trunk.split(' (')[0]} | {fmt(r['kvn'])} | {fmt(r['known'])} | "
                            f"{fmt(r['novel'])} | {fmt(r['mixed'])} | {' / '.join(map(fmt, THESIS[n]))} |")
            checks.append(f"- {trunk}: " + "; ".join(directions(out, suffix)) + ".")
        first = next(iter(out.values()))
        per_ep = max(r["s_per_episode"] for r in out.values())
        block = (f"Table 3.3 on a products set (sha256 {tree_sha256(a.data)['sha256'][:12]}, `generators run products "
                 f"--seed 7 --observed 40`: 26 known and 13 novel objects), {first['test_episodes']} test episodes "
                 f"({first['n_known']} known and {first['n_novel']} novel queries), the shipped reference networks "
                 "(`python benchmarks/recognition_nets.py --data products --readme`; at most "
                 f"{per_ep:.3f} s per episode). K vs N uses the threshold chosen on the validation episodes.\n\n"
                 + "\n".join(rows) + "\n\nThe thesis's directions:\n" + "\n".join(checks)
                 + ("\n\nLeft out: " + "; ".join(f"{k}: {v}" for k, v in skipped.items()) if skipped else ""))
        readme.update("recognition-nets", block)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
