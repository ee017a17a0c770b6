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
