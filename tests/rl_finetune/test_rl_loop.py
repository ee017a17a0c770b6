import csv

import numpy as np
import pytest

from vidreward.pipeline.cli import main
from vidreward.rl_finetune.loop import RLConfig


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


COMMON = ["--task", "reach-v3", "--steps", "200", "--num-envs", "2", "--horizon", "50", "--size", "32",
          "--seed-steps", "100", "--batch-size", "32", "--eval-every", "100", "--eval-episodes", "2",
          "--log-every", "100"]  # fmt: skip


def test_sac_gail_smoke_resume_rrd_and_lerobot(tmp_path, expert_shards):
    out, lr = tmp_path / "gail", tmp_path / "lerobot"
    args = ["rl", *COMMON, "--reward", "gail", "--expert-shards", str(expert_shards), "--disc-every", "20",
            "--output", str(out)]  # fmt: skip
    assert main(args) == 0
    ev = rows(out / "eval.csv")
    assert [r["step"] for r in ev] == ["0", "100", "200"]
    assert all(0.0 <= float(r["success_rate"]) <= 1.0 for r in ev)
    tr = rows(out / "train.csv")
    assert tr and float(tr[-1]["updates"]) > 0 and "disc/loss" in tr[-1]
    # Resume continues from the checkpoint (step 200) to 300.
    assert main([*args[: args.index("--steps") + 1], "300", *args[args.index("--steps") + 2 :], "--resume",
                 "--export-lerobot", str(lr)]) == 0  # fmt: skip
    assert [r["step"] for r in rows(out / "eval.csv")] == ["0", "100", "200", "300"]
    # The Rerun recording holds the evaluation episodes' signals.
    import rerun.dataframe as rdf

    rec = rdf.load_recording(str(out / "episodes.rrd"))
    ents = {c.entity_path for c in rec.schema().component_columns()}
    assert {"/episodes/0/frame", "/episodes/0/signals/env_reward", "/episodes/0/signals/success",
            "/episodes/0/signals/learned_reward_gail"} <= ents  # fmt: skip
    env_r = rec.view(index="step", contents="/episodes/0/signals/env_reward").select().read_all().to_pandas()
    assert len(env_r) == 50
    # The LeRobot export loads back with lerobot and through the lerobot shard adapter.
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("vidreward/rl-reach-v3", root=lr, video_backend="pyav")
    assert ds.meta.total_episodes == 2 and ds.meta.total_frames == 100
    item = ds[0]
    assert tuple(item["observation.images.corner"].shape) == (3, 32, 32)
    assert (
        main(["shards", "--source", "lerobot", "--input", str(lr), "--output", str(tmp_path / "s"), "--size", "32"])
        == 0
    )


def test_drqv2_smoke(tmp_path):
    out = tmp_path / "drq"
    assert main(["rl", *COMMON, "--reward", "sparse", "--agent", "drqv2", "--output", str(out)]) == 0
    tr = rows(out / "train.csv")
    assert float(tr[-1]["updates"]) > 0 and "std" in tr[-1]


