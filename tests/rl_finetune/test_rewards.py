import numpy as np
import pytest
import torch

from vidreward.rl_finetune.discriminator import OnlineDiscriminator
from vidreward.rl_finetune.replay import ReplayBuffer
from vidreward.rl_finetune.rewards import RewardFunction, RewardSpec


class FakeHold:
    """Stands in for a frozen HOLD model: reward = -(mean brightness distance), like -max(0, d - d(g,g))."""

    needs_goal = True

    def reward(self, frames, goal):
        return -np.abs(frames.reshape(len(frames), -1).mean(1) - goal.mean()).astype(np.float32)


def frames_of(values):
    return np.stack([np.full((8, 8, 3), v, np.uint8) for v in values])


def test_sparse_and_oracle():
    succ, env = np.array([True, False]), np.array([3.0, 1.5], np.float32)
    assert RewardFunction(RewardSpec("sparse")).base(frames_of([0, 0]), env, succ).tolist() == [1.0, 0.0]
    assert RewardFunction(RewardSpec("oracle")).base(frames_of([0, 0]), env, succ).tolist() == [3.0, 1.5]


def test_constant_is_the_distance_rewards_initial_level_and_needs_no_frames():
    """The offset control pays what a calibrated distance reward pays on the initial frames, and nothing about the
    task: -1/3 on every step (+1 on success with plus_sparse), whatever the frames, so collection needs no rendering."""
    succ = np.array([True, False, False])
    fn = RewardFunction(RewardSpec("constant", plus_sparse=True))
    assert not fn.spec.needs_frames and not fn.spec.uses_model and not fn.spec.uses_disc
    fn.calibrate(frames_of([0, 50, 255]))  # nothing to calibrate
    r = fn.base(None, np.array([9.0, 1.0, 5.0]), succ)
    np.testing.assert_allclose(r, [2 / 3, -1 / 3, -1 / 3], rtol=1e-6)
    hold = RewardFunction(RewardSpec("hold_r"), FakeHold(), np.full((8, 8, 3), 200, np.uint8))
    hold.calibrate(frames_of([50, 110]))
    initial = hold.base(frames_of([50, 110]), np.zeros(2), np.zeros(2, bool)).mean()
    level = RewardFunction(RewardSpec("constant", plus_sparse=True)).base(None, np.zeros(1), np.zeros(1, bool))[0]
    assert level == pytest.approx(initial)
    with pytest.raises(ValueError, match="--reward constant pays nothing about the task by itself"):
        RewardSpec("constant")  # without the success reward there is nothing to learn


def test_rl_config_takes_constant_with_plus_sparse_and_refuses_it_alone(tmp_path):
    """The run's config validates the reward with its success term: constant + sparse is the control bench_rl runs."""
    from vidreward.rl_finetune.loop import RLConfig

    RLConfig(task="reach-v3", reward="constant", plus_sparse=True, output=tmp_path / "rl")
    with pytest.raises(ValueError, match="--reward constant pays nothing"):
        RLConfig(task="reach-v3", reward="constant", output=tmp_path / "rl")


def test_plus_sparse_reaches_the_online_d_rewards_and_is_refused_without_a_learned_reward():
    succ = np.array([True, False])
    for name in ("gail", "airl", "vice"):
        fn = RewardFunction(RewardSpec(name, plus_sparse=True))
        base = fn.base(frames_of([0, 0]), np.zeros(2), succ)
        assert base.tolist() == [1.0, 0.0]
        plain = RewardFunction(RewardSpec(name)).total(np.zeros(2), np.array([0.5, 0.5]))
        np.testing.assert_allclose(fn.total(base, np.array([0.5, 0.5])), plain + [1.0, 0.0])
    assert RewardFunction(RewardSpec("gail")).base(frames_of([0, 0]), np.zeros(2), succ).tolist() == [0.0, 0.0]
    for name in ("sparse", "oracle"):
        with pytest.raises(ValueError, match=f"--reward {name} has none"):
            RewardSpec(name, plus_sparse=True)


