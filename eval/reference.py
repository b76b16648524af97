"""The thesis's numbers (Zeng, "Learning Visual Affordances for Robotic Manipulation"), as data; reports print
them beside ours. None = not legible in our copy of the thesis."""

from __future__ import annotations

BREAKDOWN_COLUMNS = ["all", "cptn", "office", "warehouse", "shelf", "tote", "clutter_1_3", "clutter_4_5",
                     "clutter_6", "occl_lt5", "occl_5_30", "occl_gt30", "deformable", "no_depth", "thin"]
COLUMN_TITLES = {"all": "all", "cptn": "cptn", "office": "office", "warehouse": "warehouse", "shelf": "shelf",
                 "tote": "tote", "clutter_1_3": "cltr 1-3", "clutter_4_5": "cltr 4-5", "clutter_6": "cltr 6+",
                 "occl_lt5": "occl <5%", "occl_5_30": "occl 5-30%", "occl_gt30": "occl 30%+",
                 "deformable": "deform.", "no_depth": "no depth", "thin": "thin"}

# Table 2.1: segmentation, mean % F-score
TABLE_2_1 = {
    "color": [45.5, 42.7, 46.8, 44.2, 47.7, 43.7, 53.0, 46.0, 42.2, 49.9, 41.4, 33.3, 54.0, 47.9, 41.7],
    "color+depth": [43.8, 41.5, 44.8, 42.6, 45.8, 41.9, 52.2, 43.5, 40.0, 47.5, 39.1, 32.6, 51.1, 47.7, 37.2],
    "depth": [37.1, 35.0, 38.6, 35.5, 39.8, 34.9, 45.5, 37.0, 33.5, 40.8, 33.2, 26.3, 44.1, 42.3, 29.1],
    "10% data": [20.4, 18.8, 19.5, 21.3, 21.7, 20.3, 36.0, 21.6, 18.0, 21.2, 25.5, 0.0, 41.9, 17.2, 33.3],
    "1% data": [8.0, 9.2, 7.2, 8.8, 15.8, 6.5, 17.3, 7.5, 6.0, 7.7, 8.3, 7.8, 10.1, 5.7, 3.5],
}

# Table 2.2: full vision system, % correct (rotation < 15 deg, translation < 5 cm); first six columns only
TABLE_2_2_COLUMNS = ["all", "cptn", "office", "warehouse", "shelf", "tote"]
TABLE_2_2 = {
    "Full (rot.)": [49.8, 62.9, 52.5, 47.1, 50.4, 49.3],
    "Full (trans.)": [66.1, 71.0, 66.3, 65.9, 63.4, 68.1],
    "5v-10v (rot.)": [44.0, 48.6, 50.9, 35.9, 50.9, 38.9],
    "5v-10v (trans.)": [58.4, 50.0, 63.7, 52.1, 61.0, 56.5],
    "1v-2v (rot.)": [38.9, 60.0, 41.1, 36.5, 45.0, 35.3],
    "1v-2v (trans.)": [52.5, 50.0, 56.3, 48.2, 53.8, 51.8],
    "conf-70 (rot.)": [58.3, 77.3, 65.0, 49.0, 64.2, 53.2],
    "conf-70 (trans.)": [84.5, 95.5, 84.7, 84.2, 82.6, 86.1],
    "conf-10 (rot.)": [55.0, 70.8, 57.0, 52.7, 54.9, 55.0],
    "conf-10 (trans.)": [76.5, 81.2, 76.7, 76.3, 73.4, 79.1],
    "no denoise (rot.)": [43.8, 45.6, 46.9, 40.6, 45.3, 42.7],
    "no denoise (trans.)": [61.7, 66.4, 61.9, 61.5, 60.4, 62.6],
    "no ICP+ (rot.)": [None, 60.8, 51.2, 46.7, 49.1, 48.8],
    "no ICP+ (trans.)": [63.0, 67.2, 63.2, 62.9, 59.7, 65.4],
    "gt seg (rot.)": [None, 74.4, 65.8, 60.9, 68.1, 60.1],
    "gt seg (trans.)": [88.1, 90.4, 85.7, 90.4, 86.9, 88.9],
}

