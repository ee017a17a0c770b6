import json
import subprocess
import sys

import pytest
from conftest import REPO


def metrics(hold_r_voc: float, pixel_voc: float = 0.7) -> dict:
    models = {"hold_r": {"voc": hold_r_voc, "n_clips": 3}, "pixel": {"voc": pixel_voc, "n_clips": 3}}
    return {"by_seen_task_camera": {"seen/corner2": models}}


def test_seed_cells_get_a_mean_row_after_their_last_seed(transfer_table):
    cells = {"a-s0": metrics(0.5), "a-s1": metrics(0.9), "b-s0": metrics(0.2), "c": metrics(0.4)}
    cells["a-s0"]["by_seen_task_camera"]["seen/corner2"]["hold_c"] = {"voc": 0.3}  # one seed only: not averaged
    out = transfer_table.with_seed_means(cells)
    assert list(out) == ["a-s0", "a-s1", "a (mean of 2 seeds)", "b-s0", "c"]  # one seed: no mean row
    mean = out["a (mean of 2 seeds)"]["by_seen_task_camera"]["seen/corner2"]
    assert mean["hold_r"]["voc"] == pytest.approx(0.7) and mean["pixel"]["voc"] == pytest.approx(0.7)
    assert mean["hold_r"]["n_clips"] == 3 and "hold_c" not in mean


def test_table_marks_the_mean_against_the_baseline(tmp_path):
    for name, v in [("a-s0", 0.5), ("a-s1", 0.8)]:
        (tmp_path / name).mkdir()
        (tmp_path / name / "metrics.json").write_text(json.dumps(metrics(v)))
    out = subprocess.run([sys.executable, str(REPO / "bench" / "transfer_table.py"), str(tmp_path)],
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    row = next(line for line in out.splitlines() if line.startswith("| a (mean of 2 seeds)"))
    assert "| – / – / – / – | 0.65✗ / – / – / – |" in row  # ranking absent; hold_r 0.65 not above pixel 0.70
    assert "| a-s1 | – / – / – / – | 0.80 / – / – / – |" in out


def test_a_cell_without_a_baseline_is_marked_against_the_slices_baseline_row(tmp_path):
    full = metrics(0.75)
    full["by_seen_task_camera"]["seen/corner2"]["imagenet_lite0"] = {"voc": 0.8, "n_clips": 3}
    for name, m in [("new", full), ("old", metrics(0.78))]:  # "old" was evaluated before imagenet_lite0 existed
        (tmp_path / name).mkdir()
        (tmp_path / name / "metrics.json").write_text(json.dumps(m))
    out = subprocess.run([sys.executable, str(REPO / "bench" / "transfer_table.py"), str(tmp_path)],
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    assert "| old | – / – / – / – | 0.78✗ / – / – / – |" in out  # above pixel 0.70, not above imagenet's 0.80
    assert "| *imagenet_lite0* | 0.80 / – / – / – |" in out