def test_hold_calibration_and_plus_sparse():
    goal = np.full((8, 8, 3), 200, np.uint8)
    fn = RewardFunction(RewardSpec("hold_r", plus_sparse=True), FakeHold(), goal)
    fn.calibrate(frames_of([50, 110]))  # raw -150, -90 -> mean -120 -> T = 360
    assert fn.scale == pytest.approx(360.0)
    r = fn.base(frames_of([50, 200]), np.zeros(2), np.array([False, True]))
    assert r[0] == pytest.approx(-150 / 360) and r[1] == pytest.approx(1.0)  # goal frame: 0 + sparse 1
    assert fn.base(frames_of([50, 110]), np.zeros(2), np.zeros(2, bool)).mean() == pytest.approx(-1 / 3)


def test_pixel_reward_is_calibrated_like_hold_and_takes_plus_sparse():
    from vidreward.eval.baselines import PixelDistance

    goal = np.full((16, 16, 3), 255, np.uint8)
    fn = RewardFunction(RewardSpec("pixel", plus_sparse=True), goal=goal, baseline=PixelDistance(16))
    fn.calibrate(frames_of([0, 0]))  # RMS distance 2 from the goal on the models' [-1, 1] input -> T = 6
    assert fn.scale == pytest.approx(6.0, rel=1e-3)
    r = fn.base(frames_of([0, 255]), np.zeros(2), np.array([False, True]))
    assert r[0] == pytest.approx(-1 / 3, rel=1e-3) and r[1] == pytest.approx(1.0, abs=1e-4)  # at the goal: 0 + 1


def test_random_encoder_reward_is_built_frozen_and_leaves_the_callers_rng_alone():
    from vidreward.rl_finetune.rewards import frozen_reward

    goal = np.full((16, 16, 3), 255, np.uint8)
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    fn = frozen_reward(RewardSpec("random_encoder"), goal, 16)
    torch.testing.assert_close(torch.rand(3), expected)  # building it did not reseed the RL run's torch RNG
    fn.calibrate(frames_of([0, 40]))
    r = fn.base(frames_of([0, 40, 255]), np.zeros(3), np.zeros(3, bool))
    assert r[:2].mean() == pytest.approx(-1 / 3, rel=1e-4) and r[2] == pytest.approx(0.0, abs=1e-6)
    again = frozen_reward(RewardSpec("random_encoder"), goal, 16)  # the same weights every time
    np.testing.assert_allclose(
        again.baseline.reward(frames_of([0, 40]), goal), fn.baseline.reward(frames_of([0, 40]), goal)
    )
    with pytest.raises(ValueError, match="needs its baseline distance"):
        RewardFunction(RewardSpec("random_encoder"), goal=goal)


def test_discriminator_reward_forms():
    logit = np.array([-2.0, 0.0, 3.0])
    d = 1 / (1 + np.exp(-logit))
    gail = RewardFunction(RewardSpec("gail")).total(np.zeros(3), logit)
    airl = RewardFunction(RewardSpec("airl")).total(np.zeros(3), logit)
    vice = RewardFunction(RewardSpec("vice")).total(np.zeros(3), logit)
    np.testing.assert_allclose(gail, -np.log(1 - d), rtol=1e-5)
    np.testing.assert_allclose(airl, np.log(d) - np.log(1 - d), rtol=1e-5)
    np.testing.assert_allclose(vice, np.log(d), rtol=1e-5)
    r2r = RewardFunction(RewardSpec("rank2reward", alpha=0.25), model=FakeHold())
    base = np.log(np.array([0.2, 0.5, 0.9], np.float32))
    np.testing.assert_allclose(r2r.total(base, logit), base + 0.25 * (np.log(d) - np.log(1 - d)), rtol=1e-5)


def test_relabelling_follows_the_discriminator(tmp_path):
    """Rewards of stored transitions change when D changes: they are computed at sampling time."""
    rb = ReplayBuffer(40, 2, 3, 4, (16, 16, 3), horizon=10)
    rb.start_episodes([0, 1], frames_of([0, 0]).repeat(2, 1).repeat(2, 2))
    for t in range(10):
        frames = np.stack([np.full((16, 16, 3), 250, np.uint8), np.full((16, 16, 3), 5, np.uint8)])
        rb.add(
            np.zeros((2, 3)),
            np.zeros((2, 4)),
            np.zeros((2, 3)),
            frames,
            np.zeros(2),
            np.zeros(2),
            np.zeros(2, bool),
            t,
            [0, 1],
        )
    disc = OnlineDiscriminator(16, lr=3e-3)
    fn = RewardFunction(RewardSpec("gail"))
    idx = np.arange(rb.size)

    def rewards():
        return fn.total(rb.base[idx], disc.logit(rb.next_frame[idx]))

    before = rewards()
    expert = np.full((32, 16, 16, 3), 250, np.uint8)  # bright frames are "expert"
    policy = np.full((32, 16, 16, 3), 5, np.uint8)
    for _ in range(60):
        disc.update(expert, policy)
    after = rewards()
    assert not np.allclose(before, after)
    bright, dark = after[0::2], after[1::2]
    assert bright.mean() > dark.mean() + 1.0  # expert-like frames now earn more


