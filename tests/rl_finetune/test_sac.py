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
