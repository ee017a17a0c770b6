import csv
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch
import yaml
from factories import brightness_clips, write_frame_shards

from vidreward.eval.metrics import mean_voc
from vidreward.models import ModelConfig, build_model, load_reward
from vidreward.nn import WeightEMA
from vidreward.pipeline.train import TrainConfig, TrainingDiverged, native_bf16, run_train

TINY = dict(resolution=16, groups=8, frames_per_group=4, num_workers=0, threads=1)


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    root = tmp_path_factory.mktemp("shards")
    clips = brightness_clips(10, 12)
    labels = {c: ("a" if i % 2 else "b") for i, c in enumerate(clips)}
    splits = {c: ("validation" if i >= 8 else "train") for i, c in enumerate(clips)}
    return write_frame_shards(root, clips, labels, splits), clips


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("precision", ["fp32", "bf16"])
def test_ranking_learns_brightness_order(shards, tmp_path, precision):
    root, clips = shards
    run_train(TrainConfig(shards=root, output=tmp_path / "run", models=["ranking"], steps=300, val_every=100,
                          precision=precision, **TINY))  # fmt: skip
    rm = load_reward(tmp_path / "run" / "ranking")
    curves = [rm.reward(clips[c], clips[c][-1]) for c in ["clip08", "clip09"]]  # held-out clips
    assert mean_voc(curves) > 0.9
    saved = yaml.safe_load((tmp_path / "run" / "ranking" / "config.yaml").read_text())
    assert saved["train"]["precision"] == precision
    assert rows(tmp_path / "run" / "ranking" / "metrics.csv")[-1]["val/voc"]
    for f in ["config.yaml", "best.pt", "last.pt", "metrics.csv"]:
        assert (tmp_path / "run" / "ranking" / f).exists()


def test_all_models_serve_through_load_reward(shards, tmp_path):
    root, clips = shards
    run_train(TrainConfig(shards=root, output=tmp_path / "run", steps=4, val_every=2,
                          models=["ranking", "discriminator", "hold_r", "hold_c", "ranking_goalfree"], **TINY))  # fmt: skip
    frames, goal = clips["clip08"], clips["clip08"][-1]
    for name in ["ranking", "discriminator", "hold_r", "hold_c", "rank2reward"]:
        rm = load_reward(tmp_path / "run" / name)
        r = rm.reward(frames, goal)
        assert r.shape == (12,) and r.dtype == np.float32 and np.isfinite(r).all()
        np.testing.assert_allclose(rm.reward(frames, np.stack([goal] * 12)), r, rtol=1e-4, atol=1e-5)
        goals = np.stack([goal, clips["clip03"][-1], clips["clip05"][0]])
        expected = np.stack([rm.reward(frames, g) for g in goals])
        np.testing.assert_allclose(rm.reward_matrix(frames, goals), expected, rtol=1e-4, atol=1e-5)
    r2r = load_reward(tmp_path / "run" / "rank2reward")
    expected = r2r.ranking.reward(frames, goal) + 0.5 * r2r.discriminator.reward(frames, goal)
    np.testing.assert_allclose(r2r.reward(frames, goal), expected, rtol=1e-5)
    free = load_reward(tmp_path / "run" / "ranking_goalfree")
    assert free.reward(frames, None).shape == (12,)
    # HOLD: the goal itself scores 0 (d(g, g) baseline subtracted; to float rounding: d(g, g) of the goal in a batch of
    # frames and of the goal alone can differ in the last bit on some CPUs), everything else <= 0.
    hold = load_reward(tmp_path / "run" / "hold_r").reward(np.concatenate([frames, goal[None]]), goal)
    assert abs(hold[-1]) < 1e-6 and (hold <= 0).all()
    with pytest.raises(ValueError, match="goal-conditioned"):
        load_reward(tmp_path / "run" / "hold_c").reward(frames, None)
    with pytest.raises(FileNotFoundError):
        load_reward(tmp_path / "nothing")


def test_rank2reward_spec_serves_the_discriminators_mean_when_it_is_an_ensemble(shards, tmp_path):
    """--ensemble discriminator=2: RUN/rank2reward's Eq. 5 reads discriminator-ens (the mean of both seeds), the
    ranking part stays the single model, and the spec serves ranking + alpha * the discriminators' mean."""
    from vidreward.eval.evaluate import torch_models

    root, clips = shards
    run = tmp_path / "run"
    run_train(TrainConfig(shards=root, output=run, models=["ranking", "discriminator"], steps=2, val_every=2,
                          ensemble={"discriminator": 2}, **TINY))  # fmt: skip
    spec = yaml.safe_load((run / "rank2reward" / "spec.yaml").read_text())
    assert (spec["ranking"], spec["discriminator"]) == ("../ranking", "../discriminator-ens")
    combined = load_reward(run / "rank2reward")
    assert len(torch_models(combined)) == 3
    frames, goal = clips["clip08"], clips["clip08"][-1]
    d = np.mean([load_reward(run / f).reward(frames, goal) for f in ("discriminator", "discriminator-seed1")], axis=0)
    expected = load_reward(run / "ranking").reward(frames, goal) + spec["alpha"] * d
    np.testing.assert_allclose(combined.reward(frames, goal), expected, rtol=1e-5, atol=1e-5)


