"""bench/reward_alignment.py: frozen rewards scored on an RL run's own replay frames against the dense reward."""

import numpy as np
import pytest

from vidreward.pipeline.cli import main


def test_within_episode_correlation(alignment):
    episode = np.repeat([0, 1, 2], 4)
    y = np.array([1, 2, 3, 4, 4, 3, 2, 1, 5, 5, 5, 5], float)
    assert alignment.within_episode(y, y, episode) == pytest.approx(1.0)  # episode 2 is constant: skipped
    assert alignment.within_episode(-y, y, episode) == pytest.approx(-1.0)
    assert np.isnan(alignment.within_episode(np.ones(4), np.arange(4.0), np.zeros(4)))


def test_first_episodes_marks_the_runs_first_quarter_of_episodes(alignment):
    episode = np.repeat([3, 4, 5, 6, 7, 8, 9, 10], 2)
    assert alignment.first_episodes(episode).tolist() == [True] * 4 + [False] * 12  # episodes 3 and 4 of 8
    assert alignment.first_episodes(np.array([7, 7, 7])).all()  # one episode: itself


def test_success_auroc(alignment):
    x = np.array([0.1, 0.5, 0.9, 0.9])
    assert alignment.success_auroc(x, np.array([False, False, True, True])) == pytest.approx(1.0)
    assert alignment.success_auroc(x, np.array([True, False, False, False])) == pytest.approx(0.0)
    assert alignment.success_auroc(x, np.array([False, False, True, False])) == pytest.approx((1 + 1 + 0.5) / 3)
    assert np.isnan(alignment.success_auroc(x, np.zeros(4, bool)))


def test_failures_rated_at_goal_counts_only_states_not_in_success(alignment):
    x = np.array([0.0, -0.1, -0.5, 0.2, -0.05])
    success = np.array([False, False, False, True, False])
    assert alignment.rated_at_goal(x, success, -0.1) == pytest.approx(3 / 4)  # 0.2 is a success: not counted
    assert alignment.rated_at_goal(x, success, 0.5) == 0.0
    assert np.isnan(alignment.rated_at_goal(x, np.ones(5, bool), 0.0))


def test_perturbed_buffers_are_named_with_their_noise(alignment):
    assert alignment.collected_under({"reward": "perturbed_expert", "noise": ["drift"]}) == "perturbed_expert(drift)"
    assert alignment.collected_under({"reward": "hold_r"}) == "hold_r"


def test_scores_a_real_runs_replay_frames_and_refuses_a_run_without_frames(tmp_path, alignment, expert_shards):
    common = ["rl", "--task", "reach-v3", "--steps", "200", "--num-envs", "2", "--horizon", "50", "--size", "32",
              "--seed-steps", "100", "--batch-size", "32", "--eval-every", "200", "--eval-episodes", "2",
              "--log-every", "100"]  # fmt: skip
    pix, sparse = tmp_path / "pixel", tmp_path / "sparse"
    assert main([*common, "--reward", "pixel", "--expert-shards", str(expert_shards), "--output", str(pix)]) == 0
    rows = alignment.analyse(pix, ["pixel", "random_encoder"], None, None)
    assert [r["reward"] for r in rows] == ["pixel", "random_encoder"] and rows[0]["collected_under"] == "pixel"
    assert all(r["model_run"] == "-" for r in rows)  # baselines: no trained run scored them
    assert all(r["transitions"] == 200 and -1.0 <= r["spearman_pooled"] <= 1.0 for r in rows)
    assert all(np.isnan(r["failures_first_quarter"]) or -1 <= r["failures_first_quarter"] <= 1 for r in rows)
    assert all(0.0 <= r["failures_rated_at_goal"] <= 1.0 and r["goal_level"] <= 0.0 for r in rows)  # -distance
    # The run stored its collected reward (``base``: the pixel reward over HOLD's T, no sparse term here) in the
    # replay; rescoring its frames against the same goal must rank the transitions identically.
    _, data, scores = alignment.load_run(pix, ["pixel"], None, None)
    np.testing.assert_allclose(scores["pixel"], data["base"] * (scores["pixel"][0] / data["base"][0]), rtol=1e-4)
    assert main([*common, "--reward", "sparse", "--output", str(sparse)]) == 0
    with pytest.raises(ValueError, match="no frames"):
        alignment.analyse(sparse, ["pixel"], None, None)


def test_hand_displacement_is_measured_from_each_episodes_first_step(alignment):
    state = np.zeros((4, 39), np.float32)
    nxt = np.zeros((4, 39), np.float32)
    state[2, :3] = [9, 9, 9]  # episode 0's second step: not its start
    nxt[:, :3] = [[0, 0, 1], [1, 1, 3], [3, 0, 0], [1, 5, 1]]
    data = {"episode": np.array([0, 1, 0, 1]), "t": np.array([0, 0, 1, 1]), "state": state, "next_state": nxt}
    data["state"][1, :3] = [1, 1, 1]  # episode 1 starts at (1, 1, 1), episode 0 at the origin
    np.testing.assert_allclose(alignment.hand_displacement(data), [1.0, 2.0, 3.0, 4.0])


def test_a_reward_can_name_the_model_folder_that_scores_it(alignment):
    assert alignment.parse_reward("hold_r") == ("hold_r", None)
    assert alignment.parse_reward("hold_r:hold_r-ens-tta") == ("hold_r", "hold_r-ens-tta")
    for bad, msg in (("pixel:hold_r", "untrained baseline"), ("hold_r:", "no model folder"), ("hold:x", "not one of")):
        with pytest.raises(ValueError, match=msg):
            alignment.parse_reward(bad)
