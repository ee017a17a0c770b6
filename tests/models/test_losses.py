import numpy as np
import pytest
import torch
from factories import brightness_clips, write_frame_shards

from vidreward.datasets.sampler import ClipGroupSampler
from vidreward.models import REWARD_MODELS, EncoderConfig, FrozenReward, ModelConfig, build_model
from vidreward.models.encoder import Preprocess
from vidreward.models.hold_c import triplet_loss


def tiny_cfg(**kw):
    return ModelConfig(encoder=EncoderConfig(resolution=16, feature_dim=16, channels=8, augment=False), hidden=32, **kw)


def tiny_batch(g=4, k=4, size=16):
    rng = np.random.default_rng(0)
    frames = torch.from_numpy(rng.integers(0, 255, (g, k, size, size, 3), dtype=np.uint8))
    times = torch.tensor([[0.0, 0.5, 0.1, 0.6]] * g)
    return {"frames": frames, "times": times, "goal": frames[:, -1], "goal_time": torch.full((g,), 1.0),
            "same_label": torch.tensor([True, True, False, False])}  # fmt: skip


@pytest.mark.parametrize("name", list(REWARD_MODELS) + ["ranking_goalfree"])
def test_every_loss_is_finite_and_trains(name):
    torch.manual_seed(0)
    model = build_model(name, tiny_cfg())
    loss, metrics = model(tiny_batch())
    assert loss.ndim == 0 and torch.isfinite(loss)
    loss.backward()
    grads = [p.grad for p in model.parameters() if p.grad is not None]
    assert grads and any(g.abs().sum() > 0 for g in grads)
    assert all(torch.isfinite(torch.as_tensor(v)) or torch.isnan(torch.as_tensor(v)) for v in metrics.values())


def test_bradley_terry_loss_matches_formula():
    model = build_model("ranking", tiny_cfg())
    batch = tiny_batch(g=2)
    with torch.no_grad():
        fs, fg = model.encode_batch(batch)
        u = model.utility(fs, fg[:, None].expand(-1, 4, -1))
        t = batch["times"]
        terms = []
        for gi in range(2):
            for i in range(4):
                for j in range(4):
                    if t[gi, j] > t[gi, i]:
                        terms.append(-torch.nn.functional.logsigmoid(u[gi, j] - u[gi, i]))
                    elif t[gi, j] < t[gi, i]:
                        terms.append(-torch.nn.functional.logsigmoid(u[gi, i] - u[gi, j]))
        loss, _ = model(batch)
    assert loss.item() == pytest.approx(torch.stack(terms).mean().item(), rel=1e-5)


def test_triplet_loss_known_values():
    t = torch.tensor([[0.0, 1.0, 0.1, 1.1]])  # anchors at 0 and 1 s, positives 0.1 s later
    e = torch.tensor([[[0.0, 0.0], [5.0, 0.0], [0.0, 0.0], [5.0, 0.0]]])
    loss, _ = triplet_loss(e, t, margin=0.2, neg_window=0.4)
    assert loss.item() == pytest.approx(0.0, abs=1e-3)  # positives coincide, negatives 5 away
    collapsed = torch.zeros(1, 4, 2)
    loss, _ = triplet_loss(collapsed, t, margin=0.2, neg_window=0.4)
    assert loss.item() == pytest.approx(0.2, abs=1e-3)  # d_ap = d_an = 0 -> margin
    near = torch.tensor([[0.0, 0.0, 0.1, 0.1]])  # nothing beyond 0.4 s: no valid triplet
    loss, m = triplet_loss(e, near, margin=0.2, neg_window=0.4)
    assert loss.item() == 0.0 and m["triplets"].item() == 0


def test_sampler_windows_and_partners(tmp_path):
    clips = brightness_clips(6, 20)
    labels = {c: ("a" if i < 3 else "b") for i, c in enumerate(clips)}
    root = write_frame_shards(tmp_path / "s", clips, labels)
    s = ClipGroupSampler(root, list(clips), groups=8, frames_per_group=6, seed=3, hard_fraction=0.5)
    same = []
    for step in range(20):
        b = s.batch(step)
        t = b["times"].numpy()
        dt = np.abs(t[:, :3] - t[:, 3:])
        assert (dt <= 0.2 + 1e-6).all() and (dt > 0).all()  # positives within 0.2 s, never the anchor
        frames = b["frames"].numpy()
        assert not np.array_equal(b["goal"][0].numpy(), b["goal"][1].numpy())  # partners differ
        same.append(b["same_label"].numpy())
        np.testing.assert_array_equal(b["frames"].numpy(), s.batch(step)["frames"].numpy())  # deterministic
        assert frames.shape == (8, 6, 16, 16, 3)
    frac = np.concatenate(same).mean()
    assert 0.3 < frac < 0.95  # part hard (same label), part other label