def test_ensemble_trains_seeded_members_and_serves_their_mean(shards, tmp_path):
    from vidreward.eval.evaluate import discover_models, torch_models

    root, clips = shards
    run = tmp_path / "run"
    plain = TrainConfig(shards=root, output=run, models=["hold_r", "ranking"], steps=4, val_every=2, seed=5, **TINY)
    run_train(plain)
    before = (run / "hold_r" / "last.pt").read_bytes()
    # an ensemble added to a trained run: --resume keeps the trained models and trains only the new seeds
    cfg = TrainConfig(**{**plain.__dict__, "ensemble": {"hold_r": 3}, "resume": True})
    results = run_train(cfg)
    assert [r["model"] for r in results] == ["hold_r", "ranking", "hold_r-seed6", "hold_r-seed7"]
    assert (run / "hold_r" / "last.pt").read_bytes() == before
    seeds = [yaml.safe_load((run / f / "config.yaml").read_text())["train"]["seed"] for f in
             ("hold_r", "hold_r-seed6", "hold_r-seed7")]  # fmt: skip
    assert seeds == [5, 6, 7]
    spec = yaml.safe_load((run / "hold_r-ens" / "spec.yaml").read_text())
    assert spec["kind"] == "ensemble" and spec["members"] == ["../hold_r", "../hold_r-seed6", "../hold_r-seed7"]
    assert spec["seeds"] == [5, 6, 7]
    assert "hold_r-ens" in discover_models(run)
    members = [load_reward(run / f) for f in ("hold_r", "hold_r-seed6", "hold_r-seed7")]
    frames, goal = clips["clip08"], clips["clip08"][-1]
    each = np.stack([m.reward(frames, goal) for m in members])
    assert np.abs(each[0] - each[1]).max() > 1e-6  # another seed, another model
    ens = load_reward(run / "hold_r-ens")
    assert len(torch_models(ens)) == 3
    np.testing.assert_allclose(ens.reward(frames, goal), each.mean(0), rtol=1e-5, atol=1e-6)
    goals = np.stack([goal, clips["clip03"][-1]])
    expected = np.mean([m.reward_matrix(frames, goals) for m in members], axis=0)
    np.testing.assert_allclose(ens.reward_matrix(frames, goals), expected, rtol=1e-5, atol=1e-6)
    # loaded with a shared dict (the eval stage's), the ensemble holds the very models of the members' folders
    loaded = {}
    alone = [load_reward(run / f, loaded=loaded) for f in ("hold_r", "hold_r-seed6", "hold_r-seed7")]
    shared = load_reward(run / "hold_r-ens", loaded=loaded)
    assert all(a is b for a, b in zip(alone, shared.members))
    assert load_reward(run / "hold_r-ens", loaded=loaded) is shared
    for m in alone:
        m.reward_matrix(frames, goals)
        m.model.encode = None  # a second encoder pass would fail: the ensemble's call reuses the members' scores
    np.testing.assert_allclose(shared.reward_matrix(frames, goals), expected, rtol=1e-5, atol=1e-6)
    # Rank2Reward's Eq. 5 over an ensemble part (here the ensemble stands in for the discriminator): the eval stage
    # finds every trained model behind it, and the reward is the part's mean weighted by alpha
    (run / "r2r-ens").mkdir()
    (run / "r2r-ens" / "spec.yaml").write_text(
        "kind: rank2reward\nranking: ../ranking\ndiscriminator: ../hold_r-ens\nalpha: 0.5\n"
    )
    combined = load_reward(run / "r2r-ens")
    assert len(torch_models(combined)) == 4
    expected = load_reward(run / "ranking").reward(frames, goal) + 0.5 * each.mean(0)
    np.testing.assert_allclose(combined.reward(frames, goal), expected, rtol=1e-5, atol=1e-5)
    # a rerun with --resume finds every member trained
    again = run_train(cfg)
    assert [r["step"] for r in again] == [4, 4, 4, 4]
    # specs that cannot be served, and flags that cannot be trained, are refused in one line
    for text, match in (("kind: ensemble\nmembers: [../hold_r]\n", "at least 2 members"),
                        ("kind: ensemble\nmembers: [../hold_r, ../ranking]\n", "one kind of model"),
                        ("kind: average\n", "unknown kind")):  # fmt: skip
        bad = run / "bad"
        bad.mkdir(exist_ok=True)
        (bad / "spec.yaml").write_text(text)
        with pytest.raises(ValueError, match=match):
            load_reward(bad)
    with pytest.raises(ValueError, match="not trained in this run"):
        TrainConfig(shards=root, output=run, models=["hold_r"], ensemble={"ranking": 2})
    with pytest.raises(ValueError, match="at least 2 members"):
        TrainConfig(shards=root, output=run, models=["hold_r"], ensemble={"hold_r": 1})


