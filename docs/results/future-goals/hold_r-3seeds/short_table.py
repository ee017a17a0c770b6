"""The held-out and hand-view rows of bench/ensemble_table.py for a run whose test-split and sweep evals are absent."""
import sys
sys.path.insert(0, "bench")
import numpy as np
from ensemble_table import cell, load, markdown

R = sys.argv[1]
names = sys.argv[2].split(",")
ev, hand = load(f"{R}/eval"), load(f"{R}/eval-hand")
stc = ev["by_seen_task_camera"]
table = [
    ("VOC, new episodes of trained tasks, `corner`", [cell(stc["seen/corner"], n) for n in names]),
    ("`voc_other_goal`, same clips", [cell(stc["seen/corner"], n, "voc_other_goal") for n in names]),
    ("`cross_view_voc`, same episodes", [cell(stc["seen/corner"], n, "cross_view_voc") for n in names]),
    ("VOC, unseen camera `corner2`", [cell(stc["seen/corner2"], n) for n in names]),
    ("VOC, egocentric `gripperPOV`", [cell(stc["seen/gripperPOV"], n) for n in names]),
    ("VOC, unseen tasks (`corner`, `corner3`)", [cell(ev["by_seen_task"]["unseen"], n) for n in names]),
    ("VOC, held-out hand-carried views", [cell(hand["by_camera"]["hand"], n) for n in names]),
]
print(markdown(table, names))
