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
    expected = {"ranking", "discriminator", "hold_r", "hold_c", "rank2reward", "pixel", "random_encoder"}
    assert set(m["models"]) == expected
    for v in m["models"].values():
        assert v["n_clips"] == 6 and v["n_counterfactuals"] == 6 * (2 + 1)  # one same-label peer each
        assert -1 <= v["voc"] <= 1 and 0 <= v["cf_auroc"] <= 1 and 0 <= v["misorder_rate"] <= 1
    assert m["split"] == "val" and set(m["by_task"]) == {"a", "b", "c"}
    # The pixel baseline: brightness ramps make it order frames well.
    assert m["models"]["pixel"]["voc"] > 0.9
    for f in ["reward_curves.rrd", "curves.png", "summary.png", "report.md"]:
        assert (out / f).stat().st_size > 0
    assert "| rank2reward |" in (out / "report.md").read_text()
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
    assert f"/clips/{clip}/reward/pixel/counterfactual_0" in entities
    table = rec.view(index="frame", contents=f"/clips/{clip}/reward/pixel/true_goal").select().read_all().to_pandas()
    logged = np.array([v[0] for v in table.iloc[:, -1]])
    from vidreward.eval.baselines import PixelDistance

    expected = PixelDistance(64).reward(clips[clip], clips[clip][-1])
    assert len(logged) == 10
    np.testing.assert_allclose(logged, expected, atol=0.02)  # JPEG round trip in the shards
    assert logged[-1] == pytest.approx(0.0, abs=1e-6)  # the goal frame itself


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