def test_tta_spec_serves_a_models_mean_over_fixed_views(shards, tmp_path):
    """RUN/<name>/spec.yaml ``kind: tta`` over a trained model: the eval stage finds it and the model behind it; one
    draw is the model itself, more are its mean over the views; a bad spec is refused in one line naming the file."""
    from vidreward.eval.evaluate import discover_models, torch_models

    root, clips = shards
    run = tmp_path / "run"
    run_train(TrainConfig(shards=root, output=run, models=["hold_r"], steps=4, val_every=2, tta={"hold_r": 3}, **TINY))
    # --tta writes the served model's spec with the model's own training zoom and shift
    spec = yaml.safe_load((run / "hold_r-tta" / "spec.yaml").read_text())
    assert spec == {"kind": "tta", "member": "../hold_r", "draws": 3, "crop_scale": 0.8, "shift_pad": 4,
                    "resolution": 16, "seed": 0}  # fmt: skip
    assert load_reward(run / "hold_r-tta").draws == 3
    for name, text in (("one", "kind: tta\nmember: ../hold_r\ndraws: 1\n"),
                       ("tta", "kind: tta\nmember: ../hold_r\ndraws: 4\ncrop_scale: 0.8\nshift_pad: 2\nseed: 1\n")):  # fmt: skip
        (run / name).mkdir()
        (run / name / "spec.yaml").write_text(text)
    assert {"one", "tta"} <= set(discover_models(run))
    plain, tta = load_reward(run / "hold_r"), load_reward(run / "tta")
    assert len(torch_models(tta)) == 1 and tta.needs_goal and tta.name == "tta" and tta.draws == 4
    frames, goal = clips["clip08"], clips["clip08"][-1]
    np.testing.assert_allclose(load_reward(run / "one").reward(frames, goal), plain.reward(frames, goal), rtol=1e-6)
    expected = np.mean([plain.reward(tta.view(frames, k), tta.view(goal, k)) for k in range(4)], axis=0)
    np.testing.assert_allclose(tta.reward(frames, goal), expected, rtol=1e-5, atol=1e-6)
    assert np.abs(tta.reward(frames, goal) - plain.reward(frames, goal)).max() > 1e-6
    for text, match in (("kind: tta\n", "needs a member"), ("kind: tta\nmember: ../hold_r\ndraws: 0\n", "draws")):
        bad = run / "bad"
        bad.mkdir(exist_ok=True)
        (bad / "spec.yaml").write_text(text)
        with pytest.raises(ValueError, match=match) as e:
            load_reward(bad)
        assert "spec.yaml" in str(e.value)
    with pytest.raises(ValueError, match="not trained in this run"):
        TrainConfig(shards=root, output=run, models=["hold_r"], tta={"ranking": 4})
    with pytest.raises(ValueError, match="at least 2 draws"):
        TrainConfig(shards=root, output=run, models=["hold_r"], tta={"hold_r": 1})
    with pytest.raises(ValueError, match="without augmentation"):
        run_train(TrainConfig(shards=root, output=tmp_path / "plain", models=["hold_r"], steps=2, val_every=2,
                              augment=False, tta={"hold_r": 2}, **TINY))  # fmt: skip


def test_model_steps_gives_one_model_its_own_budget(shards, tmp_path, capsys, caplog):
    root, _ = shards
    base = dict(shards=root, val_every=2, **TINY)
    run_train(TrainConfig(output=tmp_path / "mixed", models=["ranking", "hold_r"], steps=4,
                          model_steps={"ranking": 6}, **base))  # fmt: skip
    assert [r["step"] for r in rows(tmp_path / "mixed" / "ranking" / "metrics.csv")] == ["2", "4", "6"]
    assert [r["step"] for r in rows(tmp_path / "mixed" / "hold_r" / "metrics.csv")] == ["2", "4"]
    run_train(
        TrainConfig(output=tmp_path / "alone", models=["ranking"], steps=6, **base)
    )  # the same model, same budget
    mixed, alone = (
        rows(tmp_path / "mixed" / "ranking" / "metrics.csv"),
        rows(tmp_path / "alone" / "ranking" / "metrics.csv"),
    )
    assert [float(r["train/loss"]) for r in mixed] == pytest.approx([float(r["train/loss"]) for r in alone], rel=1e-5)
    with pytest.raises(ValueError, match="--model-steps names rankin;"):
        TrainConfig(shards=root, output=tmp_path / "x", model_steps={"rankin": 6})
    from vidreward.pipeline.cli import main

    with pytest.raises(SystemExit):
        main(["train", "--shards", str(root), "--output", str(tmp_path / "y"), "--model-steps", "ranking:6"])
    assert "expected MODEL=STEPS, got 'ranking:6'" in capsys.readouterr().err
    with caplog.at_level("WARNING"):  # an override for a model the run does not train is named, not silently dropped
        run_train(TrainConfig(output=tmp_path / "z", models=["hold_r"], steps=2, model_steps={"ranking": 6}, **base))
    assert "--model-steps ranking: not trained in this run (--models hold_r); ignored" in caplog.text


def test_shared_draw_and_spatial_pairing_refuse_or_flag_flags_they_cannot_use(tmp_path, caplog):
    """--shared-draw is refused where there is no draw to share (no augmentation, a frozen trunk) or one already
    (early fusion), before any folder is made; spatial pairing with cross-view goals trains, with a warning."""
    base = dict(shards=tmp_path / "shards", **TINY)
    with pytest.raises(ValueError, match="^--shared-draw with --pairing early: early fusion already"):
        TrainConfig(output=tmp_path / "a", shared_draw=True, pairing="early", **base)
    for kw in (dict(augment=False), dict(encoder="efficientnet_lite0")):
        with pytest.raises(ValueError, match=r"^--shared-draw needs training augmentation \(off with --no-augment"):
            run_train(TrainConfig(output=tmp_path / "b", models=["hold_r"], shared_draw=True, **kw, **base))
        assert not (tmp_path / "b").exists()
    with caplog.at_level("WARNING"):
        TrainConfig(output=tmp_path / "c", model_pairing={"hold_r": "spatial"}, **base)
    assert "--pairing spatial compares pixel-aligned images; --cross-view-prob 0.5 gives it goals" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING"):
        TrainConfig(output=tmp_path / "d", pairing="spatial", cross_view_prob=0.0, **base)
    assert "cross-view-prob" not in caplog.text


