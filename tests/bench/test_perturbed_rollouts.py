"""bench/perturbed_rollouts.py: noisy-expert and uniform-action episodes written as an RL run folder."""

import csv

import numpy as np
import pytest


def test_noise_levels_parse_and_bad_ones_are_named(perturbed):
    assert perturbed.parse_noise("0,0.5,random") == [0.0, 0.5, "random"]
    assert perturbed.parse_noise("drift") == ["drift"]
    assert perturbed.parse_noise("park,0") == ["park", 0.0]
    with pytest.raises(ValueError, match="'lots' is neither a number nor one of random, drift, park"):
        perturbed.parse_noise("0,lots")
    with pytest.raises(ValueError, match="'-1' is negative"):
        perturbed.parse_noise("-1")


@pytest.mark.parametrize("flags, message", [
    (["--camera", "bogus"], "unknown camera 'bogus'"),
    (["--size", "0"], "--size must be at least 16"),
    (["--tasks", "reach-v3,nope-v3"], "no scripted expert policy for task 'nope-v3'"),
])  # fmt: skip
def test_bad_flags_are_refused_in_one_line_before_any_rollout(perturbed, tmp_path, monkeypatch, capsys, flags, message):
    argv = ["perturbed_rollouts.py", "--tasks", "reach-v3", "--output", str(tmp_path / "o"), *flags]
    monkeypatch.setattr("sys.argv", argv)
    with pytest.raises(SystemExit) as e:
        perturbed.main()
    assert e.value.code == 2 and message in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_actions_are_the_expert_plus_noise_or_uniform(perturbed):
    class Const:
        def get_action(self, obs):
            return np.array([2.0, 0.5, -0.5, 0.0])

    rng, obs = np.random.default_rng(0), np.zeros((2, 39))
    np.testing.assert_array_equal(perturbed.act([Const(), Const()], obs, 0.0, rng), [[1.0, 0.5, -0.5, 0.0]] * 2)
    noisy = np.stack([perturbed.act([Const()], obs[:1], 0.5, rng)[0] for _ in range(400)])
    assert (np.abs(noisy) <= 1).all() and noisy[:, 1].std() == pytest.approx(0.5, rel=0.15)
    assert noisy[:, 1].mean() == pytest.approx(0.5, abs=0.08)
    uni = perturbed.act([Const()] * 2, obs, "random", rng)
    assert uni.shape == (2, 4) and uni.dtype == np.float32 and (np.abs(uni) <= 1).all()
    held = np.array([[0.5, -0.5, 0.0, 0.0]])
    drift = np.stack([perturbed.act([Const()], obs[:1], "drift", rng, held)[0] for _ in range(400)])
    np.testing.assert_allclose(drift.mean(0), held[0], atol=0.06)  # the held action, not the expert's
    # park: towards the target point at full speed while far, proportionally when near, gripper open.
    hand = np.array([[0.0, 0.6, 0.2] + [0.0] * 36, [0.1, 0.6, 0.2] + [0.0] * 36])
    target = np.array([[0.3, 0.6, 0.19], [0.1, 0.6, 0.2]])
    park = perturbed.act([Const()] * 2, hand, "park", rng, target)
    np.testing.assert_allclose(park, [[1.0, 0.0, -0.1, -1.0], [0.0, 0.0, 0.0, -1.0]], atol=1e-6)


def test_park_episodes_take_the_hand_to_a_point_of_the_box_and_hold_it(tmp_path, perturbed, expert_shards):
    out = tmp_path / "reach-v3"
    perturbed.rollouts("reach-v3", ["park"], 2, 3, {"camera": "corner", "size": 32, "horizon": 80}, out,
                       [str(expert_shards)])  # fmt: skip
    data = np.load(out / "replay.npz")
    targets = np.random.default_rng(3).uniform(*perturbed.PARK_BOX, (2, 3))  # the episodes' first draw
    for e in (0, 1):
        hand = data["next_state"][data["episode"] == e, :3]
        assert np.linalg.norm(hand[-1] - targets[e]) < 0.03 < np.linalg.norm(hand[0] - targets[e])
        assert np.linalg.norm(hand[-1] - hand[-5]) < 0.005  # held there


def test_rollouts_form_a_run_folder_the_alignment_script_scores(tmp_path, perturbed, alignment, expert_shards):
    out = tmp_path / "reach-v3"
    spec = {"camera": "corner", "size": 32, "horizon": 6}
    perturbed.rollouts("reach-v3", [0.0, "random"], 2, 7, spec, out, [str(expert_shards)])
    eps = list(csv.DictReader((out / "episodes.csv").open()))
    assert [(e["episode"], e["noise"]) for e in eps] == [("0", "0.0"), ("1", "0.0"), ("2", "random"), ("3", "random")]
    data = np.load(out / "replay.npz")
    assert data["next_frame"].shape == (4 * 6, 32, 32, 3) and sorted(data["reset_ids"]) == [0, 1, 2, 3]
    # The dense return of each episode is the sum of its stored rewards.
    for e in eps:
        m = data["episode"] == int(e["episode"])
        assert m.sum() == 6 and float(e["return"]) == pytest.approx(data["env_reward"][m].sum(), abs=0.01)
    episodes = []
    rows = alignment.analyse(out, ["pixel"], None, None, episodes)
    assert rows[0]["collected_under"] == "perturbed_expert(0.0,random)" and rows[0]["transitions"] == 24
    # Per episode: the reward's mean and its value at the last step, beside the same dense return.
    _, data, scores = alignment.load_run(out, ["pixel"], None, None)
    assert [(r["episode"], r["dense_return"]) for r in episodes] == [
        (int(e["episode"]), float(e["return"])) for e in eps
    ]
    m = data["episode"] == 2
    assert episodes[2]["mean"] == pytest.approx(scores["pixel"][m].mean(), abs=1e-5)
    assert episodes[2]["last"] == pytest.approx(scores["pixel"][m][-1], abs=1e-5)
