"""Synchronised multi-view rendering vs one simulation per view: wall time of render-demos for V views of the
same episodes rendered from one simulation (``--views V``), against V runs that simulate the episode again for
each view. Prints one JSON line per setting and the ratio.

    MUJOCO_GL=egl .venv/bin/python bench/bench_render.py --views 4 --episodes 3
    MUJOCO_GL=egl .venv/bin/python bench/bench_render.py --views 4 --episodes 3 --hand-views 1

With ``--hand-views H`` it also times the synchronised render with H hand-carried cameras added (what the extra
views cost), the same episodes, in the same run.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

from vidreward.pipeline.render_demos import RenderConfig, render_episode


def timed(cfg: RenderConfig, jobs) -> float:
    t = time.perf_counter()
    for job in jobs:
        render_episode(job, cfg)
    return time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--views", type=int, default=4)
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--task", default="drawer-open-v3")
    p.add_argument("--fps", type=float, default=10)
    p.add_argument("--speed-range", default="0.2,0.5")
    p.add_argument("--hand-views", type=int, default=0, help="also time the synchronised views plus H hand cameras")
    a = p.parse_args()
    speed = tuple(float(v) for v in a.speed_range.split(","))
    root = Path(tempfile.mkdtemp())
    jobs = [(a.task, e) for e in range(a.episodes)]
    common = dict(tasks=[a.task], episodes=a.episodes, cameras=[], fps=a.fps, speed_range=speed, size=128)
    try:
        together = timed(RenderConfig(output=root / "sync", views=a.views, **common), jobs)
        # The same episodes simulated once per view (each run renders one view: V simulations).
        apart = sum(
            timed(RenderConfig(output=root / f"view{v}", views=1, seed=0, **common), jobs) for v in range(a.views)
        )
        hand = (
            timed(RenderConfig(output=root / "hand", views=a.views, hand_views=a.hand_views, **common), jobs)
            if a.hand_views
            else None
        )
    finally:
        shutil.rmtree(root)
    out = {"views": a.views, "episodes": a.episodes, "task": a.task, "fps": a.fps, "synchronised_s": round(together, 2),
           "separate_s": round(apart, 2), "ratio": round(together / apart, 3)}  # fmt: skip
    if hand is not None:
        out.update(hand_views=a.hand_views, with_hand_s=round(hand, 2), hand_cost_ratio=round(hand / together, 3))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
