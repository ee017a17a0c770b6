"""Reward functions for RL, from frozen video rewards (``load_reward``) and online discriminators.

A reward has two parts: ``base(frames, env_reward, success)``, computed once when a transition is
collected (frozen models never change), and, for discriminator rewards, a term computed from the
current online ``D`` when a batch is sampled (``relabel``), because ``D`` keeps changing.

- ``sparse``: 1 on success else 0.   ``oracle``: Meta-World's dense reward.
- ``ranking``: ``log p_RF(s', g)`` (goal-free ``u(s')`` when the model has no goal input).
- ``rank2reward``: Rank2Reward Eq. 5, ``log p_RF(s') + alpha * (log D(s') - log(1 - D(s')))``.
- ``hold_r``, ``hold_c``: HOLD Eq. 4, ``-max(0, d(s', g) - d(g, g)) / T``, ``T`` calibrated so initial
  frames score about -1/3; ``plus_sparse`` adds the sparse reward (the HOLD paper's setting) to any learned
  reward, the online-D rewards included (their base is then the success flag).
- ``pixel``: the baseline distance in the same form, ``-||s' - g|| / T`` (RMS over pixels), ``T`` calibrated alike;
  ``random_encoder``: likewise in the features of a randomly initialised conv encoder (``vidreward.eval.baselines``).
- ``constant``: -1/3 at every step, the level the distance rewards are calibrated to on the initial frames, and
  nothing else: the control for HOLD's form paying a negative offset (with ``plus_sparse``: sparse shifted by -1/3),
  which can change how SAC explores without saying anything about the task.
- ``gail``: ``-log(1 - D(s'))``; ``airl``: ``log D - log(1 - D)``; ``vice``: ``log D(s')`` with ``D``
  trained on expert goal frames only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

DISC_FORMS = {
    "rank2reward": lambda logit: logit,  # weighted by alpha, added to log p_RF
    "gail": lambda logit: np.logaddexp(0.0, logit),  # -log(1 - sigmoid(x)) = softplus(x)
    "airl": lambda logit: logit,  # log D - log(1 - D)
    "vice": lambda logit: -np.logaddexp(0.0, -logit),  # log sigmoid(x)
}
MODEL_REWARDS = {"ranking": "ranking", "rank2reward": "ranking", "hold_r": "hold_r", "hold_c": "hold_c"}
BASELINE_REWARDS = ("pixel", "random_encoder")  # untrained distances (vidreward.eval.baselines.BASELINES)
DISTANCE_REWARDS = ("hold_r", "hold_c", *BASELINE_REWARDS)  # HOLD Eq. 4's form: T calibrated on the initial frames
INITIAL_LEVEL = -1.0 / 3.0  # the distance rewards' mean on the initial frames once T is calibrated; ``constant``'s
FRAME_FREE_REWARDS = ("sparse", "oracle", "constant")  # from the simulator alone: no frames, model or expert clips
REWARDS = ("sparse", "oracle", "constant", "ranking", "rank2reward", "hold_r", "hold_c", "gail", "airl", "vice",
           *BASELINE_REWARDS)  # fmt: skip


@dataclass
class RewardSpec:
    name: str
    alpha: float = 0.5
    plus_sparse: bool = False

    def __post_init__(self) -> None:
        if self.name not in REWARDS:
            raise ValueError(f"unknown --reward {self.name!r}; choose from {', '.join(REWARDS)}")
        if self.plus_sparse and self.name in ("sparse", "oracle"):
            raise ValueError(
                f"--plus-sparse adds the success reward to a learned reward; --reward {self.name} has none"
            )
        if self.name == "constant" and not self.plus_sparse:
            raise ValueError(
                "--reward constant pays nothing about the task by itself; it is a control for --plus-sparse"
            )

    @property
    def uses_disc(self) -> bool:
        return self.name in DISC_FORMS

    @property
    def uses_model(self) -> bool:
        return self.name in MODEL_REWARDS

    @property
    def scores_frames(self) -> bool:
        """Whether the base reward is a frozen model's or a baseline distance's score of each frame."""
        return self.name in MODEL_REWARDS or self.name in BASELINE_REWARDS

    @property
    def needs_frames(self) -> bool:
        """False for rewards computed from the simulator alone (no rendering needed to collect them)."""
        return self.name not in FRAME_FREE_REWARDS


MIN_HOLD_SCALE = 1e-3  # smallest T accepted: below it the initial frames are already "at the goal"


class RewardFunction:
    """``base`` at collection, ``total`` at sampling. ``model`` is a frozen reward (``load_reward``), ``baseline``
    the untrained distance of a ``BASELINE_REWARDS`` reward."""

    def __init__(self, spec: RewardSpec, model=None, goal: np.ndarray | None = None, baseline=None):
        self.spec, self.model, self.goal, self.baseline = spec, model, goal, baseline
        if spec.name in BASELINE_REWARDS and baseline is None:
            raise ValueError(f"--reward {spec.name} needs its baseline distance")
        self.scale = 1.0  # HOLD's T
        if spec.uses_model and model is None:
            raise ValueError(f"--reward {spec.name} needs a trained model (--reward-run)")

    def calibrate(self, initial_frames: np.ndarray) -> None:
        """HOLD: choose ``T`` so the mean reward of initial frames is -1/3. Refuses a degenerate scale (initial
        frames already scored as the goal, e.g. a model whose distances are clamped to 0): dividing by a tiny
        ``T`` would blow every reward up by orders of magnitude."""
        if self.spec.name in DISTANCE_REWARDS:
            raw = self._raw(initial_frames)
            scale = float(raw.mean() / INITIAL_LEVEL)
            if not np.isfinite(scale) or scale < MIN_HOLD_SCALE:
                raise ValueError(
                    f"cannot calibrate {self.spec.name}'s T: initial frames score {raw.mean():.3g} against the goal "
                    f"(need < {MIN_HOLD_SCALE * INITIAL_LEVEL:.3g}); the model sees no distance to the goal from the start "
                    "(check --goal-image and the reward run)"
                )
            self.scale = scale

    def base(self, frames: np.ndarray, env_reward: np.ndarray, success: np.ndarray, start: np.ndarray | None = None
             ) -> np.ndarray:  # fmt: skip
        """Collection-time reward of ``frames`` (E, H, W, 3); ``start``: each env's episode reset frame, Rank2Reward's
        ``s_0`` for the ranking term."""
        name = self.spec.name
        if name == "sparse":
            return success.astype(np.float32)
        if name == "oracle":
            return env_reward.astype(np.float32)
        if name == "constant":
            r = np.full(len(success), INITIAL_LEVEL, np.float32)
        elif self.spec.scores_frames:
            r = self._raw(frames, start) / self.scale
        else:  # gail / airl / vice: all in the D term, added at sampling
            r = np.zeros(len(frames), np.float32)
        if self.spec.plus_sparse:
            r = r + success.astype(np.float32)
        return r.astype(np.float32)

    def _raw(self, frames: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
        """The frozen reward's own score, before HOLD's ``T`` and the sparse term."""
        if self.spec.name in BASELINE_REWARDS:
            return self.baseline.reward(frames, self.goal)
        goal = self.goal if getattr(self.model, "needs_goal", True) else None
        # Frozen rewards use ``start`` where their model is anchored on it (ranking) and ignore it otherwise.
        return self.model.reward(frames, goal) if start is None else self.model.reward(frames, goal, start)

    def total(self, base: np.ndarray, disc_logit: np.ndarray | None) -> np.ndarray:
        if not self.spec.uses_disc:
            return base
        return (base + disc_term(self.spec, disc_logit)).astype(np.float32)


def disc_term(spec: RewardSpec, disc_logit: np.ndarray) -> np.ndarray:
    """The online D's part of ``spec``'s reward for D's logits: its form (``DISC_FORMS``), weighted by alpha in
    Rank2Reward's Eq. 5."""
    term = DISC_FORMS[spec.name](disc_logit)
    return spec.alpha * term if spec.name == "rank2reward" else term


def frozen_reward(spec: RewardSpec, goal: np.ndarray | None, size: int, reward_run: Path | None = None,
                  device: str = "cpu", model_folder: str | None = None) -> RewardFunction:  # fmt: skip
    """The ``RewardFunction`` of ``spec`` with its frozen parts built: the trained model of ``reward_run`` that the
    reward reads (``model_folder``, default ``MODEL_REWARDS``'s) and, for ``BASELINE_REWARDS``, the baseline distance
    at ``size``."""
    model = baseline = None
    if spec.uses_model and reward_run is not None:  # without a run, RewardFunction says what is missing
        from vidreward.models import load_reward

        model = load_reward(Path(reward_run) / (model_folder or MODEL_REWARDS[spec.name]), device=device)
    if spec.name in BASELINE_REWARDS:
        from vidreward.eval.baselines import BASELINES

        baseline = BASELINES[spec.name](size)
    return RewardFunction(spec, model, goal, baseline)
