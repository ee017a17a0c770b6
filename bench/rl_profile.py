"""Where an RL step's time goes, in the learner process.

.venv/bin/python bench/rl_profile.py rl --task drawer-close-v3 --reward hold_r --plus-sparse ... --output OUT
    runs `vidreward rl` with those flags and prints, per part of the loop (gradient update, waiting for the env
    workers, scoring the collection-time reward, acting, storing), its total seconds, calls and ms per call
.venv/bin/python bench/rl_profile.py sac [--updates 200]
    times one SAC update (batch 256, state 39, action 4, one torch thread) with torch's default Adam and with
    the learners' ``vidreward.nn.adam`` (foreach), three rounds each, and checks their parameters agree
"""

from __future__ import annotations

import argparse
import atexit
import collections
import sys
import time


def profile_rl(argv: list[str]) -> None:
    from vidreward.rl_finetune import envs, loop, rewards

    total, calls = collections.defaultdict(float), collections.Counter()

    def wrap(cls, name: str, label: str) -> None:
        f = getattr(cls, name)

        def timed(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                total[label] += time.perf_counter() - t
                calls[label] += 1

        setattr(cls, name, timed)

    for cls, name in ((loop.Workspace, "update_agent"), (envs.VecEnv, "step_async"), (envs.VecEnv, "step_wait"),
                      (rewards.RewardFunction, "base"), (loop.Workspace, "act"), (loop.Workspace, "store"),
                      (loop.Workspace, "evaluate")):  # fmt: skip
        wrap(cls, name, name)

    @atexit.register
    def report() -> None:
        for k in sorted(total, key=total.get, reverse=True):
            ms = total[k] / max(calls[k], 1) * 1e3
            print(f"{k:13s} {total[k]:8.2f} s {calls[k]:6d} calls {ms:8.2f} ms/call", file=sys.stderr)

    from vidreward.pipeline.cli import main

    main(["rl", *argv])


def profile_sac(updates: int) -> None:
    import torch

    from vidreward.rl_finetune.sac import SACAgent

    torch.set_num_threads(1)
    g = torch.Generator().manual_seed(1)
    batch = {k: torch.randn(256, d, generator=g) for k, d in (("state", 39), ("action", 4), ("next_state", 39))}
    batch["reward"], batch["discount"] = torch.randn(256, generator=g), torch.full((256,), 0.99)
    params = {}
    for label in ("torch default Adam", "vidreward.nn.adam (foreach)"):
        torch.manual_seed(0)
        agent = SACAgent(39, 4)
        if label.startswith("torch"):
            agent.actor_opt = torch.optim.Adam(agent.actor.parameters(), lr=3e-4)
            agent.critic_opt = torch.optim.Adam(agent.critic.parameters(), lr=3e-4)
            agent.alpha_opt = torch.optim.Adam([agent.log_alpha], lr=3e-4)
        rounds = []
        for _ in range(3):
            t = time.perf_counter()
            for i in range(updates):
                agent.update(batch, i)
            rounds.append((time.perf_counter() - t) / updates * 1e3)
        params[label] = torch.cat(
            [p.detach().flatten() for p in [*agent.actor.parameters(), *agent.critic.parameters()]]
        )
        print(f"{label:28s} ms per update: " + " / ".join(f"{x:.2f}" for x in rounds))
    a, b = params.values()
    print(f"parameters after {3 * updates} updates bit-identical: {torch.equal(a, b)}")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "rl":
        profile_rl(sys.argv[2:])  # the env workers import this module too (spawn): only the main process runs it
    else:
        p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
        p.add_argument("mode", choices=["rl", "sac"])
        p.add_argument("--updates", type=int, default=200)
        profile_sac(p.parse_args().updates)