# Table 3.1: affordance precision (%) at confidence percentiles
AFFORDANCE_COLUMNS = ["top1", "top1pct", "top5pct", "top10pct"]
AFFORDANCE_TITLES = {"top1": "Top-1", "top1pct": "Top 1%", "top5pct": "Top 5%", "top10pct": "Top 10%"}
TABLE_3_1 = {
    "suction": {"baseline": [35.2, 55.4, 46.7, 38.5], "Dex-Net 3.0": [69.3, 71.8, 62.5, 53.4],
                "ConvNet": [92.4, 83.4, 66.0, 52.0]},
    "grasp": {"baseline": [92.5, 90.7, 87.2, 73.8], "Dex-Net 2.0": [80.4, 87.5, 79.7, 76.9],
              "ConvNet": [96.7, 91.9, 87.6, 84.1]},
}

# Table 3.3: recognition, % top-1 accuracy
RECOGNITION_COLUMNS = ["kvn", "known", "novel", "mixed"]
RECOGNITION_TITLES = {"kvn": "K vs N", "known": "known", "novel": "novel", "mixed": "mixed"}
TABLE_3_3 = {
    "nearest neighbor": [69.2, 27.2, 52.6, 35.0], "Siamese": [70.3, 76.9, 68.2, 74.2],
    "two-stream": [70.8, 85.3, 75.1, 82.2], "two-stream + GE": [69.2, 64.3, 79.8, 69.0],
    "two-stream + GE + MP (N-net)": [69.2, 56.8, 82.1, 64.6], "N-net + AC (K-net)": [93.2, 99.7, 29.5, 78.1],
    "two-stage K-net + N-net": [93.2, 93.6, 77.5, 88.6],
}

# Tables 4.1-4.3: pushing for grasping, mean % completion / grasp success / action efficiency
PUSH_GRASP_COLUMNS = ["completion", "grasp_success", "action_efficiency"]
PUSH_GRASP_TITLES = {"completion": "completion", "grasp_success": "grasp success",
                     "action_efficiency": "action efficiency"}
TABLE_4_1 = {  # simulation, random arrangements of 30 objects
    "grasping-only": [90.9, 55.8, 55.8], "P+G reactive": [54.5, 59.4, 47.7], "VPG": [100.0, 67.7, 60.9],
}
TABLE_4_2 = {  # simulation, the 11 challenging arrangements
    "grasping-only": [40.6, 51.7, 51.7], "P+G reactive": [48.2, 59.0, 46.4], "VPG-myopic": [79.1, 74.3, 53.7],
    "VPG": [82.7, 77.2, 60.1],
}
TABLE_4_3 = {  # real robot, 7 challenging arrangements
    "grasping-only": [42.9, 43.5, 43.5], "VPG": [71.4, 83.3, 69.0],
}

# Tables 5.1, 5.2, 5.5: throwing (TossingBot), simulation, % per object set
THROW_COLUMNS = ["balls", "cubes", "rods", "hammers", "seen", "unseen"]
TABLE_5_1 = {  # throwing success
    "regression": [70.9, 48.8, 37.5, 32.8, 41.8, 28.4], "regression-PoP": [96.1, 73.5, 52.8, 47.8, 56.2, 35.0],
    "physics-only": [98.6, 83.5, 77.2, 70.4, 82.6, 50.0], "residual-physics": [99.6, 86.3, 86.4, 81.2, 88.6, 66.5],
}
TABLE_5_2 = {  # grasping success
    "regression": [99.4, 99.2, 89.0, 87.8, 95.6, 69.4], "regression-PoP": [99.2, 98.0, 89.8, 87.0, 96.4, 70.6],
    "physics-only": [99.4, 99.2, 87.6, 85.2, 96.6, 64.0], "residual-physics": [98.8, 99.2, 89.2, 84.8, 96.0, 74.6],
}
TABLE_5_5 = {  # throwing to unseen box locations: simulation, real
    "regression-PoP": [26.5, 32.7], "physics-only": [79.6, 62.2], "residual-physics": [87.2, 83.9],
}
