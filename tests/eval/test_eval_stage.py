import json

import numpy as np
import pytest
from factories import brightness_clips, write_frame_shards

from vidreward.pipeline.cli import main
from vidreward.pipeline.train import TrainConfig, run_train


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    clips = brightness_clips(12, 10, seed=1)
    ids = list(clips)
    labels = {c: ("a", "b", "c")[i % 3] for i, c in enumerate(ids)}
    splits = {c: ("validation" if i >= 6 else "train") for i, c in enumerate(ids)}
    shards = write_frame_shards(root / "shards", clips, labels, splits)
    run_train(TrainConfig(shards=shards, output=root / "run", steps=30, val_every=15, resolution=16, groups=8,
                          frames_per_group=4, num_workers=0, threads=1))  # fmt: skip
    return root, shards, clips


def test_eval_end_to_end(trained, capsys):
    root, shards, clips = trained
    out = root / "out"
    assert main(["eval", "--run", str(root / "run"), "--shards", str(shards), "--output", str(out),
                 "--counterfactuals", "2", "--rrd-clips", "2"]) == 0  # fmt: skip
    m = json.loads((out / "metrics.json").read_text())
    expected = {
        "ranking",
        "discriminator",
        "hold_r",
        "hold_c",
        "rank2reward",
        "pixel",
        "random_encoder",
        "imagenet_lite0",
    }
    assert set(m["models"]) == expected
    for v in m["models"].values():
        assert v["n_clips"] == 6 and v["n_counterfactuals"] == 6 * (2 + 1)  # one same-label peer each
        assert v["n_other_goal_pairs"] == 6
        assert -1 <= v["voc"] <= 1 and 0 <= v["cf_auroc"] <= 1 and 0 <= v["misorder_rate"] <= 1
        for key in ("voc", "voc_other_goal", "cf_auroc", "cf_auroc_same_label", "misorder_rate"):
            lo, hi = v[f"{key}_ci"]
            assert lo <= v[key] + 1e-9 and v[key] <= hi + 1e-9
    # Evaluating the validation split: the clips best.pt was picked on, and the report says so.
    assert m["selection_overlap_clips"] == 6 and any("selected on" in n for n in m["notes"])
    assert "WARNING" in (out / "report.md").read_text()
    assert m["split"] == "val" and set(m["by_task"]) == {"a", "b", "c"}
    # The pixel baseline: brightness ramps make it order frames well.
    assert m["models"]["pixel"]["voc"] > 0.9
    for f in ["reward_curves.rrd", "curves.png", "summary.png", "report.md"]:
        assert (out / f).stat().st_size > 0
    assert "| rank2reward |" in (out / "report.md").read_text()
    # Clips without the task's progress (any real video): no progress metric, no reference row, no column.
    assert m["models"]["pixel"]["progress_corr"] is None and "task_reward" not in m["models"]
    assert "progress_corr" not in (out / "report.md").read_text()
    assert "report.md" in capsys.readouterr().out


def test_rrd_holds_frames_and_curves(trained):
    import rerun.dataframe as rdf

    root, shards, clips = trained
    out = root / "out_rrd"
    assert main(["eval", "--run", str(root / "run"), "--shards", str(shards), "--output", str(out), "--models",
                 "hold_r", "--baselines", "pixel", "--rrd-clips", "1", "--counterfactuals", "1"]) == 0  # fmt: skip
    rec = rdf.load_recording(str(out / "reward_curves.rrd"))
    entities = {c.entity_path for c in rec.schema().component_columns()}
    clip = "clip06"  # first validation clip, sorted by id
    assert f"/clips/{clip}/frame" in entities
    assert f"/clips/{clip}/reward/hold_r/true_goal" in entities
    assert f"/clips/{clip}/reward/pixel/other_task_0" in entities
    assert f"/clips/{clip}/reward/pixel/same_task_0" in entities
    table = rec.view(index="frame", contents=f"/clips/{clip}/reward/pixel/true_goal").select().read_all().to_pandas()
    col = next(c for c in table.columns if c.endswith("Scalars:scalars"))
    logged = np.array([v[0] for v in table[col]])
    from vidreward.eval.baselines import PixelDistance

    expected = PixelDistance(16).reward(clips[clip], clips[clip][-1])  # the run's resolution
    assert len(logged) == 10
    np.testing.assert_allclose(logged, expected, atol=0.02)  # JPEG round trip in the shards
    assert logged[-1] == pytest.approx(0.0, abs=1e-6)  # the goal frame itself


