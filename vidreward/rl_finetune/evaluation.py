"""Evaluation: deterministic episodes of the current policy, their success rate and returns (``eval.csv``),
and the last evaluation's episodes for the Rerun recording and the LeRobot export.

``render=False`` evaluates without rendering (success and env return only; ``return_learned`` is NaN when the
reward needs frames): the loop renders every evaluation only with ``--eval-learned-return``, and always the
final one, whose frames go into the recording."""

from __future__ import annotations

import math

import numpy as np

from vidreward.csvlog import CSVLog
from vidreward.rl_finetune.collect import Collector, EpisodeResult


class Evaluator:
    def __init__(self, collector: Collector, agent, learned, episodes: int, log: CSVLog):
        self.collector, self.agent, self.learned, self.n, self.log = collector, agent, learned, episodes, log
        self.last: list[EpisodeResult] = []

    def __call__(self, step: int, render: bool = True) -> dict:
        rounds = math.ceil(self.n / self.collector.env.num_envs)
        policy = lambda obs: self.agent.act(obs, step, True)
        results = [self.collector.episode(policy, learned=self.learned, record=True, render=render)
                   for _ in range(rounds)]  # fmt: skip
        succ = np.concatenate([r.success for r in results])[: self.n]
        row = {"step": step, "success_rate": float(succ.mean()),
               "return_env": float(np.concatenate([r.ret_env for r in results]).mean()),
               "return_learned": float(np.concatenate([r.ret_learned for r in results]).mean()),
               "episodes": len(succ)}  # fmt: skip
        self.log.write(row)
        self.last = results
        return row

    def episodes(self, task: str, camera: str) -> list[dict]:
        """The last evaluation's episodes, one dict per episode (LeRobot/Rerun layout)."""
        eps = []
        for res in self.last:
            rec = res.record
            for e in range(self.collector.env.num_envs):
                eps.append({
                    "states": np.stack([s[e] for s in rec["states"]]),
                    "actions": np.stack([a[e] for a in rec["actions"]]),
                    "rewards": np.array([r[e] for r in rec["env_reward"]], np.float32),
                    "learned": np.array([r[e] for r in rec["learned"]], np.float32),
                    "successes": np.array([s[e] for s in rec["success"]], bool),
                    f"frames_{camera}": np.stack([f[e] for f in rec["frames"]]),
                    "task": task,
                })  # fmt: skip
        return eps[: self.n]