def test_hold_c_embedding_is_unit_norm_so_scale_cannot_satisfy_the_margin():
    model = build_model("hold_c", tiny_cfg())
    feats = torch.randn(5, 16)
    z = model.embedding(feats)
    torch.testing.assert_close(z.norm(dim=-1), torch.ones(5))
    with torch.no_grad():
        before, _ = model(tiny_batch())
        model.embed.weight.mul_(4.0)
        model.embed.bias.mul_(4.0)
        after, _ = model(tiny_batch())
    assert after.item() == pytest.approx(before.item(), rel=1e-5)


def test_hold_r_trains_on_strictly_later_goals_only():
    """Self-pairs (goal = the frame itself, target 0) are out of the loss: the loss equals the squared error
    averaged over pairs with t_goal > t."""
    model = build_model("hold_r", tiny_cfg())
    batch = tiny_batch(g=2)
    with torch.no_grad():
        fs, fg = model.encode_batch(batch)
        t, gt = batch["times"], batch["goal_time"]
        terms = []
        for gi in range(2):
            goals = list(zip(torch.cat([fs[gi], fg[gi][None]]), torch.cat([t[gi], gt[gi][None]])))
            for i in range(4):
                for f_goal, t_goal in goals:
                    if t_goal > t[gi, i]:
                        pred = model.distance(fs[gi, i][None], f_goal[None])[0]
                        terms.append((pred - (t_goal - t[gi, i])) ** 2)
        loss, _ = model(batch)
    assert loss.item() == pytest.approx(torch.stack(terms).mean().item(), rel=1e-5)


def test_ranking_anchor_pulls_the_start_utility_to_zero():
    torch.manual_seed(0)
    model = build_model("ranking", tiny_cfg(anchor_weight=1.0))
    batch = {**tiny_batch(), "start": tiny_batch()["frames"][:, 0]}
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    with torch.no_grad():
        model.head[-1].bias.fill_(5.0)  # u far from 0 everywhere: BT alone would not care
    first = None
    for _ in range(150):
        loss, m = model(batch)
        first = first if first is not None else m["u_start"].item()
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert first > 4 and m["u_start"].item() < 0.3
    _, metrics = build_model("ranking", tiny_cfg(anchor_weight=0.0))(batch)
    assert "u_start" not in metrics


def test_augmentation_is_per_sample_and_identity_when_off():
    from vidreward.models.encoder import Preprocess

    torch.manual_seed(0)
    frames = torch.from_numpy(np.random.default_rng(0).integers(0, 255, (1, 16, 16, 3), dtype=np.uint8)).repeat(
        6, 1, 1, 1
    )
    pre = Preprocess(EncoderConfig(resolution=16))
    aug = pre(frames, augment=True)
    assert aug.shape == (6, 3, 16, 16)
    assert all(not torch.allclose(aug[0], aug[i]) for i in range(1, 6))  # each sample its own crop/colour
    off = Preprocess(EncoderConfig(resolution=16, crop_scale=1.0, shift_pad=0, color_jitter=0.0))
    torch.testing.assert_close(off(frames, augment=True), off(frames), atol=1e-5, rtol=0)
    assert torch.equal(pre(frames), Preprocess(EncoderConfig(resolution=16, augment=False))(frames, augment=True))