def _with_progress(shards, out, progress_of):
    """A copy of ``shards`` whose manifest carries ``task_reward`` per clip, as render-demos writes it."""
    import shutil

    import pandas as pd

    shutil.copytree(shards, out)
    df = pd.read_parquet(out / "manifest.parquet")
    df["task_reward"] = [progress_of(cid, n) for cid, n in zip(df["clip_id"], df["num_frames"])]
    df.to_parquet(out / "manifest.parquet")
    return out


def test_progress_corr_and_the_task_reward_reference_row(trained, tmp_path):
    root, shards, _ = trained
    # Progress falling along every clip: every reward's progress_corr is minus its VOC, and the reference row
    # (the progress itself, goal-blind) has VOC -1, progress_corr 1 and chance cf metrics.
    prog = _with_progress(shards, tmp_path / "s", lambda cid, n: list(-np.arange(n, dtype=float)))
    out = tmp_path / "o"
    assert main(["eval", "--run", str(root / "run"), "--shards", str(prog), "--output", str(out), "--models",
                 "hold_r", "--baselines", "pixel", "--counterfactuals", "2"]) == 0  # fmt: skip
    m = json.loads((out / "metrics.json").read_text())
    assert set(m["models"]) == {"hold_r", "pixel", "task_reward"}
    ref = m["models"]["task_reward"]
    assert ref["voc"] == pytest.approx(-1.0) and ref["progress_corr"] == pytest.approx(1.0)
    assert ref["cf_auroc"] == pytest.approx(0.5) and ref["cf_auroc_same_label"] == pytest.approx(0.5)
    for name in ("hold_r", "pixel"):
        assert m["models"][name]["progress_corr"] == pytest.approx(-m["models"][name]["voc"])
    report = (out / "report.md").read_text()
    assert "| task_reward (privileged reference) |" in report and "progress_corr" in report
    # ✗ marks compare learned models with the baselines only, never with the privileged row.
    assert "task_reward (privileged reference) | -1.000" in report
    # One clip's progress of the wrong length: no reference row, the others still get progress_corr.
    first = None

    def short_one(cid, n):
        nonlocal first
        first = first or cid
        return list(np.arange(n - (cid == first), dtype=float))

    part = _with_progress(shards, tmp_path / "p", short_one)
    assert main(["eval", "--run", str(root / "run"), "--shards", str(part), "--output", str(tmp_path / "o2"),
                 "--split", "all", "--models", "hold_r", "--baselines", "pixel"]) == 0  # fmt: skip
    m2 = json.loads((tmp_path / "o2" / "metrics.json").read_text())
    assert "task_reward" not in m2["models"] and any("only 11 of 12 clips" in n for n in m2["notes"])
    assert np.isfinite(m2["models"]["pixel"]["progress_corr"])
    # A dataset that logs a constant reward (many real LeRobot datasets: 0 everywhere) carries no progress.
    flat = _with_progress(shards, tmp_path / "f", lambda cid, n: [0.0] * n)
    assert main(["eval", "--run", str(root / "run"), "--shards", str(flat), "--output", str(tmp_path / "o3"),
                 "--models", "hold_r", "--baselines", "pixel"]) == 0  # fmt: skip
    m3 = json.loads((tmp_path / "o3" / "metrics.json").read_text())
    assert "task_reward" not in m3["models"] and m3["models"]["pixel"]["progress_corr"] is None


