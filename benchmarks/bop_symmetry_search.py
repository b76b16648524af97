"""Benchmark: the BOP errors MSSD and MSPD on dense evaluation models, computed over the whole symmetries x
vertices array (the straightforward way, as bop_toolkit's functions do per symmetry) against the pruned search of
`eval.pose_scoring._PoseCache` (symmetries ordered by a lower bound, pruned), in the same process, on the same
pairs, with the results compared to the bit.

The models are the APC 2016 catalogue's (the scans in ../shared/data meshed where present, else the procedural
stand-ins) subdivided as `bop.write_bop_extras` makes `models_eval/` (no edge longer than 1/40 of the diameter);
the objects with a continuous symmetry (315 discretised rotations, bop_toolkit's step) and some with discrete
ones. Pairs: an estimate within 3 degrees and 3 mm of its GT pose, and one at a random rotation.

    python benchmarks/bop_symmetry_search.py [--pairs 4] [--readme]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def whole(c, Re, te_, Rg, tg, K) -> tuple[float, float]:
    e_in_gt = ((c.pts @ Re.T + te_) - tg) @ Rg
    mssd = float(np.sqrt(((e_in_gt[None] - c.symmetric_points()) ** 2).sum(axis=2)).max(axis=1).min())
    pe_ = (c.pts @ Re.T + te_) @ K.T
    pe_ = pe_[:, :2] / pe_[:, 2:3]
    pg = (c.symmetric_points() @ Rg.T + tg) @ K.T
    pg = pg[..., :2] / pg[..., 2:3]
    return mssd, float(np.sqrt(((pe_[None] - pg) ** 2).sum(axis=2)).max(axis=1).min())


def main() -> None:
    import trimesh

    from eval import pose as pe
    from eval.pose_scoring import _PoseCache
    from shelftote.catalog import Catalog, apc16_to_bop_symmetries
    from shelftote.meshing import scan_mesh
    from shelftote.procedural import object_mesh

    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=4)
    ap.add_argument("--readme", action="store_true")
    a = ap.parse_args()
    shared = ROOT.parent / "shared" / "data" / "apc2016" / "models"
    catalog = Catalog(shared if shared.is_dir() else None)
    K = np.array([[615.0, 0, 320], [0, 615.0, 240], [0, 0, 1]])
    rng = np.random.default_rng(0)
    t_whole = t_pruned = 0.0
    n_pairs, equal, objects, verts = 0, True, [], []
    for obj in catalog:
        info = apc16_to_bop_symmetries(obj.symmetry)
        if not (info.get("symmetries_continuous") or info.get("symmetries_discrete")):
            continue
        mesh = (scan_mesh(obj.model_path) if obj.model_path is not None else object_mesh(obj)).copy()
        mesh.apply_scale(1000.0)  # mm, as models_eval
        diam = float(np.max(np.linalg.norm(mesh.bounding_box.vertices[:, None] - mesh.bounding_box.vertices[None], axis=2)))
        v, _ = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=diam / 40, max_iter=20)
        c = _PoseCache(np.asarray(v, np.float64), pe.symmetry_transformations({"diameter": diam, **info},
                                                                             pe.MAX_SYM_DISC_STEP))
        objects.append(obj.name)
        verts.append(len(v))
        for k in range(a.pairs):
            Rg = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
            near = k % 2 == 0
            Re = (Rotation.from_rotvec(np.deg2rad(3) * rng.normal(0, 0.6, 3)).as_matrix() @ Rg if near
                  else Rotation.random(random_state=rng.integers(1 << 30)).as_matrix())
            tg = np.array([0.0, 0.0, 700.0])
            te_ = tg + rng.normal(0, 2, 3)
            t0 = time.perf_counter()
            w = whole(c, Re, te_, Rg, tg, K)
            t1 = time.perf_counter()
            p = (c.mssd(Re, te_, Rg, tg), c.mspd(Re, te_, Rg, tg, K))
            t2 = time.perf_counter()
            t_whole += t1 - t0
            t_pruned += t2 - t1
            equal &= w == p
            n_pairs += 1
    r = {"objects": len(objects), "pairs": n_pairs, "vertices": [min(verts), max(verts)],
         "whole_s": round(t_whole, 2), "pruned_s": round(t_pruned, 2), "speedup": round(t_whole / t_pruned, 1),
         "equal_to_the_bit": bool(equal)}
    print(r)
    if a.readme:
        import readme

        readme.update("bop-symmetry-search", (
            f"BOP MSSD and MSPD on dense evaluation models (`python benchmarks/bop_symmetry_search.py --pairs "
            f"{a.pairs} --readme`: the {r['objects']} catalogue objects with symmetries, {verts and min(verts)}-"
            f"{verts and max(verts)} vertices after models_eval's subdivision, {r['pairs']} pairs near and far): "
            f"the whole symmetries x vertices array {r['whole_s']} s, the pruned search {r['pruned_s']} s "
            f"(x{r['speedup']}), the same floats on every pair: {'yes' if equal else 'NO'}."))


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
