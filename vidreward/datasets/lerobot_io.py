"""Writing episodes as a LeRobot v3.0 dataset (``LeRobotDataset.create``), shared by ``render-demos
--lerobot`` and ``rl --export-lerobot``. Reading goes through the ``lerobot`` source adapter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm


def write_lerobot(root: Path, episodes, fps: int, cameras: list[str], size: int, repo_id: str = "vidreward/episodes",
                  robot_type: str = "sawyer") -> None:  # fmt: skip
    """``episodes``: iterable of dicts with ``states (T+1, D)``, ``actions (T, A)``, ``rewards (T,)``,
    ``successes (T,)``, ``frames_<camera> (T+1, H, W, 3)`` and ``task``. Frame t pairs the observation
    before action t with that action, its reward and success."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root)
    if root.exists():
        raise FileExistsError(f"{root} already exists; LeRobot datasets are written to a new folder")
    ds = None
    for ep in tqdm(episodes, desc="lerobot", unit="episode"):
        if ds is None:
            features = {
                "observation.state": {"dtype": "float32", "shape": (ep["states"].shape[1],), "names": None},
                "action": {"dtype": "float32", "shape": (ep["actions"].shape[1],), "names": None},
                "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
                "next.success": {"dtype": "bool", "shape": (1,), "names": None},
            }
            for c in cameras:
                features[f"observation.images.{c}"] = {
                    "dtype": "video", "shape": (size, size, 3), "names": ["height", "width", "channels"],
                }  # fmt: skip
            ds = LeRobotDataset.create(repo_id, fps=fps, features=features, root=root, robot_type=robot_type,
                                       use_videos=True)  # fmt: skip
        for t in range(len(ep["actions"])):
            frame = {
                "observation.state": np.asarray(ep["states"][t], np.float32),
                "action": np.asarray(ep["actions"][t], np.float32),
                "next.reward": np.asarray(ep["rewards"][t : t + 1], np.float32),
                "next.success": np.asarray(ep["successes"][t : t + 1], bool),
                "task": ep["task"],
            }
            for c in cameras:
                frame[f"observation.images.{c}"] = ep[f"frames_{c}"][t]
            ds.add_frame(frame)
        ds.save_episode()
    if ds is None:
        raise ValueError("no episodes to write")
    ds.finalize()