def test_missing_run_and_shards_are_one_line_errors(trained, tmp_path, capsys):
    root, shards, _ = trained
    assert (
        main(["eval", "--run", str(tmp_path / "none"), "--shards", str(shards), "--output", str(tmp_path / "o")]) == 2
    )
    assert "run folder not found" in capsys.readouterr().err
    assert main(["eval", "--run", str(root / "run"), "--shards", str(tmp_path), "--output", str(tmp_path / "o")]) == 2
    assert "no manifest.parquet" in capsys.readouterr().err
    bad = tmp_path / "badrun" / "ranking"
    bad.mkdir(parents=True)
    (bad / "best.pt").write_bytes(b"not a checkpoint")
    assert (
        main(["eval", "--run", str(tmp_path / "badrun"), "--shards", str(shards), "--output", str(tmp_path / "o")]) == 2
    )
    assert "cannot load model ranking" in capsys.readouterr().err


def test_holdout_labels_evaluates_only_those(trained):
    root, shards, _ = trained
    out = root / "out_hold"
    assert main(["eval", "--run", str(root / "run"), "--shards", str(shards), "--output", str(out), "--split", "all",
                 "--holdout-labels", "a", "--models", "ranking", "--baselines", "pixel"]) == 0  # fmt: skip
    m = json.loads((out / "metrics.json").read_text())
    assert m["models"]["ranking"]["n_clips"] == 4 and set(m["by_task"]) == {"a"}


def test_rrd_blueprint_opens_on_frame_timeline_with_a_panel_per_model(trained):
    import rerun as rr

    from vidreward.eval.evaluate import EvalConfig, evaluate
    from vidreward.eval.report import write_rrd

    root, shards, _ = trained
    result = evaluate(EvalConfig(run=root / "run", shards=shards, output=root / "bp", models=["hold_r", "ranking"],
                                 baselines=["pixel"], counterfactuals=1))  # fmt: skip
    (root / "bp").mkdir()
    write_rrd(root / "bp" / "r.rrd", result, 1)
    import rerun.dataframe as rdf

    rec = rdf.load_recording(str(root / "bp" / "r.rrd"))
    names = {c.entity_path for c in rec.schema().component_columns() if c.component.endswith("names")}
    assert "/clips/clip06/reward/hold_r/true_goal" in names  # every series carries a model-qualified name
    assert rr.__version__.startswith("0.26")


def test_mixed_resolutions_and_portrait_clips(tmp_path):
    """Real data mixes sizes and aspect ratios: eval resizes every clip to the run's resolution first."""
    rng = np.random.default_rng(3)
    sizes = [(16, 16), (20, 36), (40, 24)]  # square, landscape, portrait (H, W)
    clips, labels, splits = {}, {}, {}
    for i in range(9):
        h, w = sizes[i % 3]
        ramp = np.linspace(20, 230, 8)[:, None, None, None]
        clips[f"m{i}"] = np.clip(ramp + rng.normal(0, 3, (8, h, w, 3)), 0, 255).astype(np.uint8)
        labels[f"m{i}"], splits[f"m{i}"] = "ab"[i % 2], "validation" if i >= 5 else "train"
    shards = write_frame_shards(tmp_path / "shards", clips, labels, splits)
    run_train(TrainConfig(shards=shards, output=tmp_path / "run", models=["hold_r"], steps=4, val_every=2,
                          resolution=16, groups=4, frames_per_group=4, num_workers=0, threads=1))  # fmt: skip
    out = tmp_path / "out"
    assert main(["eval", "--run", str(tmp_path / "run"), "--shards", str(shards), "--output", str(out), "--split",
                 "all", "--counterfactuals", "1", "--rrd-clips", "3"]) == 0  # fmt: skip
    m = json.loads((out / "metrics.json").read_text())
    assert m["resolution"] == 16 and m["models"]["hold_r"]["n_clips"] == 9
    assert m["models"]["pixel"]["voc"] > 0.9


