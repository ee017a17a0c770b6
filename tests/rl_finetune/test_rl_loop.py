import csv

import numpy as np
import pytest

from vidreward.pipeline.cli import main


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


@pytest.fixture(scope="module")
def reward_run(tmp_path_factory):
    """A tiny `vidreward train` run: a ranking model and a 2-seed HOLD-R ensemble (weights barely trained: the tests
    compare where the same reward is computed, not how good it is)."""
    from factories import brightness_clips, write_frame_shards

    from vidreward.pipeline.train import TrainConfig, run_train

    root = tmp_path_factory.mktemp("reward-run")
    clips = brightness_clips(6, 8)
    shards = write_frame_shards(root / "shards", clips, {c: "a" for c in clips},
                                {c: ("validation" if i >= 5 else "train") for i, c in enumerate(clips)})  # fmt: skip
    run_train(TrainConfig(shards=shards, output=root / "run", models=["ranking", "hold_r"], ensemble={"hold_r": 2},
                          steps=2, val_every=1, resolution=16, groups=4, frames_per_group=4, num_workers=0,
                          threads=1))  # fmt: skip
    return root / "run"


@pytest.mark.parametrize("reward,folder", [("ranking", None), ("hold_r", "hold_r-ens")])
def test_env_workers_score_frames_as_the_learner_does(reward_run, reward, folder):
    """``VecEnv(scorer=...)``: each worker scores the frame it rendered against its own episode's start frame; the
    scores equal the learner's ``RewardFunction.raw`` of the same frames and starts (a ranking model is anchored on
    the start, an ensemble averages its members), and there are none for a step that renders nothing."""
    from vidreward.rl_finetune.envs import EnvSpec, VecEnv
    from vidreward.rl_finetune.rewards import RewardSpec, frozen_reward

    rng = np.random.default_rng(0)
    goal = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    fn = frozen_reward(RewardSpec(reward), goal, 32, reward_run, model_folder=folder)
    assert fn.scores_frames
    with VecEnv(EnvSpec("reach-v3", "corner", size=32, horizon=10, seed=0), 2, scorer=fn.raw) as env:
        _, start = env.reset()
        for _step in range(3):
            *_, frames = env.step(rng.uniform(-1, 1, (2, 4)).astype(np.float32))
            assert env.scores.shape == (2,) and env.scores.dtype == np.float32
            np.testing.assert_allclose(env.scores, fn.raw(frames, start), rtol=1e-5, atol=1e-6)
        if fn.model.anchored:  # the worker's start is its reset frame, not the frame it scores
            assert not np.allclose(env.scores, fn.raw(frames, frames), atol=1e-4)
        env.step(np.zeros((2, 4), np.float32), render=False)
        assert env.scores is None
    with VecEnv(EnvSpec("reach-v3", "corner", size=32, horizon=10, seed=0), 1) as env:
        env.reset()
        env.step(np.zeros((1, 4), np.float32))
        assert env.scores is None


def test_scoring_in_the_env_workers_leaves_the_run_unchanged(tmp_path, expert_shards, reward_run):
    """The same `vidreward rl` run with the reward scored in the env workers (``--score-in-envs``) and by the learner
    (the default): the same evaluations, rewards and losses, to float rounding (a worker scores one frame
    at a time, the learner a batch of one frame per env, and the convolutions may round differently)."""
    args = ["rl", *COMMON, "--reward", "ranking", "--reward-run", str(reward_run), "--expert-shards",
            str(expert_shards)]  # fmt: skip
    for name, extra in (("envs", ["--score-in-envs"]), ("learner", [])):
        assert main([*args, "--output", str(tmp_path / name), *extra]) == 0
    for log in ("eval.csv", "train.csv"):
        a, b = rows(tmp_path / "envs" / log), rows(tmp_path / "learner" / log)
        assert [r.keys() for r in a] == [r.keys() for r in b] and len(a) >= 2
        for ra, rb in zip(a, b):
            for k in ra.keys() - {"steps_per_s", "reward_time_frac"}:
                x, y = (float(v) if v != "" else np.nan for v in (ra[k], rb[k]))
                assert x == pytest.approx(y, rel=1e-4, abs=1e-6, nan_ok=True), (log, k)
    assert float(rows(tmp_path / "envs" / "train.csv")[-1]["base_reward_std"]) > 0  # a reward computed per frame