def test_augmentation_flags_without_augmentation_are_flagged(tmp_path, caplog):
    """--rotate, --hflip and --model-crop-scale shape the training augmentation: with --no-augment or a frozen
    pretrained trunk they would do nothing, so the run says so; with augmentation (or a fine-tuned trunk) it does not."""
    base = dict(shards=tmp_path / "shards", output=tmp_path / "out", **TINY)
    with caplog.at_level("WARNING"):
        TrainConfig(augment=False, rotate=10.0, model_crop_scale={"ranking": 1.0}, **base)
    assert "--rotate, --model-crop-scale: no effect, the run trains without image augmentation (--no-augment)" in (
        caplog.text
    )
    caplog.clear()
    with caplog.at_level("WARNING"):
        TrainConfig(encoder="efficientnet_lite0", hflip=0.5, **base)
    assert "--hflip: no effect, the run trains without image augmentation (frozen efficientnet_lite0 trunk" in (
        caplog.text
    )
    caplog.clear()
    with caplog.at_level("WARNING"):
        TrainConfig(rotate=10.0, hflip=0.5, model_crop_scale={"ranking": 1.0}, **base)
        TrainConfig(encoder="efficientnet_lite0", finetune=True, hflip=0.5, **base)
        TrainConfig(augment=False, **base)
    assert "no effect" not in caplog.text


