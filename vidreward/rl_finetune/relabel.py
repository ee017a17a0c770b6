"""Reward relabelling at sampling time: the stored base reward of each transition plus the term of the online
discriminator ``D``, which keeps learning, so it cannot be stored at collection (Rank2Reward Eq. 5, GAIL,
AIRL, VICE). Also owns D's updates: expert frames against the policy's replay frames.

With ``deferred`` scoring the collector stores training frames unscored (base NaN) and the frozen reward scores
them here, every frame collected since the last call in one call per episode: when a sampled batch first needs one
of them, and at the end of each episode (``score_pending``). Each frame is scored once, against its episode's
start frame, as at collection; a batch of up to ``E x horizon`` frames instead of ``E`` per env step, the same
rewards to float rounding."""

from __future__ import annotations

import time

import numpy as np

from vidreward.rl_finetune.replay import ReplayBuffer
from vidreward.rl_finetune.rewards import RewardFunction


class Relabeller:
    def __init__(self, reward_fn: RewardFunction, replay: ReplayBuffer, discriminator=None, positives=None,
                 deferred: bool = False):  # fmt: skip
        self.reward_fn, self.replay = reward_fn, replay
        self.discriminator, self.positives = discriminator, positives
        self._logits, self._version = np.zeros(0, np.float32), -1
        self.deferred = deferred
        self.scored = 0  # replay slots below this hold their base reward (deferred scoring)
        self.time_scoring = 0.0  # seconds in score_pending

    def score_pending(self) -> None:
        """Score the frames stored since the last call (deferred scoring), one reward call per episode."""
        rb, lo = self.replay, self.scored
        if not self.deferred or lo >= rb.size:
            return
        t0 = time.perf_counter()
        idx = np.arange(lo, rb.size)
        for e in np.unique(rb.episode[idx]):
            j = idx[rb.episode[idx] == e]
            rb.base[j] = self.reward_fn.base(rb.next_frame[j], rb.env_reward[j], rb.success[j],
                                             start=rb.reset_frames[int(e)])  # fmt: skip
        self.scored = rb.size
        self.time_scoring += time.perf_counter() - t0

    def logits(self, idx: np.ndarray) -> np.ndarray:
        """D's logits of replay frames ``idx``, cached per discriminator version: a frame is scored at most
        once between two D updates (the same frame is sampled many times by n-step returns and batches)."""
        if self._version != self.discriminator.updates or len(self._logits) < self.replay.capacity:
            self._logits = np.full(self.replay.capacity, np.nan, np.float32)
            self._version = self.discriminator.updates
        cache = self._logits
        flat = np.asarray(idx).ravel()
        todo = np.unique(flat[np.isnan(cache[flat])])
        if len(todo):
            cache[todo] = self.discriminator.logit(self.replay.next_frame[todo])
        return cache[idx]

    def rewards(self, idx: np.ndarray) -> np.ndarray:
        """Rewards of replay transitions ``idx`` under the current D."""
        if self.deferred and np.max(idx, initial=-1) >= self.scored:
            self.score_pending()
        logit = self.logits(idx) if self.discriminator is not None else None
        return self.reward_fn.total(self.replay.base[idx], logit)

    def online(self, base: np.ndarray, next_frame: np.ndarray) -> np.ndarray:
        """The reward of fresh transitions (evaluation episodes: not in the replay)."""
        logit = self.discriminator.logit(next_frame) if self.discriminator is not None else None
        return self.reward_fn.total(base, logit)

    def update_discriminator(self, rng: np.random.Generator, batch: int) -> dict:
        """One D step: ``batch`` expert frames (``positives``, an ``expert.ExpertPositives``) against ``batch``
        replay frames (negatives)."""
        pos = self.positives.sample(rng, batch)
        neg = self.replay.next_frame[rng.integers(0, self.replay.size, batch)]
        return self.discriminator.update(pos, neg)
