"""Shared fixtures; the factories live in tests/factories.py."""

import json
from pathlib import Path

import numpy as np
import pytest
from factories import write_frame_shards, write_video

from vidreward.runtime import keep_freed_memory

keep_freed_memory()  # the allocator settings the CLI runs with (vidreward/runtime.py)


@pytest.fixture
def ssv2_root(tmp_path: Path) -> Path:
    """A tiny SSv2 release: three good clips, plus a missing, an empty and a non-video entry."""
    root = tmp_path / "ssv2"
    vids = root / "videos"
    write_video(vids / "1.webm", 20, 12.0, codec="libvpx-vp9")
    write_video(vids / "2.webm", 25, 25.0, codec="libvpx-vp9")
    write_video(vids / "3.webm", 45, 30.0, codec="libvpx-vp9")
    (vids / "5.webm").write_bytes(b"")
    (vids / "6.webm").write_text("this is not a video")
    entry = lambda i, lab: {"id": str(i), "label": lab, "template": "Pushing [something]", "placeholders": ["x"]}
    (root / "labels").mkdir()
    (root / "labels" / "train.json").write_text(
        json.dumps([entry(1, "pushing a"), entry(2, "pushing b"), entry(4, "missing"), entry(5, "empty")])
    )
    (root / "labels" / "validation.json").write_text(
        json.dumps([{**entry(3, "pulling c"), "task": "pull"}, entry(6, "text")])
    )
    return root


@pytest.fixture(scope="session")
def expert_shards(tmp_path_factory):
    """Expert-like clips of reach-v3 from the corner camera, rendered by the real simulator."""
    from vidreward.datasets.metaworld_render import FrameRenderer, expert_policy, make_env

    root = tmp_path_factory.mktemp("expert")
    clips, labels, splits = {}, {}, {}
    for ep in range(2):
        env = make_env("reach-v3", 100 + ep)
        r = FrameRenderer(env, 32, 32)
        obs, _ = env.reset(seed=100 + ep)
        pol, frames = expert_policy("reach-v3"), []
        for t in range(60):
            obs, *_ = env.step(pol.get_action(obs))
            if t % 8 == 0:
                frames.append(r.render("corner"))
        r.close()
        clips[f"reach-{ep}"] = np.stack(frames)
        labels[f"reach-{ep}"] = "reach-v3"
        splits[f"reach-{ep}"] = "validation" if ep else "train"
    out = write_frame_shards(root, clips, labels, splits)
    import pandas as pd

    df = pd.read_parquet(out / "manifest.parquet")
    df["camera"] = "corner"
    df.to_parquet(out / "manifest.parquet")
    return out