def test_model_crop_scale_sets_one_models_zoom_and_is_checked(shards, tmp_path, capsys, monkeypatch):
    """--model-crop-scale ranking=1: the ranking model trains as a run whose encoder crops at scale 1 (the same losses),
    HOLD-R keeps the default 0.8, the saved configs say so, a resume with another scale is refused naming the flag,
    and bad values stop before any folder is made."""
    from vidreward.pipeline.cli import main

    root, _ = shards
    base = dict(shards=root, steps=4, val_every=2, **TINY)
    run_train(TrainConfig(output=tmp_path / "mixed", models=["ranking", "hold_r"], model_crop_scale={"ranking": 1.0},
                          **base))  # fmt: skip
    saved = lambda run, m: yaml.safe_load((tmp_path / run / m / "config.yaml").read_text())["model_config"]["encoder"]
    assert saved("mixed", "ranking")["crop_scale"] == 1.0 and saved("mixed", "hold_r")["crop_scale"] == 0.8
    # the same losses as a run whose encoder default is 1: the flag changes that one field and nothing else
    plain = TrainConfig.model_config

    def zoomless(self, model=None):  # an encoder whose own default is scale 1
        c = plain(self, model)
        c.encoder.crop_scale = 1.0
        return c

    with monkeypatch.context() as m:
        m.setattr(TrainConfig, "model_config", zoomless)
        run_train(TrainConfig(output=tmp_path / "alone", models=["ranking"], **base))
    losses = lambda run: [float(r["train/loss"]) for r in rows(tmp_path / run / "ranking" / "metrics.csv")]
    assert losses("mixed") == pytest.approx(losses("alone"), rel=1e-5)
    run_train(TrainConfig(output=tmp_path / "default", models=["ranking"], **base))
    assert losses("default") != pytest.approx(losses("mixed"), rel=1e-5)  # the zoom draw is part of the loss
    with pytest.raises(ValueError, match=r"--model-crop-scale 1.0 \(now 0.8\); resume with the same flags"):
        run_train(TrainConfig(output=tmp_path / "mixed", models=["ranking"], resume=True, **{**base, "steps": 6}))
    for bad in ({"ranking": 0.0}, {"ranking": 1.5}, {"ranking": float("nan")}):
        with pytest.raises(ValueError, match="^--model-crop-scale must be in \\(0, 1\\]"):
            TrainConfig(output=tmp_path / "x", **{**base, "model_crop_scale": bad})
    with pytest.raises(ValueError, match="--model-crop-scale names rank;"):
        TrainConfig(output=tmp_path / "x", model_crop_scale={"rank": 1.0}, **base)
    with pytest.raises(SystemExit):
        main(["train", "--shards", str(root), "--output", str(tmp_path / "y"), "--model-crop-scale", "ranking=big"])
    assert "expected MODEL=SCALE, got 'ranking=big'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_future_goals_train_the_named_model_only_and_are_checked(shards, tmp_path, capsys, caplog):
    """--future-goals ranking=1: the ranking model trains on cut clips (its losses differ from a plain run's), HOLD-R
    in the same run trains exactly as without the flag, the saved config records it, a resume with another value is
    refused for that model only (a finished model the flag does not name resumes), and bad values or names stop
    before any folder is made."""
    from vidreward.pipeline.cli import main

    root, _ = shards
    base = dict(shards=root, steps=4, val_every=2, **TINY)
    run_train(TrainConfig(output=tmp_path / "fg", models=["ranking", "hold_r"], future_goals={"ranking": 1.0}, **base))
    run_train(TrainConfig(output=tmp_path / "plain", models=["ranking", "hold_r"], **base))
    losses = lambda run, m: [float(r["train/loss"]) for r in rows(tmp_path / run / m / "metrics.csv")]
    assert losses("fg", "hold_r") == losses("plain", "hold_r")
    assert losses("fg", "ranking") != pytest.approx(losses("plain", "ranking"), rel=1e-4)
    saved = yaml.safe_load((tmp_path / "fg" / "ranking" / "config.yaml").read_text())["train"]
    assert saved["future_goals"] == {"ranking": 1.0}
    with pytest.raises(
        ValueError, match=r"other settings than the model in .*ranking: --future-goals for ranking 1.0 -> None$"
    ):
        run_train(TrainConfig(output=tmp_path / "fg", models=["ranking"], resume=True, **{**base, "steps": 6}))
    # the plain run's HOLD-R is finished and never had the flag: adding it for the ranking model leaves HOLD-R as it was
    last = (tmp_path / "plain" / "hold_r" / "last.pt").read_bytes()
    run_train(TrainConfig(output=tmp_path / "plain", models=["hold_r"], resume=True, future_goals={"ranking": 0.5},
                          **base))  # fmt: skip
    assert (tmp_path / "plain" / "hold_r" / "last.pt").read_bytes() == last
    with pytest.raises(ValueError, match=r"in .*hold_r: --future-goals for hold_r None -> 0.5$"):
        run_train(TrainConfig(output=tmp_path / "plain", models=["hold_r"], resume=True, future_goals={"hold_r": 0.5},
                              **{**base, "steps": 6}))  # fmt: skip
    with caplog.at_level("WARNING"):  # asked for a model the run does not train: named, not silently dropped
        run_train(TrainConfig(output=tmp_path / "idle", models=["hold_r"], future_goals={"ranking": 0.5},
                              **{**base, "steps": 2}))  # fmt: skip
    assert "--future-goals ranking: not trained in this run (--models hold_r); ignored" in caplog.text
    for bad in ({"ranking": -0.1}, {"ranking": 1.5}, {"ranking": float("nan")}):
        with pytest.raises(ValueError, match=r"^--future-goals probabilities must be in \[0, 1\]"):
            TrainConfig(output=tmp_path / "x", **{**base, "future_goals": bad})
    with pytest.raises(ValueError, match="--future-goals names rank;"):
        TrainConfig(output=tmp_path / "x", future_goals={"rank": 0.5}, **base)
    with pytest.raises(SystemExit):
        main(["train", "--shards", str(root), "--output", str(tmp_path / "y"), "--future-goals", "ranking=often"])
    assert "expected MODEL=P, got 'ranking=often'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_model_pairing_gives_one_model_its_own_pairing(shards, tmp_path, capsys):
    """--model-pairing hold_r=early_concat: HOLD-R trains early-fused, the others with --pairing, each as a run of
    that pairing alone would train it, and the saved configs (what eval and RL load) say so."""
    from vidreward.pipeline.cli import main

    root, _ = shards
    base = dict(shards=root, steps=4, val_every=2, **TINY)
    run_train(TrainConfig(output=tmp_path / "mixed", models=["ranking", "hold_r"], model_pairing={"hold_r": "early_concat"},
                          **base))  # fmt: skip
    run_train(TrainConfig(output=tmp_path / "alone", models=["hold_r"], pairing="early_concat", **base))
    saved = lambda run, m: yaml.safe_load((tmp_path / run / m / "config.yaml").read_text())["model_config"]["pairing"]
    assert saved("mixed", "hold_r") == "early_concat" and saved("mixed", "ranking") == "concat"
    assert (
        load_reward(tmp_path / "mixed" / "hold_r").model.early
        and not load_reward(tmp_path / "mixed" / "ranking").model.early
    )
    mixed, alone = (
        rows(tmp_path / "mixed" / "hold_r" / "metrics.csv"),
        rows(tmp_path / "alone" / "hold_r" / "metrics.csv"),
    )
    assert [float(r["train/loss"]) for r in mixed] == pytest.approx([float(r["train/loss"]) for r in alone], rel=1e-5)
    with pytest.raises(ValueError, match="--model-pairing names hold;"):
        TrainConfig(shards=root, output=tmp_path / "x", model_pairing={"hold": "early"})
    with pytest.raises(ValueError, match="--model-pairing: unknown pairing late;"):
        TrainConfig(shards=root, output=tmp_path / "x", model_pairing={"hold_r": "late"})
    with pytest.raises(SystemExit):
        main(["train", "--shards", str(root), "--output", str(tmp_path / "y"), "--model-pairing", "hold_r:early"])
    assert "expected MODEL=PAIRING, got 'hold_r:early'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="^--model-pairing hold_r=early needs --encoder conv"):  # before any folder
        run_train(TrainConfig(output=tmp_path / "lite", models=["ranking", "hold_r"], encoder="efficientnet_lite0",
                              model_pairing={"hold_r": "early"}, **base))  # fmt: skip
    assert not (tmp_path / "lite").exists()