def test_ranking_reward_anchored_on_the_episode_start():
    """With the episode's first frame, the ranking reward is log sigmoid(u(s, g) - u(s_0, g)): log 1/2 at s_0."""
    from vidreward.models.frozen import FrozenReward, Rank2RewardCombined

    torch.manual_seed(0)
    rank = FrozenReward(build_model("ranking", tiny_cfg()))
    frames = tiny_batch()["frames"][0].numpy()  # (4, 16, 16, 3)
    goal, start = frames[-1], np.repeat(frames[:1], 4, 0)
    anchored = rank.reward(frames, goal, start)
    assert anchored[0] == pytest.approx(np.log(0.5), abs=1e-5)
    with torch.no_grad():
        m = rank.model
        u = m.utility(m.encode(torch.from_numpy(frames)), m.encode(torch.from_numpy(goal[None])).expand(4, -1))
    expected = torch.nn.functional.logsigmoid(u - u[0]).numpy()
    np.testing.assert_allclose(anchored, expected, atol=1e-5)
    np.testing.assert_allclose(rank.reward(frames, goal), torch.nn.functional.logsigmoid(u).numpy(), atol=1e-5)
    disc = FrozenReward(build_model("discriminator", tiny_cfg()))
    combined = Rank2RewardCombined(rank, disc, 0.5)
    np.testing.assert_allclose(
        combined.reward(frames, goal, start), anchored + 0.5 * disc.reward(frames, goal), atol=1e-5
    )


def test_frozen_reward_memo_is_keyed_by_content():
    """Goal and start features are memoised across calls (RL passes the same ones every step), by content."""
    from vidreward.models.frozen import FrozenReward

    torch.manual_seed(0)
    rank = FrozenReward(build_model("ranking", tiny_cfg()))
    frames = tiny_batch()["frames"][0].numpy()
    goal = frames[-1].copy()
    first = rank.reward(frames, goal)
    np.testing.assert_array_equal(rank.reward(frames, goal), first)
    goal[:] = 255 - goal  # the same array object, new content: encoded anew
    changed = rank.reward(frames, goal)
    assert not np.allclose(changed, first)
    fresh = FrozenReward(rank.model).reward(frames, goal)
    np.testing.assert_allclose(changed, fresh, atol=1e-6)
    assert len(rank._memo) == 2


def test_reward_matrix_reuses_the_last_call_by_content():
    """The eval stage scores a model alone and again inside an ensemble or Eq. 5: the second call on the same
    clip and goals is served from the first, a copy; other content is scored anew."""
    from vidreward.models.frozen import FrozenReward

    torch.manual_seed(0)
    rank = FrozenReward(build_model("ranking", tiny_cfg()))
    frames = tiny_batch()["frames"][0].numpy()
    goals = frames[[-1, 0]].copy()
    calls = []
    encode = rank.model.encode
    rank.model.encode = lambda x: calls.append(len(x)) or encode(x)
    first = rank.reward_matrix(frames, goals)
    n = len(calls)
    again = rank.reward_matrix(frames.copy(), goals.copy())  # other arrays, same content
    assert len(calls) == n
    np.testing.assert_array_equal(again, first)
    again[:] = 0  # a copy: the kept result is not the caller's array
    np.testing.assert_array_equal(rank.reward_matrix(frames, goals), first)
    goals[1] = 255 - goals[1]
    changed = rank.reward_matrix(frames, goals)
    assert len(calls) > n
    np.testing.assert_array_equal(changed[0], first[0])
    assert not np.allclose(changed[1], first[1])
    np.testing.assert_allclose(changed, FrozenReward(rank.model).reward_matrix(frames, goals), atol=1e-6)


@pytest.mark.parametrize("name", ["ranking", "hold_r", "discriminator"])
def test_relational_pairing_sees_only_the_frame_goal_difference(name):
    torch.manual_seed(0)
    model = build_model(name, tiny_cfg(pairing="relational")).eval()
    loss, _ = model(tiny_batch())
    assert torch.isfinite(loss)
    fs, fg, shift = torch.randn(5, 16), torch.randn(5, 16), torch.randn(1, 16)
    # Whatever the frame and goal share (a view's or a scene's look, in feature space) cannot move the reward...
    torch.testing.assert_close(model.reward_from_features(fs + shift, fg + shift), model.reward_from_features(fs, fg))
    # ...and every goal scored against itself gets the same head input, so the same value.
    at_goal = model.reward_from_features(fg, fg)
    torch.testing.assert_close(at_goal, at_goal[:1].expand(5))
    concat = build_model(name, tiny_cfg()).eval()
    assert not torch.allclose(concat.reward_from_features(fs + shift, fg + shift), concat.reward_from_features(fs, fg))