def test_nstep_stops_at_episode_end_and_stacks_frames():
    E, H = 2, 4
    rb = ReplayBuffer(16, E, 1, 1, (2, 2, 3), horizon=H)
    for ep in range(2):
        ids = [2 * ep, 2 * ep + 1]
        rb.start_episodes(ids, np.stack([np.full((2, 2, 3), 100 + i, np.uint8) for i in ids]))
        for t in range(H):
            f = np.stack([np.full((2, 2, 3), 10 * t + e + 1, np.uint8) for e in range(E)])
            rb.add(np.zeros((E, 1)), np.zeros((E, 1)), np.full((E, 1), t + 1.0), f, np.array([1.0, 2.0]), np.zeros(E),
                   np.zeros(E, bool), t, ids)  # fmt: skip
    ret, disc, last = rb.nstep(np.array([0, 4, 6]), 3, 0.5, lambda j: rb.base[j])
    np.testing.assert_allclose(ret, [1 + 0.5 + 0.25, 1 + 0.5, 1.0])  # t=0: 3 steps; t=2: 2 steps; t=3: last step
    np.testing.assert_allclose(disc, [0.125, 0.25, 0.5])
    assert last.tolist() == [4, 6, 6]
    st = rb.stack(np.array([2]), 3)  # env 0 at t=1: frames [reset, reset, after t=0]
    assert st.shape == (1, 9, 2, 2) and st[0, ::3, 0, 0].tolist() == [100, 100, 1]
    nxt = rb.stack(np.array([2]), 3, next_obs=True)  # after t=1: [reset, t0, t1]
    assert nxt[0, ::3, 0, 0].tolist() == [100, 1, 11]
    assert rb.stack(np.array([9]), 2)[0, ::3, 0, 0].tolist() == [103, 103]  # env 1, 2nd episode, t=0