def test_shared_draw_for_named_models_only(shards, tmp_path, caplog):
    """--shared-draw hold_r: HOLD-R trains with one draw per partner pair of clips, exactly as a run with the shared
    draw for every model trains it, and the ranking model with per-image draws; the saved configs say so."""
    from vidreward.pipeline.cli import build_parser

    root, _ = shards
    base = dict(shards=root, steps=4, val_every=2, **TINY)
    run_train(TrainConfig(output=tmp_path / "named", models=["ranking", "hold_r"], shared_draw=["hold_r"], **base))
    run_train(TrainConfig(output=tmp_path / "all", models=["hold_r"], shared_draw=True, **base))
    run_train(TrainConfig(output=tmp_path / "none", models=["hold_r"], **base))
    drawn = lambda run, m: yaml.safe_load((tmp_path / run / m / "config.yaml").read_text())["model_config"]["encoder"][
        "shared_draw"
    ]
    assert drawn("named", "hold_r") is True and drawn("named", "ranking") is False
    assert (
        load_reward(tmp_path / "named" / "hold_r").model.aligned
        and not load_reward(tmp_path / "named" / "ranking").model.aligned
    )
    loss = lambda run: [float(r["train/loss"]) for r in rows(tmp_path / run / "hold_r" / "metrics.csv")]
    assert loss("named") == pytest.approx(loss("all"), rel=1e-5) and loss("named") != pytest.approx(
        loss("none"), rel=1e-5
    )
    # a resume may name the draw for a model it adds, not change it for a model already trained
    run_train(TrainConfig(output=tmp_path / "none", models=["hold_r", "ranking"], shared_draw=["ranking"], resume=True,
                          **base))  # fmt: skip
    assert drawn("none", "ranking") is True and drawn("none", "hold_r") is False
    with pytest.raises(
        ValueError, match="hold_r/last.pt was trained with --shared-draw not given .now given.; resume with"
    ):
        run_train(TrainConfig(output=tmp_path / "none", models=["hold_r"], shared_draw=True, resume=True, **base))
    with pytest.raises(ValueError, match="^--shared-draw names hold;"):
        TrainConfig(shards=root, output=tmp_path / "x", shared_draw=["hold"])
    with pytest.raises(ValueError, match="^--shared-draw with --pairing early: early fusion"):  # a model's own pairing
        TrainConfig(shards=root, output=tmp_path / "x", shared_draw=["hold_r"], model_pairing={"hold_r": "early"})
    TrainConfig(shards=root, output=tmp_path / "x", shared_draw=["ranking"], model_pairing={"hold_r": "early"})
    mixed = TrainConfig(shards=root, output=tmp_path / "x", shared_draw=True, model_pairing={"hold_r": "early"})
    assert mixed.model_config("ranking").encoder.shared_draw  # the bare flag: the early-fused model keeps its own draw
    assert not build_model("hold_r", mixed.model_config("hold_r")).aligned
    with pytest.raises(ValueError, match="^--shared-draw names no model"):  # `--shared-draw ""` is not silently off
        TrainConfig(shards=root, output=tmp_path / "x", shared_draw=[])
    with caplog.at_level("WARNING"):
        run_train(TrainConfig(output=tmp_path / "idle", models=["hold_r"], shared_draw=["ranking"], **base))
    assert "--shared-draw ranking: not trained in this run (--models hold_r); ignored" in caplog.text

    def parsed(*flags):  # the CLI: a bare flag is every model, a list names them
        argv = ["train", "--shards", str(root), "--output", str(tmp_path / "y"), *flags]
        return build_parser(argv)[0].parse_args(argv).shared_draw

    assert parsed() is False and parsed("--shared-draw") is True and parsed("--shared-draw", "--seed", "1") is True
    assert parsed("--shared-draw", "hold_r,discriminator") == ["hold_r", "discriminator"]


def test_jobs_train_models_in_parallel_processes_exactly_as_one_after_another(shards, tmp_path):
    root, _ = shards
    base = dict(
        shards=root,
        models=["ranking", "discriminator", "hold_r"],
        steps=4,
        model_steps={"hold_r": 6},
        val_every=2,
        **{**TINY, "num_workers": 1},
    )  # each process has its loader worker
    seq = run_train(TrainConfig(output=tmp_path / "seq", **base))
    par = run_train(TrainConfig(output=tmp_path / "par", jobs=2, **base))
    assert [r["model"] for r in par] == ["ranking", "discriminator", "hold_r"]  # in --models order
    assert [r["step"] for r in par] == [r["step"] for r in seq] == [4, 4, 6]
    for m in ["ranking", "discriminator", "hold_r"]:
        a, b = rows(tmp_path / "seq" / m / "metrics.csv"), rows(tmp_path / "par" / m / "metrics.csv")
        assert [r["step"] for r in a] == [r["step"] for r in b]
        assert [float(r["train/loss"]) for r in b] == pytest.approx([float(r["train/loss"]) for r in a], rel=1e-5)
    assert (tmp_path / "par" / "rank2reward" / "spec.yaml").exists()
    with pytest.raises(ValueError, match="--jobs must be positive"):
        TrainConfig(shards=root, output=tmp_path / "x", jobs=0)


