"""The RL benchmark's reward columns: which ``vidreward rl --reward`` and flags a column name stands for.

A column is a ``vidreward rl`` reward, or a variant of an online-D reward named ``NAME[-holdH][-gpL][-sparse]``.
``bench_rl.py`` builds its commands from these names; ``rl_summary.py`` sets each variant beside its parent.
"""

from __future__ import annotations

import re

BENCH_REWARDS = (
    "sparse,pixel,hold_r,hold_c,rank2reward,rank2reward-hold0.5-gp10,rank2reward-hold0.5-gp10-sparse,gail,"
    "gail-hold0.5-gp10,gail-hold0.5-gp10-sparse,oracle"
)

# A reward column may name a variant of an online-D reward: ``NAME-holdH`` is ``NAME`` with ``--expert-hold H`` (a
# share H of D's positives from the expert clips' goal states), ``NAME-gpL`` with ``--disc-grad-penalty L``,
# ``NAME-sparse`` with ``--plus-sparse`` (the success reward added, HOLD's setting), in that order, e.g.
# ``gail-hold0.5-gp10-sparse``; its runs keep a folder of their own beside ``NAME``'s.
VARIANT = re.compile(r"^(rank2reward|gail|airl)(-hold[0-9]*\.?[0-9]+)?(-gp[0-9]*\.?[0-9]+)?(-sparse)?$")

VARIANT_FLAGS = (("-hold", "--expert-hold"), ("-gp", "--disc-grad-penalty"), ("-sparse", "--plus-sparse"))


def reward_variant(name: str) -> tuple[str, list[str]]:
    """The ``vidreward rl --reward`` of a reward column and the extra flags of its variant."""
    m = VARIANT.match(name)
    if not m:
        return name, []
    flags = []
    for part, (prefix, flag) in zip(m.groups()[1:], VARIANT_FLAGS):
        if part:
            value = part.removeprefix(prefix)
            flags += [flag, value] if value else [flag]
    return m.group(1), flags


def variant_parent(name: str) -> str:
    """What a variant is set beside in summary.md: a ``-sparse`` variant beside the same variant without the success
    reward, any other beside its plain reward."""
    if name.endswith("-sparse"):
        return name.removesuffix("-sparse")
    return reward_variant(name)[0]


def is_variant(name: str) -> bool:
    return reward_variant(name)[1] != []


def check_variant(name: str) -> None:
    """A reward column's name and a variant's values, or a ValueError (``vidreward rl``'s own checks, before any run
    starts)."""
    from vidreward.rl_finetune.discriminator import check_grad_penalty
    from vidreward.rl_finetune.expert import check_hold
    from vidreward.rl_finetune.rewards import REWARDS

    if reward_variant(name)[0] not in REWARDS:
        raise ValueError(
            f"not a vidreward rl reward ({', '.join(REWARDS)}) nor a variant of rank2reward, gail or airl "
            "(NAME[-holdH][-gpL][-sparse], in that order)"
        )
    m = VARIANT.match(name)
    if m and m.group(2):
        check_hold(float(m.group(2).removeprefix("-hold")))
    if m and m.group(3):
        check_grad_penalty(float(m.group(3).removeprefix("-gp")))
