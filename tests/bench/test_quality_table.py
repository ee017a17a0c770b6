"""bench/quality_table.py pairs two runs' numbers only where both evals scored the same clips."""

import json
import sys

import pytest


def models(n_clips: int, pixel_voc: float, ranking_voc: float) -> dict:
    return {"ranking": {"voc": ranking_voc, "n_clips": n_clips}, "pixel": {"voc": pixel_voc, "n_clips": n_clips}}


def test_same_clips_needs_equal_counts_and_equal_pixel_scores(quality_table):
    a = models(28, 0.73, 0.9)
    assert quality_table.same_clips(a, models(28, 0.73, 0.5), "voc")  # another model, same clips
    # The test splits of two training shards can hold as many clips; the pixel baseline tells them apart.
    assert not quality_table.same_clips(a, models(28, 0.61, 0.9), "voc")
    assert not quality_table.same_clips(a, models(27, 0.73, 0.9), "voc")


def write_eval(run, pixel_voc: float, ranking_voc: float) -> None:
    (run / "eval").mkdir(parents=True)
    corner = models(12, pixel_voc, ranking_voc)
    (run / "eval" / "metrics.json").write_text(json.dumps({"by_seen_task_camera": {"seen/corner": corner}}))


def test_one_column_per_compare_run_and_other_clips_where_they_differ(quality_table, tmp_path, monkeypatch, capsys):
    for name, pixel, ranking in [("now", 0.79, 0.80), ("before", 0.79, 0.87), ("elsewhere", 0.61, 0.5)]:
        write_eval(tmp_path / name, pixel, ranking)
    argv = ["quality_table.py", str(tmp_path / "now"), "--name", "now", "--compare", str(tmp_path / "before"),
            "--compare-name", "before", "--compare", str(tmp_path / "elsewhere")]  # fmt: skip
    monkeypatch.setattr(sys, "argv", argv)
    quality_table.main()
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "| metric, clips | now: learned ‖ baselines | before: learned | elsewhere: learned | target |"
    row = next(ln for ln in lines if ln.startswith("| VOC, new episodes"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1].startswith("0.80") and "‖ 0.79" in cells[1]
    assert cells[2].startswith("0.87") and cells[3] == "other clips"
    assert len(lines[1].split("|")) == len(lines[0].split("|"))  # the separator has a cell per column


def test_more_names_than_compare_runs_is_refused(quality_table, tmp_path, monkeypatch):
    write_eval(tmp_path / "now", 0.79, 0.80)
    monkeypatch.setattr(sys, "argv", ["quality_table.py", str(tmp_path / "now"), "--compare-name", "x"])
    with pytest.raises(SystemExit):
        quality_table.main()


def test_a_run_without_eval_metrics_is_refused(quality_table, tmp_path, monkeypatch, capsys):
    write_eval(tmp_path / "now", 0.79, 0.80)
    monkeypatch.setattr(sys, "argv", ["quality_table.py", str(tmp_path / "now"), "--compare", str(tmp_path / "typo")])
    with pytest.raises(SystemExit):
        quality_table.main()
    assert "typo: no metrics.json in eval/, eval-hand/, eval-test/" in capsys.readouterr().err