def test_refuses_to_overwrite_and_resume_matches_uninterrupted(shards, tmp_path):
    root, _ = shards
    base = dict(shards=root, models=["hold_r"], val_every=5, **TINY)
    run_train(TrainConfig(output=tmp_path / "full", steps=10, **base))
    run_train(TrainConfig(output=tmp_path / "part", steps=5, **base))
    with pytest.raises(FileExistsError, match="--resume"):
        run_train(TrainConfig(output=tmp_path / "part", steps=10, **base))
    run_train(TrainConfig(output=tmp_path / "part", steps=10, resume=True, **base))
    full, part = rows(tmp_path / "full" / "hold_r" / "metrics.csv"), rows(tmp_path / "part" / "hold_r" / "metrics.csv")
    assert [r["step"] for r in part] == ["5", "10"]
    assert float(part[1]["train/loss"]) == pytest.approx(float(full[1]["train/loss"]), rel=1e-5)
    a = torch.load(tmp_path / "full" / "hold_r" / "last.pt", weights_only=False)["model"]
    b = torch.load(tmp_path / "part" / "hold_r" / "last.pt", weights_only=False)["model"]
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-6)
    # A changed recipe is refused in one line before anything is written; steps, threads and the like may change.
    saved = (tmp_path / "part" / "hold_r" / "config.yaml").read_text()
    with pytest.raises(ValueError, match=r"other settings than the model in .*hold_r: lr 0.0003 -> 0.001, seed 0 -> 1"):
        run_train(TrainConfig(output=tmp_path / "part", steps=12, resume=True, **{**base, "lr": 1e-3, "seed": 1}))
    assert (tmp_path / "part" / "hold_r" / "config.yaml").read_text() == saved
    assert len(rows(tmp_path / "part" / "hold_r" / "metrics.csv")) == 2


def test_resume_reads_a_setting_saved_before_it_existed_as_its_default(shards, tmp_path):
    """A config.yaml written before a train setting existed (here --ema) resumes under the setting's default and is
    refused, naming it, when the resume turns the setting on: the saved model never trained with it."""
    root, _ = shards
    base = dict(shards=root, models=["hold_r"], val_every=5, **TINY)
    run_train(TrainConfig(output=tmp_path / "old", steps=5, **base))
    path = tmp_path / "old" / "hold_r" / "config.yaml"
    saved = yaml.safe_load(path.read_text())
    del saved["train"]["ema"]  # as a run from before --ema wrote it
    path.write_text(yaml.safe_dump(saved))
    with pytest.raises(ValueError, match=r"other settings than the model in .*hold_r: --ema for hold_r None -> 0.9$"):
        run_train(TrainConfig(output=tmp_path / "old", steps=10, resume=True, ema={"hold_r": 0.9}, **base))
    run_train(TrainConfig(output=tmp_path / "old", steps=10, resume=True, **base))  # the default: resumes
    assert len(rows(tmp_path / "old" / "hold_r" / "metrics.csv")) == 2


def test_ema_serves_the_weight_average_chosen_on_its_own_score_and_resumes_exactly(shards, tmp_path, caplog):
    root, clips = shards
    base = dict(shards=root, models=["hold_r"], val_every=5, ema={"hold_r": 0.8}, **TINY)
    run_train(TrainConfig(output=tmp_path / "full", steps=10, **base))
    run_train(TrainConfig(output=tmp_path / "plain", steps=10, **{**base, "ema": {}}))
    run_train(TrainConfig(output=tmp_path / "part", steps=5, **base))
    run_train(TrainConfig(output=tmp_path / "part", steps=10, resume=True, **base))
    full, plain = tmp_path / "full" / "hold_r", tmp_path / "plain" / "hold_r"
    m, p = rows(full / "metrics.csv"), rows(plain / "metrics.csv")
    # averaging changes what is served, not training: the raw weights follow the run without --ema
    assert [r["train/loss"] for r in m] == [r["train/loss"] for r in p]
    assert [r["val/voc_raw"] for r in m] == [r["val/voc"] for r in p]
    assert [r["val/voc"] for r in m] != [r["val/voc_raw"] for r in m]
    best, raw = (torch.load(full / f, weights_only=False) for f in ("best.pt", "best-raw.pt"))
    assert best["weights"] == "ema" and raw["weights"] == "raw" and best["ema_decay"] == 0.8
    assert best["best"] == max(float(r["val/voc"]) for r in m)
    last = torch.load(full / "last.pt", weights_only=False)
    assert last["ema"]["updates"] == 10
    if best["step"] == 10:  # best.pt's weights are the average last.pt keeps beside the raw weights
        model = build_model("hold_r", ModelConfig.from_dict(last["model_config"]))
        model.load_state_dict(last["model"])
        ema = WeightEMA(model.parameters(), 0.5)
        ema.load_state_dict(last["ema"])
        with ema.applied():
            for k, v in model.state_dict().items():
                torch.testing.assert_close(best["model"][k], v)
    diff = max((best["model"][k] - raw["model"][k]).abs().max().item() for k in best["model"])
    assert diff > 0
    frames = clips["clip08"]
    r = load_reward(full).reward(frames, frames[-1])
    assert r.shape == (12,) and np.isfinite(r).all()
    # a resumed run continues the average from last.pt: the same checkpoints as the uninterrupted run
    a, b = (torch.load(tmp_path / d / "hold_r" / "best.pt", weights_only=False)["model"] for d in ("full", "part"))
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match=r"other settings .*ema"):
        run_train(TrainConfig(output=tmp_path / "part", steps=12, resume=True, **{**base, "ema": {"hold_r": 0.9}}))
    with pytest.raises(ValueError, match=r"--ema decays must be in \(0, 1\), got hold_r=1.5"):
        TrainConfig(output=tmp_path / "x", **{**base, "ema": {"hold_r": 1.5}})
    with pytest.raises(ValueError, match="--ema names nope"):
        TrainConfig(output=tmp_path / "x", **{**base, "ema": {"nope": 0.9}})
    with caplog.at_level("WARNING"):  # averaging asked for a model the run does not train is named, not dropped
        run_train(TrainConfig(output=tmp_path / "z", steps=2, **{**base, "ema": {"ranking": 0.9}}))
    assert "--ema ranking: not trained in this run (--models hold_r); ignored" in caplog.text


