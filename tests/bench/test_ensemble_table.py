"""bench/ensemble_table.py sets another run's models beside this run's only on the same clips."""

import json
import math
import sys


def group(pixel: float, hold_r: float) -> dict:
    return {"pixel": {"voc": pixel}, "hold_r": {"voc": hold_r}}


def write(folder, metrics: dict) -> None:
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text(json.dumps(metrics))


def evals(pixel_corner2: float, hold_r: float) -> dict:
    return {
        "by_seen_task_camera": {"seen/corner": group(0.79, hold_r), "seen/corner2": group(pixel_corner2, hold_r - 0.1),
                                "seen/gripperPOV": group(0.66, 0.5)},
        "by_seen_task": {"unseen": group(0.9, 0.8)},
    }  # fmt: skip


def test_merge_prefixes_models_and_leaves_other_clips_empty(ensemble_table):
    mine, other = evals(0.72, 0.9), evals(0.61, 0.7)  # corner2: the pixel baseline disagrees, so other clips
    merged = ensemble_table.merge(mine, other, "b")
    stc = merged["by_seen_task_camera"]
    assert stc["seen/corner"]["b:hold_r"] == {"voc": 0.7} and stc["seen/corner"]["hold_r"] == {"voc": 0.9}
    assert "b:hold_r" not in stc["seen/corner2"]
    assert merged["by_seen_task"]["unseen"]["b:pixel"] == {"voc": 0.9}
    assert "b:hold_r" not in mine["by_seen_task_camera"]["seen/corner"]  # the inputs are not changed


def test_run_columns_and_missing_files(ensemble_table, tmp_path, monkeypatch, capsys):
    write(tmp_path / "a" / "eval", evals(0.72, 0.9))
    write(tmp_path / "a" / "hand", {"by_camera": {"hand": group(0.73, 0.8)}})
    write(tmp_path / "b" / "eval", evals(0.72, 0.6))  # no eval-hand, eval-test or sweep
    argv = ["ensemble_table.py", "--eval", str(tmp_path / "a" / "eval"), "--hand", str(tmp_path / "a" / "hand"),
            "--run", f"b={tmp_path / 'b'}", "--models", "hold_r,b:hold_r,pixel"]  # fmt: skip
    monkeypatch.setattr(sys, "argv", argv)
    ensemble_table.main()
    rows = {ln.split("|")[1].strip(): [c.strip() for c in ln.strip("|").split("|")[1:]]
            for ln in capsys.readouterr().out.splitlines()[2:]}  # fmt: skip
    assert rows["VOC, new episodes of trained tasks, `corner`"] == ["0.90", "0.60", "0.79"]
    assert rows["VOC, unseen camera `corner2`"] == ["0.80", "0.50", "0.72"]
    assert rows["VOC, held-out hand-carried views"] == ["0.80", "–", "0.73"]
    assert rows["VOC, test split of the training shards"] == ["–", "–", "–"]
    assert math.isnan(ensemble_table.rows({"by_seen_task_camera": evals(0.7, 0.9)["by_seen_task_camera"],
                                            "by_seen_task": {"unseen": {}}}, {}, {}, {}, ["hold_r"])[-1][1][0])  # fmt: skip


def test_missing_evals_are_refused_in_one_line(ensemble_table, tmp_path, monkeypatch, capsys):
    import pytest

    write(tmp_path / "a" / "eval", evals(0.72, 0.9))
    write(tmp_path / "a" / "hand", {"by_camera": {"hand": group(0.73, 0.8)}})
    base = ["ensemble_table.py", "--eval", str(tmp_path / "a" / "eval"), "--hand", str(tmp_path / "a" / "hand"),
            "--models", "hold_r"]  # fmt: skip
    for extra, match in ((["--sweep", str(tmp_path / "nowhere")], "no metrics.json in"),
                         (["--run", f"b={tmp_path / 'empty'}"], "no eval, eval-hand, eval-test, sweep folder"),
                         (["--run", "b"], "wants NAME=DIR")):  # fmt: skip
        monkeypatch.setattr(sys, "argv", base + extra)
        with pytest.raises(SystemExit):
            ensemble_table.main()
        assert match in capsys.readouterr().err