def test_counterfactuals_never_share_the_source_video():
    import pandas as pd

    from vidreward.eval.evaluate import choose_counterfactuals

    # Two views of each of 4 episodes of task a and 2 of task b; an unlabelled clip.
    rows = [{"clip_id": f"{t}{e}-{v}", "class": t, "source_video": f"{t}{e}", "camera": v}
            for t, n in (("a", 4), ("b", 2)) for e in range(n) for v in ("c0", "c1")]  # fmt: skip
    rows.append({"clip_id": "u", "class": "", "source_video": "u", "camera": "c0"})
    df = pd.DataFrame(rows)
    for seed in range(5):
        for i, (other, same) in enumerate(choose_counterfactuals(df, 3, seed)):
            src, cls = df.loc[i, "source_video"], df.loc[i, "class"]
            if cls == "":
                assert other == [] and same == []
                continue
            assert all(df.loc[j, "source_video"] != src for j in other + same)
            assert all(df.loc[j, "class"] == cls for j in same) and all(df.loc[j, "class"] != cls for j in other)
            assert all(df.loc[j, "class"] != "" for j in other)
            assert all(df.loc[j, "camera"] == df.loc[i, "camera"] for j in same)  # same camera where possible
            assert len(same) == (3 if cls == "a" else 1)