def test_refuses_existing_output_and_bad_reward(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["rl", *COMMON, "--steps", "100", "--reward", "oracle", "--output", str(out)]) == 0
    assert main(["rl", *COMMON, "--reward", "oracle", "--output", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert (
        main(
            [
                "rl",
                *COMMON,
                "--reward",
                "hold_r",
                "--reward-run",
                str(tmp_path / "none"),
                "--output",
                str(tmp_path / "x"),
            ]
        )
        == 2
    )
    assert "--reward-run folder not found" in capsys.readouterr().err
    assert main(["rl", *COMMON, "--reward", "sparse", "--size", "0", "--output", str(tmp_path / "y")]) == 2
    assert "--size" in capsys.readouterr().err
    assert main(["rl", *COMMON, "--reward", "sparse", "--n-step", "0", "--output", str(tmp_path / "z")]) == 2
    assert "--n-step must be at least 1" in capsys.readouterr().err
    # A camera the envs cannot render is named in one line before any env starts (not an EOFError from a worker).
    assert main(["rl", *COMMON, "--reward", "sparse", "--camera", "bogus", "--output", str(tmp_path / "c")]) == 2
    assert "unknown camera 'bogus'; choose from corner," in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_state_runs_with_simulator_rewards_render_only_the_recorded_evaluation(tmp_path):
    """oracle + state SAC needs no pixels: the replay stores no frames, yet the last evaluation is rendered and
    recorded; its learned return is the env return (the oracle reward is Meta-World's)."""
    out = tmp_path / "oracle"
    assert main(["rl", *COMMON, "--reward", "oracle", "--output", str(out)]) == 0
    replay = np.load(out / "replay.npz")
    assert replay["next_frame"].shape[1:] == (0, 0, 3) and len(replay["t"]) == 200
    ev = rows(out / "eval.csv")
    assert [r["step"] for r in ev] == ["0", "100", "200"]
    assert all(float(r["return_learned"]) == pytest.approx(float(r["return_env"]), rel=1e-4) for r in ev)
    import rerun.dataframe as rdf

    rec = rdf.load_recording(str(out / "episodes.rrd"))
    frames = rec.view(index="step", contents="/episodes/0/frame").select().read_all()
    assert frames.num_rows == 50  # a frame per step of the rendered final evaluation
    forced = tmp_path / "forced"
    assert (
        main(["rl", *COMMON, "--steps", "100", "--reward", "oracle", "--always-render", "--output", str(forced)]) == 0
    )
    assert np.load(forced / "replay.npz")["next_frame"].shape[1:] == (32, 32, 3)


def test_no_eval_learned_return_renders_only_the_last_evaluation(tmp_path, expert_shards):
    out = tmp_path / "gail"
    assert main(["rl", *COMMON, "--reward", "gail", "--expert-shards", str(expert_shards), "--disc-every", "20",
                 "--no-eval-learned-return", "--output", str(out)]) == 0  # fmt: skip
    learned = [float(r["return_learned"]) for r in rows(out / "eval.csv")]
    assert np.isnan(learned[:2]).all() and np.isfinite(learned[2])
    assert np.load(out / "replay.npz")["next_frame"].shape[1:] == (32, 32, 3)  # D is trained on training frames


def test_pixel_agent_evaluations_render_with_no_eval_learned_return(tmp_path):
    """DrQ-v2 acts on pixels, so its evaluations render even when the learned return is not asked for."""
    out = tmp_path / "drq"
    assert main(["rl", *COMMON, "--steps", "100", "--reward", "sparse", "--agent", "drqv2", "--no-eval-learned-return",
                 "--output", str(out)]) == 0  # fmt: skip
    assert [r["step"] for r in rows(out / "eval.csv")] == ["0", "100"]


def test_resume_refuses_other_settings_and_keeps_the_saved_config(tmp_path, capsys):
    out = tmp_path / "o"
    args = ["rl", *COMMON, "--steps", "100", "--reward", "oracle", "--output", str(out)]
    assert main(args) == 0
    saved = (out / "config.yaml").read_text()
    assert main([*args, "--resume", "--critic-layer-norm"]) == 2
    assert "--resume with other settings than the run in" in capsys.readouterr().err
    assert main([*args, "--resume", "--horizon", "40", "--gamma", "0.9"]) == 2
    err = capsys.readouterr().err
    assert "horizon 50 -> 40" in err and "gamma 0.99 -> 0.9" in err
    assert (out / "config.yaml").read_text() == saved  # the refused runs wrote nothing
    assert [r["step"] for r in rows(out / "eval.csv")] == ["0", "100"]
    # How long and where it runs may change: more steps on another thread count continue the run.
    assert main([*args, "--steps", "200", "--resume", "--threads", "2"]) == 0  # the last --steps counts
    assert [r["step"] for r in rows(out / "eval.csv")] == ["0", "100", "200"]


def test_expert_hold_and_grad_penalty_are_refused_without_an_online_expert_discriminator(tmp_path, capsys):
    out = str(tmp_path / "o")
    assert main(["rl", *COMMON, "--reward", "oracle", "--expert-hold", "0.5", "--output", out]) == 2
    assert "--expert-hold is for the rewards with an online expert-vs-policy D" in capsys.readouterr().err
    assert main(["rl", *COMMON, "--reward", "vice", "--expert-hold", "0.5", "--output", out]) == 2
    assert "VICE's positives are the goal states already" in capsys.readouterr().err
    assert main(["rl", *COMMON, "--reward", "gail", "--expert-hold", "1", "--output", out]) == 2
    assert "in [0, 1)" in capsys.readouterr().err
    assert main(["rl", *COMMON, "--reward", "sparse", "--disc-grad-penalty", "10", "--output", out]) == 2
    assert "--disc-grad-penalty is for the rewards with an online D" in capsys.readouterr().err
    assert main(["rl", *COMMON, "--reward", "gail", "--disc-grad-penalty", "-1", "--output", out]) == 2
    assert "finite weight >= 0" in capsys.readouterr().err
    assert main(["rl", *COMMON, "--reward", "oracle", "--plus-sparse", "--output", out]) == 2
    assert "--reward oracle has none" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_deferred_scoring_stores_the_rewards_per_step_scoring_stores(tmp_path, expert_shards):
    """No updates (every step a seed step): both runs collect the same frames, so their replays must hold the same
    base rewards; a run that learns scores its pending frames when batches sample them, and stores no NaN."""
    base = ["rl", *COMMON, "--reward", "pixel", "--plus-sparse", "--expert-shards", str(expert_shards)]
    base[base.index("--seed-steps") + 1] = "200"
    assert main([*base, "--output", str(tmp_path / "step")]) == 0
    assert main([*base, "--deferred-scoring", "--output", str(tmp_path / "defer")]) == 0
    step, defer = np.load(tmp_path / "step" / "replay.npz"), np.load(tmp_path / "defer" / "replay.npz")
    np.testing.assert_array_equal(step["next_frame"], defer["next_frame"])
    np.testing.assert_allclose(defer["base"], step["base"], rtol=1e-5, atol=1e-6)
    learn = [*base, "--deferred-scoring", "--output", str(tmp_path / "learn")]
    learn[learn.index("--seed-steps") + 1] = "60"
    assert main(learn) == 0
    replay = np.load(tmp_path / "learn" / "replay.npz")
    assert np.isfinite(replay["base"]).all() and len(replay["base"]) == 200
    tr = rows(tmp_path / "learn" / "train.csv")
    assert float(tr[-1]["updates"]) > 0 and all(np.isfinite(float(r["base_reward_mean"])) for r in tr)
    # Resumed, it keeps the saved frames' rewards and scores only what it collects after them.
    more = [*learn[: learn.index("--steps") + 1], "300", *learn[learn.index("--steps") + 2 :], "--resume"]
    assert main(more) == 0
    after = np.load(tmp_path / "learn" / "replay.npz")
    assert len(after["base"]) == 300 and np.isfinite(after["base"]).all()
    np.testing.assert_array_equal(after["base"][:200], replay["base"])
    for reward in ("sparse", "gail"):  # nothing of theirs is scored per frame: the flag would do nothing
        with pytest.raises(ValueError, match="--deferred-scoring is for"):
            RLConfig(task="reach-v3", reward=reward, output=tmp_path / reward, deferred_scoring=True)
