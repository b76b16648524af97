"""Benchmark (issue 7): the recognition networks on a products set, Table 3.3-shaped, with the time per episode.

    generators run products --out prod --seed 7 --observed 40 --workers 2
    shelftote train recognition --data prod --epochs 30
    python benchmarks/recognition_nets.py --data prod

Prints one JSON object: per method, known / novel / mixed top-1 and K vs N (threshold chosen on validation, and
the optimistic one tuned on test), and seconds per episode (a 1-vs-20 episode, 6 product views per candidate;
product-image embeddings are cached across episodes, as a picking system would compute them once)."""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from eval import methods
from eval.recognition import accuracies, choose_threshold, kvn_accuracy, top1_correct
from shelftote.episodes import episode_inputs

VARIANTS = ["recog-nn", "recog-siamese", "recog-two-stream", "recog-two-stream-ge", "recog-n-net", "recog-k-net",
            "recog-two-stage"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--readme", action="store_true", help="write the table into README.md")
    a = ap.parse_args()
    inputs = dict(zip(("val", "test"), ([*episode_inputs(a.data, (sp,))] for sp in ("val", "test"))))  # read once
    out = {}
    for name in VARIANTS:
        m = methods.load(name, "recognition")
        res = {}
        t_all, n_all = 0.0, 0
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
        out[name] = {"known": round(acc["known"], 1), "novel": round(acc["novel"], 1), "mixed": round(acc["mixed"], 1),
                     "kvn": round(kvn_accuracy(N, K, thr), 1),
                     "kvn_optimistic": round(kvn_accuracy(N, K, choose_threshold(N, K)), 1),
                     "s_per_episode": round(t_all / max(n_all, 1), 4), "test_episodes": len(A)}
    print(json.dumps(out, indent=1))
    if a.readme:
        import sys
        from pathlib import Path

        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        rows = ["| method | K vs N | K vs N (tuned on test, optimistic) | known | novel | mixed |",
                "|---|---|---|---|---|---|"]
        rows += [f"| {n} | {r['kvn']} | {r['kvn_optimistic']} | {r['known']} | {r['novel']} | {r['mixed']} |"
                 for n, r in out.items()]
        n_test = next(iter(out.values()))["test_episodes"]
        readme.update("recognition-nets", f"Recognition networks on `{Path(a.data).name}`, {n_test} test episodes "
                      "(`python benchmarks/recognition_nets.py --data DIR --readme`, after `shelftote train "
                      "recognition --data DIR`):\n\n" + "\n".join(rows))


if __name__ == "__main__":
    main()