def test_voc_other_goal_uses_another_episodes_last_frame(tmp_path):
    """Each class has two episodes, so the other-episode goal is known: voc_other_goal is the VOC of the
    pixel reward against that episode's last frame."""
    from vidreward.datasets import FrameShards
    from vidreward.eval.baselines import PixelDistance
    from vidreward.eval.evaluate import EvalConfig, evaluate
    from vidreward.eval.metrics import value_order_correlation

    rng = np.random.default_rng(5)
    clips, labels = {}, {}
    for i in range(4):  # classes a, a, b, b; b runs dark-to-bright, a bright-to-dark
        ramp = np.linspace(20, 230, 10)[:, None, None, None] * (1 if i >= 2 else -1) + (0 if i >= 2 else 250)
        clips[f"e{i}"] = np.clip(ramp + rng.normal(0, 8, (10, 16, 16, 3)), 0, 255).astype(np.uint8)
        labels[f"e{i}"] = "ab"[i // 2]
    shards = write_frame_shards(tmp_path / "shards", clips, labels)
    run_train(TrainConfig(shards=shards, output=tmp_path / "run", models=["hold_r"], steps=2, val_every=2,
                          resolution=16, groups=2, frames_per_group=2, num_workers=0, threads=1))  # fmt: skip
    res = evaluate(EvalConfig(run=tmp_path / "run", shards=shards, output=tmp_path / "o", split="all",
                              models=["hold_r"], baselines=["pixel"], counterfactuals=1))  # fmt: skip
    fs = FrameShards(shards)
    peer = {"e0": "e1", "e1": "e0", "e2": "e3", "e3": "e2"}
    expected = np.mean([value_order_correlation(PixelDistance(16).reward(fs.frames(c), fs.frames(peer[c])[-1]))
                        for c in clips])  # fmt: skip
    m = res["metrics"]["models"]["pixel"]
    assert m["voc_other_goal"] == pytest.approx(expected) and m["n_other_goal_pairs"] == 4


def test_unlabelled_split_is_voc_only(tmp_path):
    from vidreward.eval.evaluate import EvalConfig, evaluate

    clips = brightness_clips(4, 8, seed=2)
    shards = write_frame_shards(tmp_path / "shards", clips, {c: "t" for c in clips},
                                {c: "test" for c in clips}, columns={"class": {c: "" for c in clips}})  # fmt: skip
    train = write_frame_shards(tmp_path / "train", brightness_clips(5, 8, seed=3))
    run_train(TrainConfig(shards=train, output=tmp_path / "run", models=["hold_r"], steps=2, val_every=2,
                          resolution=16, groups=2, frames_per_group=2, num_workers=0, threads=1))  # fmt: skip
    res = evaluate(EvalConfig(run=tmp_path / "run", shards=shards, output=tmp_path / "o", split="test",
                              models=["hold_r"], baselines=["pixel"]))  # fmt: skip
    m = res["metrics"]["models"]["pixel"]
    assert m["voc"] > 0.9 and np.isnan(m["cf_auroc"]) and m["n_counterfactuals"] == 0
    assert any("voc only" in n for n in res["metrics"]["notes"])
    assert res["metrics"]["selection_overlap_clips"] == 0


def test_counterfactual_goals_share_the_pose_where_there_is_one():
    import pandas as pd

    from vidreward.eval.evaluate import choose_counterfactuals

    # Task a: 6 episodes over poses p0/p1 of one camera; task b: 2 episodes, one per pose.
    rows = [{"clip_id": f"a{e}", "class": "a", "source_video": f"a{e}", "camera": "c", "pose": f"c/p{e % 2}"}
            for e in range(6)] + [{"clip_id": f"b{e}", "class": "b", "source_video": f"b{e}", "camera": "c",
                                   "pose": f"c/p{e}"} for e in range(2)]  # fmt: skip
    df = pd.DataFrame(rows)
    for i, (other, same) in enumerate(choose_counterfactuals(df, 2, seed=1)):
        assert all(df.loc[j, "pose"] == df.loc[i, "pose"] for j in other)  # always one of the same pose here
        if df.loc[i, "class"] == "a":
            assert len(other) == 1 and len(same) == 2
            assert all(df.loc[j, "pose"] == df.loc[i, "pose"] for j in same)
        else:  # the only other b episode has the other pose: used, as there is no same-pose one
            assert len(other) == 2 and len(same) == 1 and df.loc[same[0], "pose"] != df.loc[i, "pose"]


def test_cross_view_voc_and_unseen_cameras(tmp_path):
    """Two synchronized views per episode: cross_view_voc scores frames of one view against the goal frame of
    the other view; the camera the run never trained on is marked unseen."""
    from vidreward.datasets import FrameShards
    from vidreward.eval.baselines import PixelDistance
    from vidreward.eval.evaluate import EvalConfig, evaluate
    from vidreward.eval.metrics import value_order_correlation

    rng = np.random.default_rng(7)
    clips, cols = {}, {"source_video": {}, "camera": {}}
    splits = {}
    for e in range(4):
        ramp = np.linspace(20, 230, 9)[:, None, None, None]
        for v, tint in (("c0", (1.0, 1.0, 1.0)), ("c1", (0.6, 0.9, 1.0))):
            cid = f"e{e}-{v}"
            clips[cid] = np.clip(ramp * np.array(tint) + rng.normal(0, 5, (9, 16, 16, 3)), 0, 255).astype(np.uint8)
            cols["source_video"][cid], cols["camera"][cid] = f"e{e}", v
            splits[cid] = "test" if e >= 2 else ("train" if v == "c0" else "unused")
    shards = write_frame_shards(tmp_path / "shards", clips, {c: "t" for c in clips}, splits, columns=cols)
    run_train(TrainConfig(shards=shards, output=tmp_path / "run", models=["hold_r"], steps=2, val_every=2,
                          resolution=16, groups=2, frames_per_group=2, num_workers=0, threads=1))  # fmt: skip
    res = evaluate(EvalConfig(run=tmp_path / "run", shards=shards, output=tmp_path / "o", split="test",
                              models=["hold_r"], baselines=["pixel"], counterfactuals=1))  # fmt: skip
    fs = FrameShards(shards)
    other = lambda c: c.replace("c0", "cX").replace("c1", "c0").replace("cX", "c1")
    test_ids = [c for c in clips if splits[c] == "test"]
    expected = np.mean([value_order_correlation(PixelDistance(16).reward(fs.frames(c), fs.frames(other(c))[-1]))
                        for c in test_ids])  # fmt: skip
    m = res["metrics"]
    assert m["models"]["pixel"]["cross_view_voc"] == pytest.approx(expected)
    assert m["models"]["pixel"]["n_cross_view_pairs"] == 4
    assert m["camera_seen_in_training"] == {"c0": True, "c1": False}
