"""The sampler removes the viewpoint shortcut instead of rewarding it: on clips whose scene is the same in
every episode and whose only per-clip difference is the camera pose (shared by groups of episodes), a
discriminator trained with pose-matched negatives has nothing to learn and stays at chance even on goals
from other poses, while the same discriminator trained without pose information learns to match poses."""

import numpy as np
import pytest
from factories import write_frame_shards

from vidreward.eval.metrics import paired_cf_auroc
from vidreward.models import load_reward
from vidreward.pipeline.train import TrainConfig, run_train

SIZE, FRAMES, POSES = 24, 8, 4


def posed_clip(rng: np.random.Generator, pose: int) -> np.ndarray:
    """A square sliding along the same path in every episode, seen from ``pose``: a pose-specific shift of
    the whole image and a pose-specific tint of the background."""
    tint = np.array([[60, 90, 120], [120, 60, 90], [90, 120, 60], [100, 100, 100]][pose], np.float32)
    out = np.empty((FRAMES, SIZE, SIZE, 3), np.uint8)
    for t in range(FRAMES):
        img = np.broadcast_to(tint, (SIZE, SIZE, 3)) + rng.normal(0, 6, (SIZE, SIZE, 3))
        x = 2 + 2 * t + pose  # the viewpoint shifts the scene
        img[10:14, x : x + 4] = 240
        out[t] = np.clip(img, 0, 255).astype(np.uint8)
    return out


def train_disc(root, with_pose: bool, pairing: str = "concat", seed: int = 0):
    rng = np.random.default_rng(0)
    clips, cols = {}, {"pose": {}, "source_video": {}}
    for i in range(32):
        cid = f"c{i:02d}"
        clips[cid] = posed_clip(rng, i % POSES)
        cols["pose"][cid], cols["source_video"][cid] = f"corner/p{i % POSES}", cid
    if not with_pose:
        cols.pop("pose")
    shards = write_frame_shards(root / "shards", clips, {c: "slide" for c in clips}, columns=cols)
    run_train(TrainConfig(shards=shards, output=root / "run", models=["discriminator"], steps=150, val_every=150,
                          resolution=SIZE, groups=16, frames_per_group=4, num_workers=0, threads=2,
                          pairing=pairing, seed=seed))  # fmt: skip
    return load_reward(root / "run" / "discriminator"), clips


def other_pose_auroc(disc, clips) -> float:
    """Paired AUROC of each clip's frames under its own goal vs under the goal of a clip from the next pose."""
    ids = list(clips)
    true, cf = [], []
    for i, cid in enumerate(ids):
        other = ids[(i + 1) % len(ids)]  # the next clip: another episode, another pose
        true.append(disc.reward(clips[cid], clips[cid][-1]))
        cf.append([disc.reward(clips[cid], clips[other][-1])])
    return paired_cf_auroc(true, cf)


@pytest.mark.parametrize("with_pose", [True, False])
def test_pose_matched_negatives_remove_the_viewpoint_shortcut(tmp_path, with_pose):
    disc, clips = train_disc(tmp_path, with_pose)
    score = other_pose_auroc(disc, clips)
    if with_pose:
        assert 0.3 < score < 0.7, score  # nothing but the pose separates clips: chance
    else:
        assert score > 0.8, score  # unmatched negatives teach the discriminator to match viewpoints


def test_early_fusion_stays_at_chance_on_another_poses_goal(tmp_path):
    """The frame and its goal in one image: a goal from another pose is a misaligned pair no training pair was
    (relational pairing extrapolates such differences to 0.23, docs/BENCHMARKS.md). Early fusion stays near chance;
    single seeds spread (0.70, 0.38, 0.52 for seeds 0-2), so two are averaged."""
    scores = []
    for seed in (0, 1):
        disc, clips = train_disc(tmp_path / f"s{seed}", True, pairing="early", seed=seed)
        scores.append(other_pose_auroc(disc, clips))
    assert 0.3 < np.mean(scores) < 0.7, scores
