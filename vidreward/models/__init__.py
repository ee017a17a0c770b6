"""Reward models behind one interface, and the frozen reward API used by eval and RL.

``REWARD_MODELS`` maps a model name to its class; ``load_reward(path)`` serves any trained model frozen.
"""

from vidreward.models.base import ModelConfig, RewardModel
from vidreward.models.discriminator import SameClipDiscriminator
from vidreward.models.encoder import EncoderConfig
from vidreward.models.hold_c import HoldC
from vidreward.models.hold_r import HoldR
from vidreward.models.ranking import Ranking

REWARD_MODELS: dict[str, type[RewardModel]] = {
    "ranking": Ranking,
    "discriminator": SameClipDiscriminator,
    "hold_r": HoldR,
    "hold_c": HoldC,
}
# Named variants: registry name -> (class name, config overrides)
MODEL_VARIANTS: dict[str, dict] = {"ranking_goalfree": {"base": "ranking", "goal_conditioned": False}}


def build_model(name: str, cfg: ModelConfig) -> RewardModel:
    if name in MODEL_VARIANTS:
        v = dict(MODEL_VARIANTS[name])
        base = v.pop("base")
        for key, value in v.items():
            setattr(cfg, key, value)
        model = REWARD_MODELS[base](cfg)
        model.name = name
        return model
    if name not in REWARD_MODELS:
        raise ValueError(f"unknown model {name!r}; choose from {', '.join([*REWARD_MODELS, *MODEL_VARIANTS])}")
    return REWARD_MODELS[name](cfg)


from vidreward.models.frozen import FrozenReward, load_reward  # noqa: E402  (frozen imports build_model)

__all__ = [
    "MODEL_VARIANTS",
    "REWARD_MODELS",
    "EncoderConfig",
    "FrozenReward",
    "ModelConfig",
    "RewardModel",
    "build_model",
    "load_reward",
]  # fmt: skip
