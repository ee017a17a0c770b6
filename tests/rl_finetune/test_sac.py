import numpy as np
import pytest
import torch
from torch import nn

from vidreward.pipeline.cli import main
from vidreward.rl_finetune.loop import RLConfig
from vidreward.rl_finetune.sac import SACAgent, SACConfig


def _batch(n=64, s=5, a=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {"state": torch.randn(n, s, generator=g), "action": torch.rand(n, a, generator=g) * 2 - 1,
            "reward": torch.randn(n, generator=g), "discount": torch.full((n,), 0.99),
            "next_state": torch.randn(n, s, generator=g)}  # fmt: skip


@pytest.mark.parametrize("layer_norm", [False, True])
def test_critic_layer_norm_builds_trains_and_round_trips(layer_norm):
    torch.manual_seed(0)
    agent = SACAgent(5, 2, SACConfig(critic_layer_norm=layer_norm))
    norms = [m for m in agent.critic.modules() if isinstance(m, nn.LayerNorm)]
    assert len(norms) == (4 if layer_norm else 0)  # two hidden layers in each of the two critics
    assert not any(isinstance(m, nn.LayerNorm) for m in agent.actor.modules())  # the actor is unchanged
    before = [p.detach().clone() for p in agent.critic.parameters()]
    batch = _batch()
    losses = [agent.update(batch, step)["critic_loss"] for step in range(60)]
    assert losses[-1] < losses[0]  # fits a fixed batch
    assert any(not torch.equal(b, p) for b, p in zip(before, agent.critic.parameters()))
    twin = SACAgent(5, 2, SACConfig(critic_layer_norm=layer_norm))
    twin.load_state_dict(agent.state_dict())
    s, a = batch["state"], batch["action"]
    assert torch.equal(torch.stack(twin.critic(s, a)), torch.stack(agent.critic(s, a)))


def test_layer_norm_state_does_not_load_into_plain_critics():
    agent = SACAgent(5, 2, SACConfig(critic_layer_norm=True))
    with pytest.raises(RuntimeError):
        SACAgent(5, 2, SACConfig()).load_state_dict(agent.state_dict())


def test_critic_layer_norm_is_a_sac_option(tmp_path, capsys):
    with pytest.raises(ValueError, match="SAC option"):
        RLConfig(task="reach-v3", reward="sparse", output=tmp_path / "x", agent="drqv2", critic_layer_norm=True)
    argv = ["rl", "--task", "reach-v3", "--reward", "sparse", "--agent", "drqv2", "--critic-layer-norm",
            "--output", str(tmp_path / "y")]  # fmt: skip
    assert main(argv) == 2
    assert "SAC option" in capsys.readouterr().err


def test_init_temperature_reaches_the_agent_and_is_checked(tmp_path, capsys):
    out = tmp_path / "t"
    argv = ["rl", "--task", "reach-v3", "--reward", "sparse", "--steps", "40", "--num-envs", "1", "--horizon", "20",
            "--seed-steps", "100", "--eval-every", "40", "--eval-episodes", "1", "--init-temperature", "0.01",
            "--output", str(out)]  # fmt: skip
    assert main(argv) == 0
    ckpt = torch.load(out / "checkpoint.pt", weights_only=False)
    assert ckpt["agent"]["log_alpha"].exp().item() == pytest.approx(0.01)  # no update yet: the initial value
    assert main([*argv, "--resume", "--init-temperature", "0.1"]) == 2  # what was trained under it cannot change
    assert "init_temperature 0.01 -> 0.1" in capsys.readouterr().err
    for bad in (0.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="--init-temperature must be positive and finite"):
            RLConfig(task="reach-v3", reward="sparse", output=tmp_path / "y", init_temperature=bad)
    with pytest.raises(ValueError, match="--init-temperature is a SAC option"):
        RLConfig(task="reach-v3", reward="sparse", output=tmp_path / "z", agent="drqv2", init_temperature=0.01)


def test_the_learners_adam_updates_all_tensors_at_once_with_the_default_adams_numbers():
    """``vidreward.nn.adam`` (foreach) against torch's default Adam (a loop over tensors on a CPU): the same SAC
    parameters to the bit after 50 updates, so the RL results committed before it reproduce."""
    from vidreward.nn import adam

    batch = _batch(64, 39, 4, seed=1)
    params = []
    for foreach in (True, False):
        torch.manual_seed(0)
        agent = SACAgent(39, 4, SACConfig(hidden=32))
        assert all(o.defaults["foreach"] for o in (agent.actor_opt, agent.critic_opt, agent.alpha_opt))
        if not foreach:
            agent.actor_opt = torch.optim.Adam(agent.actor.parameters(), lr=3e-4)
            agent.critic_opt = torch.optim.Adam(agent.critic.parameters(), lr=3e-4)
            agent.alpha_opt = torch.optim.Adam([agent.log_alpha], lr=3e-4)
        torch.manual_seed(1)
        for i in range(50):
            agent.update(batch, i)
        params.append(
            torch.cat([p.detach().flatten() for p in [*agent.actor.parameters(), *agent.critic.parameters()]])
        )
    assert torch.equal(params[0], params[1])
    assert adam([torch.zeros(2, requires_grad=True)], 1e-3).defaults["foreach"] is True


def _training_actions(beta: float, episodes: int = 4, horizon: int = 150, seed: int = 0) -> np.ndarray:
    """(episodes, horizon, A) exploration actions of an untrained agent in one fixed state."""
    torch.manual_seed(seed)
    agent = SACAgent(5, 4, SACConfig(noise_beta=beta), rng=np.random.default_rng(seed))
    obs = {"state": np.zeros((1, 5), np.float32)}
    out = []
    for _ in range(episodes):
        agent.start_episodes(1, horizon)
        out.append([agent.act(obs, step, eval_mode=False)[0] for step in range(horizon)])
    return np.array(out)


def _lag1_autocorrelation(x: np.ndarray) -> float:
    x = x - x.mean(axis=1, keepdims=True)
    return float((x[:, 1:] * x[:, :-1]).sum() / (x * x).sum())


def test_pink_noise_is_correlated_in_time_where_white_is_not_and_evaluation_ignores_it():
    white, pink = _training_actions(0.0), _training_actions(1.0)
    assert abs(_lag1_autocorrelation(white)) < 0.1
    assert _lag1_autocorrelation(pink) > 0.5
    assert pink.std() > 0.1 and np.abs(pink).max() <= 1  # still noise around the mean, still squashed by tanh
    assert np.array_equal(pink, _training_actions(1.0))  # the noise comes from the rng it is given
    assert not np.array_equal(pink, _training_actions(1.0, seed=1))
    torch.manual_seed(0)
    agent = SACAgent(5, 4, SACConfig(noise_beta=1.0), rng=np.random.default_rng(0))
    agent.start_episodes(2, 10)
    obs = {"state": np.zeros((2, 5), np.float32)}
    first = agent.act(obs, 0, eval_mode=True)
    assert agent.noise.idx == 0  # evaluation draws no noise: it acts on the mean
    assert np.array_equal(first, agent.act(obs, 1, eval_mode=True))
    assert agent.act(obs, 0, eval_mode=False).shape == (2, 4) and agent.noise.idx == 1


def test_noise_beta_is_checked_and_fixed_for_a_resumed_run(tmp_path, capsys):
    for bad in (-0.5, 2.5):
        with pytest.raises(ValueError, match=r"--noise-beta must be in \[0, 2\]"):
            RLConfig(task="reach-v3", reward="sparse", output=tmp_path / "x", noise_beta=bad)
    with pytest.raises(ValueError, match="--noise-beta is a SAC option"):
        RLConfig(task="reach-v3", reward="sparse", output=tmp_path / "y", agent="drqv2", noise_beta=1.0)
    assert SACAgent(5, 2).noise is None and SACAgent(5, 2).start_episodes(2, 10) is None  # white: torch's own noise
    out = tmp_path / "t"
    argv = ["rl", "--task", "reach-v3", "--reward", "sparse", "--steps", "80", "--num-envs", "1", "--horizon", "20",
            "--seed-steps", "20", "--eval-every", "80", "--eval-episodes", "1", "--noise-beta", "1",
            "--output", str(out)]  # fmt: skip
    assert main(argv) == 0
    assert main([*argv, "--resume", "--noise-beta", "0"]) == 2  # what was collected under it cannot change
    assert "noise_beta 1.0 -> 0.0" in capsys.readouterr().err
