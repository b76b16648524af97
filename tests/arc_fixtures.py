"""Fixture trees in the original ARC 2017 layouts: the image-matching set (class folders, list files, 1-vs-20
candidate rows) and the parallel-jaw grasping set (heightmaps, `.good.txt` / `.bad.txt` grasp endpoints)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shelftote import images


def matching_tree(root: Path, n_known: int = 10, n_novel: int = 10, n_train_only: int = 2,
                  per_class: int = 2, seed: int = 0) -> dict:
    """`root/data/...` as image-matching-dataset.zip unpacks. Each class is a flat colour; observed images are
    640x480 with the object in the crop window on a grey backdrop; product images are 120x120 on white. Test
    classes are numbered in folder order; known ones share their (differently cased) name with a training
    class. Every test image's candidates are all 20 test classes, in a random order."""
    rng = np.random.default_rng(seed)
    data = root / "data"
    known = [f"Known_Item_{k:02d}" for k in range(n_known)]
    novel = [f"novel_item_{k:02d}" for k in range(n_novel)]
    train_only = [f"Train_Only_{k}" for k in range(n_train_only)]
    test_classes = sorted(known + novel, key=lambda n: n.encode())
    train_classes = sorted([k.lower() for k in known] + train_only, key=lambda n: n.encode())
    color = {c.lower(): rng.integers(30, 225, 3) for c in test_classes + train_classes}

    def observed(c):
        img = np.full((480, 640, 3), 90, np.uint8)
        img[100:350, 200:450] = color[c.lower()] + rng.integers(-10, 10, 3)
        return img

    def product(c):
        img = np.full((120, 120, 3), 255, np.uint8)
        img[20:100, 20:100] = color[c.lower()]
        return img

    lists = {k: [] for k in ("test-imgs", "test-labels", "test-product-imgs", "test-product-labels", "train-imgs",
                             "train-labels", "train-product-imgs", "train-product-labels", "test-other-objects-list")}
    for i, c in enumerate(test_classes, start=1):
        (data / "test-item-data" / c).mkdir(parents=True)
        for k in range(2):
            rel = f"data/test-item-data/{c}/{c}_Product_{k}.png"
            images.write_color(root / rel, product(c))
            lists["test-product-imgs"].append(rel)
            lists["test-product-labels"].append(str(i))
        (data / "test-imgs").mkdir(exist_ok=True)
        for k in range(per_class):
            rel = f"data/test-imgs/{c}-{k}.png"
            images.write_color(root / rel, observed(c))
            lists["test-imgs"].append(rel)
            lists["test-labels"].append(str(i))
            lists["test-other-objects-list"].append(" ".join(str(x) for x in rng.permutation(len(test_classes)) + 1))
    for i, c in enumerate(train_classes, start=1):
        (data / "train-imgs" / c).mkdir(parents=True)
        for k in range(3):
            rel = f"data/train-imgs/{c}/{k}.png"
            images.write_color(root / rel, observed(c))
            lists["train-imgs"].append(rel)
            lists["train-labels"].append(str(i))
        rel = f"data/train-imgs/{c}/product.png"
        images.write_color(root / rel, product(c))
        lists["train-product-imgs"].append(rel)
        lists["train-product-labels"].append(str(i))
    for name, lines in lists.items():
        (data / f"{name}.txt").write_text("\n".join(lines) + "\n")
    return {"test_classes": test_classes, "train_classes": train_classes, "known": known, "novel": novel}


def parallel_jaw_tree(root: Path, n: int = 5, seed: int = 0) -> dict:
    """parallel-jaw-grasping-dataset.zip's layout: heightmap-color/, heightmap-depth/ (224x320), label/NAME.good.txt
    and NAME.bad.txt (x1 y1 x2 y2 per line, 1-based pixels), test-split.txt (every fifth, as the original) and
    train-split.txt. Each heightmap holds a few boxes; good grasps cross a box's short side, bad ones miss it."""
    rng = np.random.default_rng(seed)
    names = [f"{k:06d}" for k in range(n)]
    for sub in ("heightmap-color", "heightmap-depth", "label"):
        (root / sub).mkdir(parents=True)
    grasps = {}
    for name in names:
        color = np.full((224, 320, 3), 60, np.uint8)
        height = np.zeros((224, 320), np.float32)
        good, bad = [], []
        for _ in range(3):
            cy, cx = rng.integers(40, 184), rng.integers(40, 280)
            color[cy - 10:cy + 10, cx - 25:cx + 25] = rng.integers(100, 250, 3)
            height[cy - 10:cy + 10, cx - 25:cx + 25] = 0.05
            good.append((cx + 1, cy - 14 + 1, cx + 1, cy + 14 + 1))  # across the short side, 1-based
            bad.append((cx - 40 + 1, cy + 1, cx - 30 + 1, cy + 20 + 1))
        images.write_color(root / "heightmap-color" / f"{name}.png", color)
        images.write_png(root / "heightmap-depth" / f"{name}.png", images.encode_deci_mm(height))
        (root / "label" / f"{name}.good.txt").write_text("".join(f"{a} {b} {c} {d}\n" for a, b, c, d in good))
        (root / "label" / f"{name}.bad.txt").write_text("".join(f"{a} {b} {c} {d}\n" for a, b, c, d in bad))
        grasps[name] = (good, bad)
    test = [nm for k, nm in enumerate(names, start=1) if k % 5 == 0]
    (root / "test-split.txt").write_text("\n".join(test) + "\n")
    (root / "train-split.txt").write_text("\n".join(nm for nm in names if nm not in test) + "\n")
    return {"names": names, "test": test, "grasps": grasps}


def tiny_suction_tree(root: Path) -> Path:
    """A 2-image ARC-layout suction folder (48x64): a bright square whose centre pixel (24, 34) is labelled
    positive in image s0 and negative in s1, everything else unlabelled."""
    import cv2

    for sub in ("color-input", "depth-input", "color-background", "depth-background", "camera-intrinsics", "label"):
        (root / sub).mkdir(parents=True)
    for k in range(2):
        color = np.zeros((48, 64, 3), np.uint8)
        color[20:28, 30:38] = 255  # a bright square, labelled positive in image 0 and negative in image 1
        cv2.imwrite(str(root / "color-input" / f"s{k}.png"), color)
        cv2.imwrite(str(root / "color-background" / f"s{k}.png"), np.zeros_like(color))
        for sub in ("depth-input", "depth-background"):
            cv2.imwrite(str(root / sub / f"s{k}.png"), np.full((48, 64), 8000, np.uint16))
        (root / "camera-intrinsics" / f"s{k}.txt").write_text("600 0 32\n0 600 24\n0 0 1\n")
        lab = np.full((48, 64), 255, np.uint8)
        lab[24, 34] = 128 if k == 0 else 0
        cv2.imwrite(str(root / "label" / f"s{k}.png"), lab)
    return root