@pytest.mark.parametrize("name", ["ranking", "hold_r", "discriminator"])
def test_spatial_pairing_compares_the_feature_maps_location_by_location(name):
    torch.manual_seed(0)
    model = build_model(name, tiny_cfg(pairing="spatial"))
    assert model.spatial
    loss, _ = model(tiny_batch())
    loss.backward()
    assert torch.isfinite(loss) and model.encoder.convs[0].weight.grad.abs().sum() > 0
    model.eval()
    frames = torch.from_numpy(np.random.default_rng(1).integers(0, 255, (5, 16, 16, 3), dtype=np.uint8))
    fs = model.encode(frames)
    c = 2 * model.cfg.encoder.channels  # two maps of c channels, 8x8 and 4x4 locations, unit length per location
    assert fs.shape == (5, c * (64 + 16))
    torch.testing.assert_close(fs[:, : c * 64].view(5, c, 64).norm(dim=1), torch.ones(5, 64))
    fg = fs.flip(0)
    # The same rearrangement of locations in the frame and the goal (where on screen) leaves the reward alone...
    perm = torch.cat([torch.randperm(64), 64 + torch.randperm(16)])
    idx = torch.cat(
        [
            torch.arange(c)[:, None] * 64 + perm[None, :64],
            c * 64 + torch.arange(c)[:, None] * 16 + perm[None, 64:] - 64,
        ],
        1,
    )
    moved = lambda f: f.view(5, -1)[:, torch.cat([idx[:, :64].flatten(), idx[:, 64:].flatten()])]  # noqa: E731
    torch.testing.assert_close(model.reward_from_features(moved(fs), moved(fg)), model.reward_from_features(fs, fg))
    # ...every goal against itself is the same zero difference, so the same value...
    at_goal = model.reward_from_features(fg, fg)
    torch.testing.assert_close(at_goal, at_goal[:1].expand(5))
    # ...and a frame's reward depends on its goal.
    assert not torch.allclose(model.reward_from_features(fs, fg), model.reward_from_features(fs, fs.roll(1, 0)))


@pytest.mark.parametrize("pairing,shared", [("spatial", False), ("concat", True), ("relational", True)])
def test_a_partner_pair_of_clips_is_augmented_with_one_draw(pairing, shared):
    """Training augmentation (crop, shift, colour) must not misalign a frame and its goal, nor let alignment tell
    the goal's clip from its partner's (``--pairing spatial``, or ``--shared-draw``): with every image a copy of
    goal 0, groups 0 and 1 (a partner pair) encode every frame, goal and start frame alike after augmentation, while
    groups 2 and 3 (another pair, another draw) differ from them."""
    torch.manual_seed(0)
    enc = EncoderConfig(resolution=16, feature_dim=16, channels=8, shared_draw=shared)
    model = build_model("ranking", ModelConfig(encoder=enc, hidden=32, pairing=pairing)).train()
    assert model.aligned
    batch = tiny_batch()
    batch["frames"] = batch["frames"][:1, :1].expand(4, 4, -1, -1, -1).clone()
    batch["goal"] = batch["frames"][:, 0].clone()
    batch["start"] = batch["goal"].clone()
    fs, fg, f0 = model.encode_aligned(batch)
    assert fs.shape[:2] == (4, 4) and f0 is not None
    for g in (0, 1):
        torch.testing.assert_close(fs[g], fg[0].expand(4, -1))
        torch.testing.assert_close(f0[g], fg[0])
    assert (fs[2] - fg[0]).abs().sum() > 1e-3  # another draw: augmentation is on
    loss, _ = model(batch)
    assert torch.isfinite(loss)


def test_shared_draw_is_off_by_default_and_not_for_per_frame_models():
    assert not build_model("ranking", tiny_cfg()).aligned
    shared = ModelConfig(encoder=EncoderConfig(resolution=16, feature_dim=16, channels=8, shared_draw=True), hidden=32)
    assert not build_model("hold_c", shared).aligned and not build_model("ranking_goalfree", shared).aligned


def test_spatial_pairing_needs_the_conv_encoder_and_leaves_hold_c_per_frame():
    with pytest.raises(ValueError, match="--pairing spatial needs --encoder conv"):
        ModelConfig(encoder=EncoderConfig(kind="efficientnet_lite0"), pairing="spatial")
    for name in ("hold_c", "ranking_goalfree"):
        model = build_model(name, tiny_cfg(pairing="spatial"))
        assert not model.spatial and model.encode(torch.zeros(2, 16, 16, 3, dtype=torch.uint8)).shape == (2, 16)


