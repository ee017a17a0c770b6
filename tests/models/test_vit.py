"""DINOv2 ViTs from a local state_dict, and trained checkpoints of pretrained trunks loading without the file."""

import pytest
import torch

from vidreward.models import build_model
from vidreward.models.base import ModelConfig
from vidreward.models.encoder import EncoderConfig, Preprocess, build_encoder
from vidreward.models.frozen import load_checkpoint
from vidreward.models.vit import Attention, DinoViT


def dinov2_file(tmp_path, registers=4, prefix=""):
    torch.manual_seed(0)
    net = DinoViT(dim=64, depth=2, patch=14, n_pos=1 + 4 * 4, registers=registers)  # a 56 px grid, 4x4 patches
    for p in net.parameters():
        torch.nn.init.normal_(p, std=0.05)
    path = tmp_path / "dinov2_tiny_pretrain.pth"
    torch.save({prefix + k: v for k, v in net.state_dict().items()}, path)
    return path, net


def test_attention_matches_torch_multihead_attention():
    torch.manual_seed(0)
    ours = Attention(dim=128, heads=2)
    ref = torch.nn.MultiheadAttention(128, 2, batch_first=True)
    with torch.no_grad():  # DINOv2's qkv is [q; k; v] stacked, as torch's in_proj
        ref.in_proj_weight.copy_(ours.qkv.weight)
        ref.in_proj_bias.copy_(ours.qkv.bias)
        ref.out_proj.weight.copy_(ours.proj.weight)
        ref.out_proj.bias.copy_(ours.proj.bias)
    x = torch.randn(3, 7, 128)
    torch.testing.assert_close(ours(x), ref(x, x, x, need_weights=False)[0], atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("registers,prefix", [(4, ""), (0, "module.")])
def test_dinov2_loads_a_local_state_dict(tmp_path, registers, prefix):
    path, ref = dinov2_file(tmp_path, registers, prefix)
    cfg = EncoderConfig(kind="dinov2", resolution=56, pretrained_path=str(path))
    enc = build_encoder(cfg)
    assert enc.frozen and enc.net.width == 128 and len(enc.net.blocks) == 2
    torch.testing.assert_close(enc.net.pos_embed, ref.pos_embed)
    frames = torch.randint(0, 255, (2, 64, 64, 3), dtype=torch.uint8)
    x = Preprocess(cfg)(frames)
    with torch.no_grad():
        assert enc.trunk(x).shape == (2, 128) and enc(x).shape == (2, 128)
        torch.testing.assert_close(enc.trunk(x), ref(x))  # same weights, same features
        # 64 px is not a whole number of patches: resized to 70 (5x5), the 4x4 position grid interpolated.
        assert torch.isfinite(enc.trunk(torch.randn(1, 3, 64, 64))).all()


def test_dinov2_errors(tmp_path):
    with pytest.raises(ValueError, match="needs --pretrained-path"):
        EncoderConfig(kind="dinov2")
    torch.save({"conv1.weight": torch.zeros(1)}, tmp_path / "r18.pt")
    with pytest.raises(ValueError, match="not a DINOv2 ViT state_dict"):
        build_encoder(EncoderConfig(kind="dinov2", pretrained_path=str(tmp_path / "r18.pt")))
    path, net = dinov2_file(tmp_path)
    state = net.state_dict() | {"blocks.0.mlp.w12.weight": torch.zeros(1)}
    torch.save(state, tmp_path / "giant.pth")
    with pytest.raises(ValueError, match="SwiGLU"):
        build_encoder(EncoderConfig(kind="dinov2", pretrained_path=str(tmp_path / "giant.pth")))


def r3m_file(tmp_path):
    import torchvision

    net = torchvision.models.resnet50(weights=None)
    path = tmp_path / "model.pt"
    torch.save({"r3m": {f"module.convnet.{k}": v for k, v in net.state_dict().items()}}, path)
    return path


@pytest.mark.parametrize("kind", ["dinov2", "r3m"])
def test_trained_checkpoint_loads_after_the_weights_file_is_gone(tmp_path, kind):
    path = dinov2_file(tmp_path)[0] if kind == "dinov2" else r3m_file(tmp_path)
    model = build_model(
        "hold_r", ModelConfig(encoder=EncoderConfig(kind=kind, resolution=56, pretrained_path=str(path)))
    )
    ckpt = tmp_path / "best.pt"
    torch.save({"model": model.state_dict(), "model_name": "hold_r", "model_config": model.cfg.to_dict()}, ckpt)
    assert "weights" not in model.cfg.to_dict()["encoder"]
    path.unlink()  # e.g. the run copied to another machine
    loaded, _ = load_checkpoint(ckpt)
    assert loaded.encoder.frozen and loaded.cfg.encoder.pretrained_path is None
    frames = torch.randint(0, 255, (3, 64, 64, 3), dtype=torch.uint8)
    goal = torch.randint(0, 255, (1, 64, 64, 3), dtype=torch.uint8)
    model.eval(), loaded.eval()
    with torch.no_grad():
        torch.testing.assert_close(loaded.reward(frames, goal.expand(3, -1, -1, -1)),
                                   model.reward(frames, goal.expand(3, -1, -1, -1)))  # fmt: skip


def test_checkpoint_weights_do_not_bypass_validation():
    with pytest.raises(ValueError, match="resolution must be at least 16"):
        EncoderConfig(kind="dinov2", resolution=8, weights={})
