"""The models learn the right thing, not only run: on clips built so that pixel distance fails (progress is a
small object moving while the global brightness and a distractor change at random), the ranking model orders
frames better than the pixel baseline and the discriminator tells the true goal's episode from others.

Both head pairings are trained. The concat heads may score a frame without its goal (the square's position alone
gives progress here); relational heads see only frame - goal feature differences, so the goal frame's own random
brightness and distractor enter every score: on this fixture they order frames less well (about 0.75 at 300 and
at 600 steps), still far above the pixel distance. Early fusion (the frame and its goal as one image) orders them
at 0.99. Spatial pairing (the frame's and the goal's feature maps compared location by location) is held to the
concat bar: its unit-length features per location discount the global brightness, the learned channels the blob."""

import numpy as np
import pytest
from factories import write_frame_shards

from vidreward.eval.evaluate import EvalConfig, evaluate
from vidreward.pipeline.train import TrainConfig, run_train

SIZE, FRAMES = 32, 12


def moving_object_clip(rng: np.random.Generator, row: int) -> np.ndarray:
    """A white 4x4 square moving left to right at ``row``; per frame a random background level and a random
    gray distractor blob, so the frame-to-goal pixel distance is dominated by nuisance."""
    out = np.empty((FRAMES, SIZE, SIZE, 3), np.uint8)
    for t, x in enumerate(np.linspace(2, SIZE - 6, FRAMES).round().astype(int)):
        img = np.full((SIZE, SIZE, 3), rng.uniform(30, 170), np.float32)
        img += rng.normal(0, 4, img.shape)
        dy, dx = rng.integers(0, SIZE - 8, 2)
        img[dy : dy + 8, dx : dx + 8] = rng.uniform(0, 120)
        img[row : row + 4, x : x + 4] = 255
        out[t] = np.clip(img, 0, 255).astype(np.uint8)
    return out


@pytest.fixture(scope="module", params=["concat", "relational", "early", "spatial"])
def result(request, tmp_path_factory):
    root = tmp_path_factory.mktemp(f"learns-{request.param}")
    rng = np.random.default_rng(0)
    clips, splits = {}, {}
    for i in range(36):
        clips[f"c{i:02d}"] = moving_object_clip(rng, int(rng.integers(2, SIZE - 6)))
        splits[f"c{i:02d}"] = "test" if i >= 28 else ("validation" if i >= 24 else "train")
    shards = write_frame_shards(root / "shards", clips, {c: "slide" for c in clips}, splits)
    # Early fusion's discriminator encodes every (frame, goal) pair and learns the same-label counterfactual more
    # slowly: at 300 steps its cf_auroc_same_label ranged 0.64-0.90 with the thread count, the seed and the CPU
    # (0.67 on an AVX2-only EPYC, above 0.7 on the AVX-512 machines before), at 600 steps 0.91.
    disc_steps = {"discriminator": 600} if request.param == "early" else {}
    run_train(TrainConfig(shards=shards, output=root / "run", models=["ranking", "discriminator"], steps=300,
                          model_steps=disc_steps, val_every=100, resolution=SIZE, groups=16, frames_per_group=6,
                          num_workers=0, threads=2, pairing=request.param))  # fmt: skip
    metrics = evaluate(EvalConfig(run=root / "run", shards=shards, output=root / "out", split="test",
                                  models=["ranking", "discriminator"], counterfactuals=3))["metrics"]["models"]  # fmt: skip
    return {**metrics, "pairing": request.param}


def test_pixel_distance_fails_on_this_fixture(result):
    assert result["pixel"]["voc"] < 0.5


def test_ranking_orders_frames_where_pixel_distance_fails(result):
    assert result["ranking"]["voc"] > (0.7 if result["pairing"] == "relational" else 0.8)
    assert result["ranking"]["voc"] > result["pixel"]["voc"] + 0.3


def test_discriminator_tells_the_goal_episode(result):
    assert result["discriminator"]["cf_auroc_same_label"] > 0.7  # same task, another episode's goal
