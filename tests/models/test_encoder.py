import pytest
import torch

from vidreward.models.encoder import EncoderConfig, Preprocess, build_encoder


def test_resnet_loads_weights_from_a_local_file(tmp_path):
    import torchvision

    net = torchvision.models.resnet18(weights=None)
    torch.nn.init.constant_(net.conv1.weight, 0.123)
    path = tmp_path / "r18.pt"
    torch.save(net.state_dict(), path)
    enc = build_encoder(EncoderConfig(kind="resnet18", resolution=32, pretrained_path=str(path)))
    assert torch.allclose(enc.net.conv1.weight, torch.full_like(enc.net.conv1.weight, 0.123))
    x = Preprocess(EncoderConfig(kind="resnet18", resolution=32))(torch.zeros(2, 40, 40, 3, dtype=torch.uint8))
    assert enc(x).shape == (2, 128)


def test_wrong_or_missing_weights_file(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        EncoderConfig(kind="resnet18", pretrained_path=str(tmp_path / "none.pt"))
    bad = tmp_path / "bad.pt"
    torch.save({"something": torch.zeros(1)}, bad)
    with pytest.raises(ValueError, match="not a torchvision resnet18"):
        build_encoder(EncoderConfig(kind="resnet18", pretrained_path=str(bad)))


def test_preprocess_resizes_normalises_and_augments():
    pre = Preprocess(EncoderConfig(resolution=16, shift_pad=2, color_jitter=0.2))
    frames = torch.full((4, 32, 48, 3), 255, dtype=torch.uint8)
    x = pre(frames)
    assert x.shape == (4, 3, 16, 16) and torch.allclose(x, torch.ones_like(x))  # white -> +1
    torch.manual_seed(0)
    ramp = torch.arange(16, dtype=torch.uint8).repeat(16, 1)[..., None].expand(16, 16, 3) * 10
    aug = pre(ramp[None].repeat(8, 1, 1, 1), augment=True)
    assert aug.shape == (8, 3, 16, 16) and not torch.allclose(aug[0], aug[1])


def test_hflip_mirrors_whole_samples_left_right():
    plain = dict(resolution=16, crop_scale=1.0, shift_pad=0, color_jitter=0.0)
    ramp = torch.arange(16, dtype=torch.uint8).repeat(16, 1)[..., None].expand(16, 16, 3) * 10
    frames = ramp[None].repeat(64, 1, 1, 1)
    x = Preprocess(EncoderConfig(**plain))(frames)
    always = Preprocess(EncoderConfig(**plain, hflip=1.0))(frames, augment=True)
    torch.testing.assert_close(always, x.flip(-1), atol=1e-5, rtol=0)
    assert not torch.allclose(always, x)  # the ramp runs the other way
    torch.manual_seed(0)
    half = Preprocess(EncoderConfig(**plain, hflip=0.5))
    stacked = torch.cat([half.resize(frames)] * 2, dim=1)  # a frame and its goal stacked (early pairing)
    out = half.normalise(stacked, augment=True)
    mirrored = (out[:, :3] - x.flip(-1)).abs().amax(dim=(1, 2, 3)) < 1e-5
    assert 16 < int(mirrored.sum()) < 48  # about half the samples
    torch.testing.assert_close(out[:, 3:], out[:, :3])  # stacked images share the draw
    assert torch.equal(half(frames), x)  # never at eval
    with pytest.raises(ValueError, match="--hflip"):
        EncoderConfig(hflip=1.5)


def test_r3m_checkpoint_layout(tmp_path):
    """R3M saves ``{"r3m": {"module.convnet.<torchvision key>": ...}}``; its depth is read from the keys."""
    import torchvision

    net = torchvision.models.resnet18(weights=None)
    torch.nn.init.constant_(net.layer1[0].conv1.weight, 0.05)
    path = tmp_path / "model.pt"
    torch.save({"r3m": {f"module.convnet.{k}": v for k, v in net.state_dict().items()} | {"module.lang.w": torch.zeros(1)}},
               path)  # fmt: skip
    enc = build_encoder(EncoderConfig(kind="r3m", resolution=32, pretrained_path=str(path)))
    assert enc.frozen and torch.allclose(enc.net.layer1[0].conv1.weight, torch.full((64, 64, 3, 3), 0.05))
    torch.save({"r3m": {"module.other": torch.zeros(1)}}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="not an R3M checkpoint"):
        build_encoder(EncoderConfig(kind="r3m", pretrained_path=str(tmp_path / "bad.pt")))


def _blob_angles(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Angle (degrees) and radius in pixels of each image's brightness centroid about the image centre, (B, 1, H, W)."""
    h, w_ = x.shape[-2:]
    r, c = (torch.arange(n, dtype=torch.float32) - (n - 1) / 2 for n in (h, w_))
    w = x[:, 0] / x[:, 0].sum(dim=(1, 2), keepdim=True)
    cy, cx = (w * r[:, None]).sum(dim=(1, 2)), (w * c[None, :]).sum(dim=(1, 2))
    return torch.rad2deg(torch.atan2(cy, cx)), torch.hypot(cx, cy)


def test_rotation_turns_each_frame_about_the_centre_by_at_most_the_limit():
    from vidreward.nn import random_crop_shift

    x = torch.zeros(400, 1, 33, 33)
    x[:, :, 15:18, 25:28] = 1.0  # a blob 10 px right of the centre: angle 0
    torch.manual_seed(0)
    same = random_crop_shift(x, 1.0, 0)
    assert torch.allclose(same, x, atol=1e-5)  # no rotation asked for: the identity
    for limit in (30.0, 180.0):
        ang, rad = _blob_angles(random_crop_shift(x, 1.0, 0, max_rotation=limit))
        assert torch.allclose(rad, torch.full_like(rad, 10.0), atol=0.6)  # turned, not moved off its circle
        assert ang.abs().max() <= limit + 1.5 and ang.abs().max() >= 0.8 * limit  # fills the range, stays in it
        assert ang.std() > limit / 3  # per frame, not one angle for the batch
    wide = torch.zeros(400, 1, 33, 49)
    wide[:, :, 15:18, 33:36] = 1.0  # 10 px right of the centre of a wide image
    ang, rad = _blob_angles(random_crop_shift(wide, 1.0, 0, max_rotation=90.0))
    assert torch.allclose(rad, torch.full_like(rad, 10.0), atol=0.6) and ang.abs().max() >= 72  # a rotation in pixels
    with pytest.raises(ValueError, match="rotate"):
        random_crop_shift(x, 1.0, 2, whole_pixels=True, max_rotation=10.0)
    with pytest.raises(ValueError, match="--rotate"):
        EncoderConfig(rotate=270)


def test_train_rotate_reaches_the_encoder_and_is_off_for_a_frozen_trunk(tmp_path):
    import dataclasses

    from vidreward.pipeline.train import TrainConfig

    enc = TrainConfig(shards=tmp_path, output=tmp_path / "run", rotate=45.0).model_config().encoder
    assert enc.rotate == 45.0 and enc.augment
    frozen = TrainConfig(shards=tmp_path, output=tmp_path / "run", rotate=45.0, encoder="efficientnet_lite0")
    assert not frozen.model_config().encoder.augment  # a frozen trunk's cached features are never augmented
    pre = Preprocess(dataclasses.replace(enc, shift_pad=0, crop_scale=1.0, color_jitter=0.0))
    frames = torch.zeros(256, 16, 16, 3, dtype=torch.uint8)
    frames[:, 7:9, 12:15] = 255  # right of the centre: angle 0
    torch.manual_seed(0)
    ang, _ = _blob_angles(pre(frames, augment=True)[:, :1] + 1)
    assert 36 <= ang.abs().max() <= 47
    assert torch.allclose(_blob_angles(pre(frames)[:, :1] + 1)[0], torch.zeros(256), atol=1e-3)  # eval: upright


def test_bf16_training_forward_is_close_to_fp32_and_eval_stays_exact():
    from vidreward.models import ModelConfig, build_model

    torch.manual_seed(0)
    model = build_model("ranking", ModelConfig(encoder=EncoderConfig(resolution=32, augment=False)))
    frames = torch.randint(0, 256, (6, 32, 32, 3), dtype=torch.uint8)
    model.train()
    ref = model.encode(frames)
    model.train_bf16 = True
    low = model.encode(frames)
    assert low.dtype == torch.float32  # heads and losses see fp32
    assert not torch.equal(low, ref) and (low - ref).abs().max() < 0.1  # bf16-rounded, LayerNorm'd features
    model.eval()  # validation and serving: fp32 whatever training used
    with torch.no_grad():
        assert torch.equal(model.encode(frames), ref)


def test_affine_grid_matches_torch_for_any_affine_map_and_shape():
    import torch.nn.functional as F

    from vidreward.nn import affine_grid

    torch.manual_seed(0)
    theta = torch.randn(16, 2, 3)
    for h, w in ((64, 64), (33, 49), (1, 7)):
        ours, ref = affine_grid(theta, h, w), F.affine_grid(theta, [16, 3, h, w], align_corners=False)
        assert ours.shape == ref.shape == (16, h, w, 2)
        assert torch.allclose(ours, ref, atol=1e-5)


def test_colour_jitter_is_saturation_then_contrast_then_gain():
    from vidreward.models.encoder import _jitter

    torch.manual_seed(0)
    x = torch.rand(32, 2, 3, 9, 11)  # two images stacked per sample share the draws
    sat, con = 1 + 0.4 * (torch.rand(32, 1, 1, 1, 1) - 0.5), 1 + 0.4 * (torch.rand(32, 1, 1, 1, 1) - 0.5)
    gain = (1 + 0.4 * (torch.rand(32, 1, 1, 1, 1) - 0.5)) * (1 + 0.2 * (torch.rand(32, 1, 3, 1, 1) - 0.5))
    gray = x.mean(dim=2, keepdim=True)
    y = gray + (x - gray) * sat  # saturation about the grey image
    mean = y.mean(dim=(2, 3, 4), keepdim=True)
    ref = (((y - mean) * con + mean) * gain).clamp(0, 1)  # contrast about the image mean, then brightness and gains
    out = _jitter(x, sat, con, gain)
    assert torch.allclose(out, ref, atol=1e-6) and out.min() >= 0 and out.max() <= 1
    assert not torch.allclose(out, x.clamp(0, 1), atol=1e-2)  # it does change the colours
