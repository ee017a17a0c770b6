"""Frozen pretrained encoders: EfficientNet-Lite0's ImageNet weights load offline from the wheel, and the
feature cache is read on a second run and invalidated by a changed encoder or resolution."""

import numpy as np
import pytest
import torch
from factories import brightness_clips, write_frame_shards

from vidreward.datasets import FrameShards
from vidreward.models import ModelConfig, build_model
from vidreward.models.encoder import EncoderConfig, efficientnet_lite0
from vidreward.models.feature_cache import attach_feature_cache
from vidreward.pipeline.train import TrainConfig, run_train


def test_efficientnet_lite0_imagenet_weights_offline():
    """Grace Hopper (matplotlib's sample photo, the TensorFlow tutorials' test image) is a military uniform (652)."""
    import matplotlib.cbook as cbook
    from PIL import Image

    enc = efficientnet_lite0(EncoderConfig(kind="efficientnet_lite0", resolution=224)).eval()
    img = Image.open(cbook.get_sample_data("grace_hopper.jpg")).convert("RGB").resize((224, 224), Image.BILINEAR)
    x = torch.from_numpy(np.asarray(img).copy()).permute(2, 0, 1)[None].float() / 255
    with torch.no_grad():
        logits = enc.net.model((x - 0.5) / 0.5)  # the full classifier; vidreward uses the trunk before it
    assert int(logits.argmax()) == 652
    assert enc.frozen and not any(p.requires_grad for p in enc.net.parameters())
    assert all(p.requires_grad for p in enc.proj.parameters())


def test_frozen_trunk_stays_in_eval_mode_and_finetune_trains_it():
    model = build_model("hold_r", ModelConfig(encoder=EncoderConfig(kind="efficientnet_lite0", resolution=32)))
    model.train()
    assert not model.encoder.net.training and model.encoder.proj.training
    tuned = build_model("hold_r", ModelConfig(encoder=EncoderConfig(kind="efficientnet_lite0", resolution=32,
                                                                    finetune=True)))  # fmt: skip
    tuned.train()
    assert not tuned.encoder.frozen and tuned.encoder.net.training
    assert all(p.requires_grad for p in tuned.encoder.net.parameters())


def _model(resolution: int):
    return build_model("ranking", ModelConfig(encoder=EncoderConfig(kind="efficientnet_lite0", resolution=resolution)))


def test_feature_cache_is_reused_and_invalidated(tmp_path):
    clips = brightness_clips(4, 6, size=32)
    shards = FrameShards(write_frame_shards(tmp_path / "s", clips))
    ids = list(clips)
    model = _model(32)
    first = attach_feature_cache([model], shards, ids, 32)
    assert first.computed == len(first) == 4 * 6
    frames = torch.from_numpy(shards.frames("clip00"))  # the decoded frames the cache holds
    cached = model.encode(frames)
    assert first.computed == 24  # a hit
    model.feature_cache = None
    np.testing.assert_allclose(cached.detach().numpy(), model.encode(frames).detach().numpy(), atol=1e-5)
    # A second run reads the features from disk: nothing runs through the trunk.
    again = attach_feature_cache([_model(32)], shards, ids, 32)
    assert again.computed == 0 and len(again) == 24
    # Another resolution is another key (a fresh cache); so are other weights.
    other = attach_feature_cache([_model(48)], shards, ids, 48)
    assert other.computed == 24
    changed = _model(32)
    torch.nn.init.constant_(changed.encoder.net.model._conv_stem.weight, 0.01)
    assert attach_feature_cache([changed], shards, ids, 32).computed == 24
    assert len(list((tmp_path / "s" / "features").iterdir())) == 3
    # A conv (trained) encoder has no cache.
    assert attach_feature_cache([build_model("ranking", ModelConfig())], shards, ids, 32) is None


def test_training_a_head_on_cached_features_never_misses(tmp_path, caplog):
    clips = brightness_clips(6, 8, size=32)
    splits = {c: "validation" if i == 5 else "train" for i, c in enumerate(clips)}
    root = write_frame_shards(tmp_path / "s", clips, splits=splits)
    cfg = TrainConfig(shards=root, output=tmp_path / "run", models=["hold_r"], steps=6, groups=4, frames_per_group=4,
                      val_every=3, resolution=32, encoder="efficientnet_lite0", cross_view_prob=0.0)  # fmt: skip
    assert not cfg.model_config().encoder.augment  # a frozen trunk is not augmented
    with caplog.at_level("INFO"):
        run_train(cfg)
    assert "0 frames ran through the frozen trunk during training and validation" in caplog.text
    with pytest.raises(ValueError, match="needs --pretrained-path"):
        EncoderConfig(kind="r3m")


def test_repeated_frames_in_one_batch_are_one_row_and_survive_save_and_load(tmp_path):
    from vidreward.models.feature_cache import FeatureCache

    cache = FeatureCache(3)
    frames = torch.zeros(4, 2, 2, 3, dtype=torch.uint8)
    frames[2] = 7  # frames 0, 1, 3 identical (a pause), frame 2 different
    compute = lambda f: f.float().flatten(1)[:, :3]
    out = cache.get(frames, compute)
    assert len(cache) == 2 and cache.table.shape == (2, 3) and cache.computed == 4
    np.testing.assert_array_equal(out.numpy()[[0, 1, 3]], 0)
    np.testing.assert_array_equal(out.numpy()[2], 7)
    cache.save(tmp_path / "c")
    back = FeatureCache.load(tmp_path / "c", 3, {})
    np.testing.assert_array_equal(back.get(frames, compute).numpy(), out.numpy())
    assert back.computed == 0
