"""One image pipeline from video to RL: an expert episode rendered by render-demos, written as VP9, sharded
and read back, against the same episode replayed action by action in the RL env (rendered at the demos'
size, then the shards' resize and JPEG round trip)."""

import numpy as np
import pytest
from factories import write_frame_shards  # noqa: F401  (sets MUJOCO_GL before MuJoCo loads)

from vidreward.datasets import FrameShards
from vidreward.eval.metrics import value_order_correlation
from vidreward.models import load_reward
from vidreward.pipeline.render_demos import RenderConfig, run_render
from vidreward.pipeline.shards import ShardsConfig, run_shards
from vidreward.pipeline.train import TrainConfig, run_train
from vidreward.rl_finetune.envs import EnvSpec, VecEnv

MAX_MEAN_ABS_DIFF = 3.0  # grey levels (of 255): what VP9 at crf 28 leaves once resized to 64 px


@pytest.fixture(scope="module")
def episodes(tmp_path_factory):
    root = tmp_path_factory.mktemp("pipeline")
    records = run_render(RenderConfig(output=root / "demos", tasks=["reach-v3"], episodes=3, cameras=["corner"],
                                      size=128, val_fraction=0.0, lerobot=root / "lerobot"))  # fmt: skip
    run_shards(ShardsConfig(source="ssv2", input=root / "demos", output=root / "shards", size=64))
    shards = FrameShards(root / "shards")
    out = []
    for rec in records:
        actions = np.load(root / "demos" / ".episodes" / rec["arrays"])["actions"]
        env = VecEnv(EnvSpec("reach-v3", "corner", size=64, horizon=len(actions) + 2, seed=rec["seed"]), 1)
        try:
            _, frame = env.reset()
            replay = [frame[0]]
            for a in actions:
                _, _, _, frame = env.step(a[None])
                replay.append(frame[0])
        finally:
            env.close()
        cid = rec["entries"][0]["id"]
        stored = shards.frames(cid)
        out.append((cid, stored, np.stack(replay)[::8][: len(stored)]))  # 80 Hz steps, frames at 10 fps
    return root, out


def test_rendered_and_replayed_frames_match(episodes):
    _, eps = episodes
    for cid, stored, replay in eps:
        assert stored.shape == replay.shape == (len(stored), 64, 64, 3)
        diff = np.abs(stored.astype(float) - replay.astype(float)).mean()
        assert diff < MAX_MEAN_ABS_DIFF, (cid, diff)
        print(f"{cid}: mean |shard - env| = {diff:.2f} grey levels over {len(stored)} frames")


def test_frozen_reward_curve_is_the_same_in_the_env(episodes):
    root, eps = episodes
    run_train(TrainConfig(shards=root / "shards", output=root / "run", models=["hold_r"], steps=60, val_every=60,
                          groups=4, frames_per_group=4, num_workers=0, threads=2))  # fmt: skip
    rm = load_reward(root / "run" / "hold_r")
    # Mean VOC over the episodes (as eval reports it), the goal the shard clip's last frame in both.
    v_stored = np.mean([value_order_correlation(rm.reward(stored, stored[-1])) for _, stored, _ in eps])
    v_replay = np.mean([value_order_correlation(rm.reward(replay, stored[-1])) for _, stored, replay in eps])
    assert abs(v_stored - v_replay) < 0.02, (v_stored, v_replay)
