"""bench/view_sweep.py turns an eval's per-camera breakdown into VOC against azimuth, marked against the baselines."""

import json

import pandas as pd


def cam(ranking: float, pixel: float) -> dict:
    return {"ranking": {"voc": ranking, "n_clips": 7}, "pixel": {"voc": pixel, "n_clips": 7},
            "random_encoder": {"voc": 0.5, "n_clips": 7}}  # fmt: skip


def test_rows_per_orbit_and_named_camera_and_the_baseline_marks(sweep, tmp_path):
    metrics = {"by_camera": {"orbit000": cam(0.9, 0.7), "orbit147.5": cam(0.2, 0.7), "corner": cam(0.85, 0.8),
                             "corner2": cam(0.3, 0.72)}}  # fmt: skip
    rows = sweep.table(metrics, [0.0, 147.5], named={"corner": 42.3, "corner3": 146.3, "corner2": 148.4})
    assert [(r["camera"], r["azimuth"]) for r in rows if r["reward"] == "ranking"] == [
        ("orbit000", 0.0),
        ("orbit147.5", 147.5),
        ("corner", 42.3),
        ("corner2", 148.4),
    ]
    sweep.write_md(rows, tmp_path / "sweep.md", "cmd", {"corner": "yes", "corner2": "no"})
    lines = (tmp_path / "sweep.md").read_text().splitlines()
    row = {
        line.split(" | ")[0].strip("| "): line
        for line in lines
        if line.startswith("| orbit") or line.startswith("| corner")
    }
    assert "| 0.90 ‖ 0.70 | 0.50 |" in row["orbit000"]  # above pixel: no mark
    assert "| 0.20✗ ‖" in row["orbit147.5"] and "| corner2 | 148.4 | no |  | 7 | 0.30✗" in row["corner2"]
    views = pd.DataFrame({"azimuth": [10.0, 200.0], "elevation": [-20.0, -50.0]})
    sweep.plot(rows, views, tmp_path / "sweep.png", "t")
    assert (tmp_path / "sweep.png").stat().st_size > 10_000


def test_named_camera_azimuths_come_from_the_simulator_and_corner2_sits_in_the_excluded_band(sweep):
    """The named cameras' places on the orbit are read from Meta-World's model, not typed in: corner2 must be the
    centre of the band the random training views leave out (VIEW_RANGES), or the sweep would mislabel it."""
    from vidreward.datasets.metaworld_render import VIEW_RANGES

    az = sweep.named_azimuths()
    assert list(az) == ["corner", "corner3", "corner2"]
    lo, hi = VIEW_RANGES["azimuth_excluded"]
    assert abs(az["corner2"] - (lo + hi) / 2) < 1.0
    assert 30.0 < az["corner"] < 60.0 and lo < az["corner3"] < hi  # corner3 stands beside corner2, corner opposite


def test_training_views_are_the_distinct_random_poses_of_the_train_split(sweep, tmp_path):
    params = [{"azimuth": 10.0, "elevation": -20.0}, {"azimuth": 10.0, "elevation": -20.0},
              {"azimuth": 200.0, "elevation": -50.0}, {"azimuth": 300.0, "elevation": -30.0}, None]  # fmt: skip
    pd.DataFrame({"split": ["train", "train", "train", "test", "train"], "camera": ["random"] * 4 + ["corner"],
                  "pose": ["random/p0v0", "random/p0v0", "random/p1v0", "random/p2v0", "corner/p0"],
                  "view_params": [json.dumps(p) if p else None for p in params]}).to_parquet(tmp_path / "manifest.parquet")  # fmt: skip
    views = sweep.training_views(tmp_path)
    assert views.to_dict("list") == {"azimuth": [10.0, 200.0], "elevation": [-20.0, -50.0]}


def test_nearest_training_view_is_the_angle_between_viewing_directions(sweep):
    views = pd.DataFrame({"azimuth": [0.0, 90.0], "elevation": [0.0, -30.0]})
    assert abs(sweep.nearest_training_view(views, 20.0, 0.0) - 20.0) < 1e-6
    assert abs(sweep.nearest_training_view(views, 90.0, -60.0) - 30.0) < 1e-6
    assert abs(sweep.nearest_training_view(views, 350.0, 0.0) - 10.0) < 1e-6  # across 0/360


def test_a_manifest_without_free_views_marks_none(sweep, tmp_path):
    pd.DataFrame({"split": ["train"], "clip_id": ["a"]}).to_parquet(tmp_path / "manifest.parquet")
    assert sweep.training_views(tmp_path).empty
    rows = sweep.table({"by_camera": {"orbit000": cam(0.9, 0.7)}}, [0.0])
    sweep.plot(rows, sweep.training_views(tmp_path), tmp_path / "sweep.png", "t")
    assert (tmp_path / "sweep.png").exists()
