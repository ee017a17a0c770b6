"""bench/sb3_sac.py's colored exploration: colored eps in collection, SAC's white samples in the actor's loss."""

import numpy as np
import torch


def test_collection_samples_follow_the_colored_sequence_and_training_samples_stay_white(sb3_sac):
    from pink import ColoredNoiseProcess

    dist = sb3_sac.CollectionColoredNoise(4, 1.0, 2, 150, np.random.default_rng(7))
    reference = ColoredNoiseProcess(1.0, (2, 4, 150), rng=np.random.default_rng(7))
    mean, log_std = torch.full((2, 4), 0.1), torch.full((2, 4), -1.0)
    for _ in range(3):  # the envs' next steps of one sequence
        action = dist.actions_from_params(mean, log_std)
        expected = torch.tanh(mean + log_std.exp() * torch.as_tensor(reference.sample(), dtype=torch.float32))
        torch.testing.assert_close(action, expected)
    idx = dist.noise.idx
    batch_mean, batch_log_std = torch.zeros(256, 4), torch.zeros(256, 4)
    actions, log_prob = dist.log_prob_from_params(batch_mean, batch_log_std)
    assert dist.noise.idx == idx  # the actor's loss draws nothing from the colored sequence
    assert actions.shape == (256, 4) and log_prob.shape == (256,)
    assert actions.std(0).min() > 0.3  # one white eps per row, not one shared by the batch


def test_the_sequence_is_drawn_anew_when_the_envs_start_new_episodes(sb3_sac):
    dist = sb3_sac.CollectionColoredNoise(4, 1.0, 2, 150, np.random.default_rng(0))
    callback = sb3_sac.EpisodeStart(dist)
    dist.actions_from_params(torch.zeros(2, 4), torch.zeros(2, 4))
    first = dist.noise.buffer.copy()
    callback.locals = {"dones": np.array([False, False])}
    callback._on_step()
    assert dist.noise.idx == 1
    callback.locals = {"dones": np.array([True, True])}
    callback._on_step()
    assert dist.noise.idx == 0 and not np.allclose(dist.noise.buffer, first)