def test_unknown_pairing_is_refused():
    with pytest.raises(ValueError, match="pairing must be one of concat, relational, early, early_concat, spatial"):
        tiny_cfg(pairing="film")
    with pytest.raises(ValueError, match="--pairing early needs --encoder conv"):
        ModelConfig(encoder=EncoderConfig(kind="efficientnet_lite0"), pairing="early")


@pytest.mark.parametrize("pairing", ["early", "early_concat"])
@pytest.mark.parametrize("name", ["ranking", "hold_r", "discriminator"])
def test_early_pairing_encodes_each_frame_with_its_goal(name, pairing):
    torch.manual_seed(0)
    model = build_model(name, tiny_cfg(pairing=pairing))
    assert model.early and model.encoder.convs[0].in_channels == 6
    assert (model.frame_encoder is not None) == (pairing == "early_concat")
    loss, _ = model(tiny_batch())
    loss.backward()
    assert torch.isfinite(loss) and model.encoder.convs[0].weight.grad.abs().sum() > 0
    model.eval()
    rng = np.random.default_rng(1)
    frames = torch.from_numpy(rng.integers(0, 255, (6, 16, 16, 3), dtype=np.uint8))
    rm = FrozenReward(model)
    r = rm.reward(frames, frames[0].numpy())
    # The reward of a frame depends on its goal (the pair is encoded together), and the matrix form agrees.
    assert not np.allclose(r, rm.reward(frames, frames[1].numpy()))
    np.testing.assert_allclose(rm.reward_matrix(frames, frames[:2])[0], r, atol=1e-5)


def test_early_pairing_leaves_hold_c_and_goal_free_ranking_per_frame():
    for name in ("hold_c", "ranking_goalfree"):
        model = build_model(name, tiny_cfg(pairing="early"))
        assert not model.early and model.encoder.convs[0].in_channels == 3


def test_stacked_frame_and_goal_are_augmented_alike():
    cfg = EncoderConfig(resolution=16, feature_dim=16, channels=8, rotate=20.0)
    pre = Preprocess(cfg)
    x = pre.resize(torch.from_numpy(np.random.default_rng(0).integers(0, 255, (8, 16, 16, 3), dtype=np.uint8)))
    torch.manual_seed(0)
    out = pre.normalise(torch.cat([x, x], 1), augment=True)
    torch.testing.assert_close(out[:, :3], out[:, 3:])  # same crop, shift, rotation and colour draws
    assert not torch.allclose(out[:, :3], pre.normalise(x))  # and augmented
    torch.manual_seed(0)
    torch.testing.assert_close(pre.normalise(x, augment=True), out[:, :3])  # as a single frame is


def test_weight_ema_follows_the_formula_swaps_in_and_back_and_resumes():
    from vidreward.nn import WeightEMA

    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.LayerNorm(4))
    net[1].weight.requires_grad_(False)  # frozen tensors are not averaged
    ema = WeightEMA(net.parameters(), decay=0.9)
    assert len(ema.shadow) == 3
    w = net[0].weight
    expected = w.detach().clone()
    for n in range(1, 6):
        with torch.no_grad():
            w.add_(1.0)
        ema.update()
        d = min(0.9, (1 + n) / (10 + n))
        expected = d * expected + (1 - d) * w.detach()
    torch.testing.assert_close(ema.shadow[0], expected)
    raw = w.detach().clone()
    with ema.applied():
        torch.testing.assert_close(net[0].weight, expected)  # the model itself holds the average
        assert net[0].weight is w  # same parameter object: the optimiser's state stays keyed to it
    torch.testing.assert_close(w, raw)
    with pytest.raises(RuntimeError), ema.applied():
        raise RuntimeError("validation failed")
    torch.testing.assert_close(w, raw)  # swapped back on an error too
    again = WeightEMA(net.parameters(), decay=0.5)
    again.load_state_dict(ema.state_dict())
    assert again.decay == 0.9 and again.updates == 5
    torch.testing.assert_close(again.shadow[0], expected)
    with pytest.raises(ValueError, match=r"decay must be in \(0, 1\)"):
        WeightEMA(net.parameters(), decay=1.0)