def test_hold_calibration_refuses_a_degenerate_scale():
    from vidreward.rl_finetune.rewards import RewardFunction, RewardSpec

    class AtGoal:  # a model that scores every frame as the goal (distances clamped to 0)
        needs_goal = True

        def reward(self, frames, goal):
            return np.zeros(len(frames), np.float32)

    fn = RewardFunction(RewardSpec("hold_r"), model=AtGoal(), goal=np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(ValueError, match="cannot calibrate hold_r"):
        fn.calibrate(np.zeros((4, 8, 8, 3), np.uint8))


def test_disc_logit_cache_matches_recomputing_and_scores_each_frame_once_per_version():
    from vidreward.rl_finetune.relabel import Relabeller

    rng = np.random.default_rng(0)
    rb = ReplayBuffer(40, 2, 3, 4, (16, 16, 3), horizon=20)
    rb.start_episodes([0, 1], rng.integers(0, 255, (2, 16, 16, 3), dtype=np.uint8))
    for t in range(20):
        rb.add(np.zeros((2, 3)), np.zeros((2, 4)), np.zeros((2, 3)), rng.integers(0, 255, (2, 16, 16, 3), dtype=np.uint8),
               np.zeros(2), np.zeros(2), np.zeros(2, bool), t, [0, 1])  # fmt: skip
    disc = OnlineDiscriminator(resolution=16)
    scored = []
    real_logit = disc.logit
    disc.logit = lambda frames: (scored.append(len(frames)), real_logit(frames))[1]
    relabeller = Relabeller(RewardFunction(RewardSpec("gail")), rb, disc)
    logits = relabeller.logits
    idx = rng.integers(0, rb.size, (64, 3))  # n-step index blocks, with repeats
    np.testing.assert_allclose(logits(idx), real_logit(rb.next_frame[idx.ravel()]).reshape(idx.shape), atol=1e-5)
    assert scored == [len(np.unique(idx))]  # each distinct frame once
    logits(idx[:10])
    assert len(scored) == 1  # all cached
    disc.update(rb.next_frame[:8], rb.next_frame[8:16])  # a new D version invalidates the cache
    np.testing.assert_allclose(logits(idx[:10]), real_logit(rb.next_frame[idx[:10].ravel()]).reshape(10, 3), atol=1e-5)
    assert scored[-1] == len(np.unique(idx[:10]))
    # The relabelled reward is the reward form of the cached logits (GAIL: softplus).
    np.testing.assert_allclose(relabeller.rewards(idx[:10]), np.logaddexp(0, logits(idx[:10])), rtol=1e-5)


def test_replay_saves_and_loads_itself(tmp_path):
    rng = np.random.default_rng(1)
    rb = ReplayBuffer(20, 2, 3, 4, (8, 8, 3), horizon=10)
    rb.start_episodes([0, 1], rng.integers(0, 255, (2, 8, 8, 3), dtype=np.uint8))
    for t in range(5):
        rb.add(rng.normal(size=(2, 3)), rng.normal(size=(2, 4)), rng.normal(size=(2, 3)),
               rng.integers(0, 255, (2, 8, 8, 3), dtype=np.uint8), rng.normal(size=2), rng.normal(size=2),
               rng.random(2) > 0.5, t, [0, 1])  # fmt: skip
    rb.save(tmp_path / "replay.npz")
    back = ReplayBuffer(20, 2, 3, 4, (8, 8, 3), horizon=10)
    back.load(tmp_path / "replay.npz")
    assert back.size == rb.size == 10
    for k in ("state", "action", "next_frame", "base", "success", "t", "episode"):
        np.testing.assert_array_equal(getattr(back, k), getattr(rb, k))
    np.testing.assert_array_equal(back.stack(np.arange(10), 3), rb.stack(np.arange(10), 3))
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(4, 2, 3, 4, (8, 8, 3), horizon=10).load(tmp_path / "replay.npz")


def test_reward_model_reads_another_model_folder_of_the_run_such_as_an_ensemble(tmp_path):
    from factories import brightness_clips, write_frame_shards

    from vidreward.models import load_reward
    from vidreward.pipeline.train import TrainConfig, run_train
    from vidreward.rl_finetune.loop import RLConfig
    from vidreward.rl_finetune.rewards import frozen_reward

    clips = brightness_clips(6, 8)
    root = write_frame_shards(tmp_path / "shards", clips, {c: "a" for c in clips},
                              {c: ("validation" if i >= 5 else "train") for i, c in enumerate(clips)})  # fmt: skip
    run = tmp_path / "run"
    run_train(TrainConfig(shards=root, output=run, models=["hold_r"], ensemble={"hold_r": 2}, steps=2, val_every=1,
                          resolution=16, groups=4, frames_per_group=4, num_workers=0, threads=1))  # fmt: skip
    goal, frames = clips["clip05"][-1], clips["clip05"]
    fn = frozen_reward(RewardSpec("hold_r"), goal, 16, run, model_folder="hold_r-ens")
    members = [load_reward(run / f) for f in ("hold_r", "hold_r-seed1")]
    np.testing.assert_allclose(fn.model.reward(frames, goal), np.mean([m.reward(frames, goal) for m in members], 0),
                               rtol=1e-5, atol=1e-6)  # fmt: skip
    default = frozen_reward(RewardSpec("hold_r"), goal, 16, run)
    np.testing.assert_allclose(default.model.reward(frames, goal), members[0].reward(frames, goal))
    with pytest.raises(ValueError, match="no such model folder"):
        RLConfig(task="reach-v3", reward="hold_r", output=tmp_path / "rl", reward_run=run, reward_model="hold_r-x")
    with pytest.raises(ValueError, match="for the trained rewards"):
        RLConfig(task="reach-v3", reward="sparse", output=tmp_path / "rl", reward_model="hold_r-ens")
    RLConfig(task="reach-v3", reward="hold_r", output=tmp_path / "rl", reward_run=run, reward_model="hold_r-ens")


def test_expert_positives_hold_a_share_of_goal_states():
    from vidreward.rl_finetune.expert import ExpertPositives

    frames = np.zeros((50, 4, 4, 3), np.uint8)
    ends = np.full((6, 4, 4, 3), 255, np.uint8)
    rng = np.random.default_rng(0)
    assert (ExpertPositives(frames, ends).sample(rng, 64) == 0).all()  # hold 0: clip frames only
    batch = ExpertPositives(frames, ends, 0.25).sample(rng, 64)
    assert batch.shape == (64, 4, 4, 3) and int((batch[:, 0, 0, 0] == 255).sum()) == 16
    with pytest.raises(ValueError, match="expert-hold"):
        ExpertPositives(frames, ends, 1.0)


def test_disc_grad_penalty_keeps_near_images_close_in_logit():
    """Two sets of images 12 grey levels apart: without the penalty D separates them by a wide logit margin, with
    WGAN-GP's penalty (weight 10) by a small one: D's score changes slowly between nearby frames."""
    rng = np.random.default_rng(0)
    pos = rng.integers(120, 136, (64, 16, 16, 3), dtype=np.uint8)
    neg = rng.integers(100, 116, (64, 16, 16, 3), dtype=np.uint8)
    margins = {}
    for gp in (0.0, 10.0):
        torch.manual_seed(0)
        disc = OnlineDiscriminator(resolution=16, grad_penalty=gp)
        for _ in range(60):
            metrics = disc.update(pos[:32], neg[:32])
        assert ("disc/grad_penalty" in metrics) == (gp > 0)
        margins[gp] = float(disc.logit(pos[32:]).mean() - disc.logit(neg[32:]).mean())
    assert margins[0.0] > 4.0 and 0.0 < margins[10.0] < margins[0.0] / 4


def test_deferred_scoring_scores_pending_frames_once_per_episode_when_first_sampled():
    from vidreward.rl_finetune.relabel import Relabeller

    class Counting:
        needs_goal, anchored = True, True

        def __init__(self):
            self.calls = []

        def reward(self, frames, goal, start=None):
            self.calls.append((len(frames), np.ndim(start)))
            return (frames.reshape(len(frames), -1).mean(1) - start.mean()).astype(np.float32)

    model = Counting()
    fn = RewardFunction(RewardSpec("ranking", plus_sparse=True), model, np.zeros((8, 8, 3), np.uint8))
    rb = ReplayBuffer(40, 2, 3, 4, (8, 8, 3), horizon=10)
    rel = Relabeller(fn, rb, deferred=True)
    rb.start_episodes([0, 1], frames_of([10, 20]))
    for t in range(4):  # two envs, episodes 0 and 1, frames brighter each step; stored unscored as the collector does
        rb.add(np.zeros((2, 3)), np.zeros((2, 4)), np.zeros((2, 3)), frames_of([30 + t, 60 + t]), np.full(2, np.nan),
               np.zeros(2), np.array([False, t == 3]), t, np.array([0, 1]))  # fmt: skip
    assert rel.rewards(np.array([0])) is not None and rel.scored == rb.size == 8
    assert model.calls == [(4, 3), (4, 3)]  # one call per episode, with its one start frame
    expect = np.array([[30 + t - 10, 60 + t - 20 + (t == 3)] for t in range(4)], np.float32).ravel()
    np.testing.assert_allclose(rb.base[:8], expect)  # each frame against its own episode's start, + sparse
    rel.rewards(np.arange(8))
    rel.score_pending()
    assert len(model.calls) == 2  # nothing new stored: nothing scored again
    Relabeller(fn, rb).score_pending()  # without deferral: a no-op
    assert len(model.calls) == 2


def test_one_start_frame_scores_like_the_same_start_given_per_frame(tmp_path):
    from factories import brightness_clips, write_frame_shards

    from vidreward.models import load_reward
    from vidreward.pipeline.train import TrainConfig, run_train

    clips = brightness_clips(6, 8)
    root = write_frame_shards(tmp_path / "shards", clips, {c: "a" for c in clips},
                              {c: ("validation" if i >= 5 else "train") for i, c in enumerate(clips)})  # fmt: skip
    run_train(TrainConfig(shards=root, output=tmp_path / "run", models=["ranking"], steps=2, val_every=1,
                          resolution=16, groups=4, frames_per_group=4, num_workers=0, threads=1))  # fmt: skip
    m = load_reward(tmp_path / "run" / "ranking")
    assert m.anchored
    frames, goal, start = clips["clip05"], clips["clip05"][-1], clips["clip05"][0]
    per_frame = m.reward(frames, goal, np.broadcast_to(start, frames.shape).copy())
    np.testing.assert_allclose(m.reward(frames, goal, start), per_frame, rtol=1e-5, atol=1e-6)
    assert not np.allclose(m.reward(frames, goal, frames[3]), per_frame)  # the start is read
