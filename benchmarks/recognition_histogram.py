"""The products set end to end, and a colour-histogram matcher on it (a floor any learned matcher must beat).

Generates the default `generators run products` set (all 39 objects, 2 workers) into a temporary folder,
prints its wall time and image count, then runs `shelftote eval --task recognition` with the matcher below
(this file is also a method file: its one class with a `task` is the method).
Run: python benchmarks/recognition_histogram.py"""

import cv2
import numpy as np


def hist(img):
    hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)
    fg = (hsv[..., 1] > 40) | (hsv[..., 2] < 200)  # skip the white page
    h = cv2.calcHist([hsv], [0, 1], fg.astype(np.uint8), [18, 4], [0, 180, 0, 256]).ravel()
    return h / max(h.sum(), 1)


class HistogramMatcher:
    """Hue-saturation histogram intersection with the best-matching view; novelty = minus the best match."""

    task = "recognition"

    def predict(self, episode):
        q = hist(episode["query"])
        scores = np.array([max(np.minimum(q, hist(v)).sum() for v in views) for views in episode["candidates"]])
        return scores, -scores.max()


def main() -> None:
    import json
    import sys
    import tempfile
    from pathlib import Path

    import shelftote

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "products"
        gen = shelftote.generate("products", out=out, workers=2)
        n_img = sum(1 for _ in out.rglob("*.png"))
        r = shelftote.evaluate("recognition", __file__, dataset=out).result
    res = {"objects": gen["objects"], "images": n_img, "generate_wall_s": round(gen["wall_s"], 1),
           "images_per_s": round(n_img / gen["wall_s"], 1),
           **{k: round(r[k], 1) for k in ("known", "novel", "mixed", "kvn")}}
    print(json.dumps(res))
    if "--readme" in sys.argv:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update("recognition-histogram", f"Products set (`python benchmarks/recognition_histogram.py --readme`): "
                      f"all {res['objects']} objects ({res['images']} images) generated in {res['generate_wall_s']} s "
                      f"with 2 workers; a colour-histogram matcher scores {res['known']} / {res['novel']} / "
                      f"{res['mixed']} % top-1 (known / novel / mixed), K vs N {res['kvn']}; chance is 5 %.")


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main, hard_exit=True)
