"""Collection: steps the vectorised envs through one episode, acting and scoring the base reward.

What happens to each transition (stored in the replay, counted, recorded for evaluation) is the caller's:
``Collector.episode`` takes the policy and two hooks, ``during_step`` (runs while the envs simulate and
render, e.g. gradient updates) and ``after_step`` (gets the transition; returns True to stop early).
``render=False`` skips rendering where nothing looks at pixels (frames are then ``None``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vidreward.rl_finetune.envs import VecEnv
from vidreward.rl_finetune.rewards import RewardFunction


@dataclass
class Transition:
    state: np.ndarray  # (E, S) before the action
    action: np.ndarray  # (E, A)
    next_state: np.ndarray
    next_frame: np.ndarray | None  # (E, H, W, 3) uint8 after the action; None when not rendered
    base: np.ndarray  # (E,) base reward (RewardFunction.base)
    env_reward: np.ndarray
    success: np.ndarray
    t: int  # step within the episode
    ids: np.ndarray  # (E,) episode ids


@dataclass
class EpisodeResult:
    success: np.ndarray  # (E,) success at any step
    ret_env: np.ndarray
    ret_learned: np.ndarray
    record: dict = field(default_factory=dict)  # states, frames, actions, env_reward, learned, success per step


class Collector:
    def __init__(self, env: VecEnv, reward_fn: RewardFunction, horizon: int, frame_stack: int, uses_pixels: bool):
        self.env, self.reward_fn = env, reward_fn
        self.horizon, self.frame_stack, self.uses_pixels = horizon, frame_stack, uses_pixels
        self.episodes = 0  # episode ids handed out so far
        self.calibrated = False  # HOLD's T is set from the first reset frames
        self.time_reward = self.time_total = 0.0  # seconds in base rewards / in whole steps

    @property
    def needs_frames(self) -> bool:
        """Whether training episodes must render: the agent sees pixels or the reward is computed from them."""
        return self.uses_pixels or self.reward_fn.spec.needs_frames

    def obs(self, state: np.ndarray, stack: list[np.ndarray]) -> dict:
        out = {"state": state}
        if self.uses_pixels:
            out["pixels"] = np.concatenate(stack[-self.frame_stack :], axis=-1).transpose(0, 3, 1, 2)
        return out

    def episode(
        self,
        policy: Callable[[dict], np.ndarray],
        on_reset: Callable[[np.ndarray, np.ndarray], None] | None = None,
        during_step: Callable[[], None] | None = None,
        after_step: Callable[[Transition], bool] | None = None,
        learned: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
        record: bool = False,
        render: bool = True,
        defer: bool = False,
    ) -> EpisodeResult:
        """One episode in every env. ``learned(base, next_frame)``: the full learned reward, summed into
        ``ret_learned`` (evaluation; training relabels it at sampling time instead); NaN when ``render=False`` and the
        reward is computed from frames. ``defer``: the base reward is left NaN for the caller to score later
        (``Relabeller.score_pending``, a batch per episode instead of one frame per env every step)."""
        E = self.env.num_envs
        if not render and self.uses_pixels:
            raise ValueError("a pixel agent needs rendered frames")
        if defer and learned is not None:
            raise ValueError("an episode whose reward is scored later cannot sum its learned return now")
        scored = render or not self.reward_fn.spec.needs_frames  # else the base reward is NaN (not computable)
        state, frame = self.env.reset(render)
        ids = np.arange(self.episodes, self.episodes + E)
        self.episodes += E
        if on_reset is not None:
            on_reset(ids, frame)
        if not self.calibrated and scored:
            self.reward_fn.calibrate(frame)
            self.calibrated = True
        stack = [frame] * self.frame_stack
        res = EpisodeResult(np.zeros(E, bool), np.zeros(E), np.zeros(E))
        if record:
            res.record = {
                "states": [state],
                "frames": [frame],
                "actions": [],
                "env_reward": [],
                "learned": [],
                "success": [],
            }
        for t in range(self.horizon):
            t0 = time.perf_counter()
            action = policy(self.obs(state, stack))
            self.env.step_async(action, render)
            if during_step is not None:
                during_step()
            next_state, env_r, succ, next_frame = self.env.step_wait()
            t1 = time.perf_counter()
            if scored and not defer:  # frame: the reset frames (s_0)
                base = self.reward_fn.base(next_frame, env_r, succ, start=frame)
            else:
                base = np.full(E, np.nan, np.float32)
            self.time_reward += time.perf_counter() - t1
            res.success |= succ
            res.ret_env += env_r
            if learned is not None:
                r = learned(base, next_frame) if scored else base  # NaN where the reward needs the unrendered frames
                res.ret_learned += r
                if record:
                    for k, v in (("states", next_state), ("frames", next_frame), ("actions", action),
                                 ("env_reward", env_r), ("learned", r), ("success", succ)):  # fmt: skip
                        res.record[k].append(v)
            stop = after_step is not None and after_step(
                Transition(state, action, next_state, next_frame, base, env_r, succ, t, ids)
            )
            state, stack = next_state, stack[1:] + [next_frame]
            self.time_total += time.perf_counter() - t0
            if stop:
                break
        return res