def test_resume_refuses_other_shards(shards, tmp_path):
    root, clips = shards
    base = dict(models=["hold_r"], val_every=5, **TINY)
    run_train(TrainConfig(shards=root, output=tmp_path / "run", steps=5, **base))
    other = write_frame_shards(tmp_path / "other", {c: clips[c][:-1] for c in clips},
                               {c: "a" for c in clips}, {c: ("validation" if c >= "clip08" else "train") for c in clips})  # fmt: skip
    with pytest.raises(ValueError, match=r"manifest fingerprint \w+ -> \w+ \(other shards\)"):
        run_train(TrainConfig(shards=other, output=tmp_path / "run", steps=10, resume=True, **base))
    moved = shutil.copytree(root, tmp_path / "moved")  # the same shards in another folder resume
    run_train(TrainConfig(shards=moved, output=tmp_path / "run", steps=10, resume=True, **base))
    assert [r["step"] for r in rows(tmp_path / "run" / "hold_r" / "metrics.csv")] == ["5", "10"]


def test_nan_loss_stops_and_keeps_last_good_checkpoint(shards, tmp_path, monkeypatch):
    root, _ = shards
    from vidreward.models.hold_r import HoldR

    original = HoldR.forward

    def poisoned(self, batch):
        loss, m = original(self, batch)
        return (loss * float("nan") if int(os.environ["_STEP"]) > 6 else loss), m

    calls = {"n": 0}

    def counting(self, batch):
        calls["n"] += 1
        os.environ["_STEP"] = str(calls["n"])
        return poisoned(self, batch)

    monkeypatch.setattr(HoldR, "forward", counting)
    with pytest.raises(TrainingDiverged, match="step 7"):
        run_train(TrainConfig(shards=root, output=tmp_path / "run", models=["hold_r"], steps=20, val_every=5, **TINY))
    ckpt = torch.load(tmp_path / "run" / "hold_r" / "last.pt", weights_only=False)
    assert ckpt["step"] == 5
    assert all(torch.isfinite(v).all() for v in ckpt["model"].values())


def test_ddp_two_cpu_processes(shards, tmp_path):
    root, _ = shards
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-port", "29533",
           "-m", "vidreward.pipeline.cli", "train", "--shards", str(root), "--output", str(tmp_path / "run"),
           "--models", "ranking", "--steps", "6", "--val-every", "3", "--resolution", "16", "--batch-size", "16",
           "--frames-per-group", "4", "--num-workers", "0"]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stderr[-2000:]
    import yaml

    meta = yaml.safe_load((tmp_path / "run" / "ranking" / "config.yaml").read_text())
    assert meta["world_size"] == 2
    assert [r["step"] for r in rows(tmp_path / "run" / "ranking" / "metrics.csv")] == ["3", "6"]
    assert load_reward(tmp_path / "run" / "ranking").reward(
        np.zeros((2, 16, 16, 3), np.uint8), np.zeros((16, 16, 3), np.uint8)
    ).shape == (2,)


def test_relational_pairing_trains_serves_and_refuses_a_mismatched_resume(shards, tmp_path):
    root, clips = shards
    base = dict(shards=root, models=["hold_r"], val_every=2, pairing="relational", **TINY)
    run_train(TrainConfig(output=tmp_path / "run", steps=2, **base))
    rm = load_reward(tmp_path / "run" / "hold_r")
    assert rm.model.cfg.pairing == "relational"
    hold = rm.reward(np.concatenate([clips["clip08"], clips["clip08"][-1:]]), clips["clip08"][-1])
    assert hold[-1] == 0.0 and (hold <= 0).all()
    with pytest.raises(ValueError, match=r"trained with --pairing relational \(now concat\); resume with the same"):
        run_train(TrainConfig(output=tmp_path / "run", steps=4, resume=True, **{**base, "pairing": "concat"}))
    # Any other model-config field too, in one line naming the flags, not as a state_dict shape error.
    with pytest.raises(ValueError, match=r"trained with --resolution 16 \(now 24\); resume"):
        run_train(TrainConfig(output=tmp_path / "run", steps=4, resume=True, **{**base, "resolution": 24}))
    # A boolean field names the switch a user types, not a flag that does not exist (`--augment`).
    with pytest.raises(ValueError, match=r"trained with --no-augment not given \(now given\); resume"):
        run_train(TrainConfig(output=tmp_path / "run", steps=4, resume=True, **{**base, "augment": False}))


def test_precision_auto_resolves_to_what_the_device_computes_natively(tmp_path):
    cfg = TrainConfig(shards=tmp_path, output=tmp_path / "run", precision="auto")
    assert cfg.precision == ("bf16" if native_bf16("cpu") else "fp32")
    with pytest.raises(ValueError, match="--precision must be one of"):
        TrainConfig(shards=tmp_path, output=tmp_path / "run", precision="fp16")
