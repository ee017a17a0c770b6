"""Shard stage throughput vs the ffmpeg decode bound, and 1 vs 2 workers, side by side in one run.

    .venv/bin/python bench/bench_shards.py [--clips 16] [--seconds 8]

Clips: ffmpeg ``testsrc2`` at 640x480, 30 fps, H.264 (generated once into bench/results/clips). Figures are
output frames per second at 10 fps; the ffmpeg bound is ``ffmpeg -threads 1 -i CLIP -vf fps=10 -f null -``
run over the same clips one after another; the stage decodes with one thread per worker too.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent / "results"


def make_clips(n: int, seconds: int, size: str) -> Path:
    d = ROOT / f"clips-{n}x{seconds}s-{size}"
    if d.exists() and len(list(d.glob("*.mp4"))) == n:
        return d
    d.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        subprocess.run(["ffmpeg", "-v", "error", "-y", "-f", "lavfi", "-i", f"testsrc2=size={size}:rate=30:duration={seconds}",
                        "-vf", f"hue=h={i * 20}", "-c:v", "libx264", "-preset", "veryfast", "-pix_fmt", "yuv420p",
                        str(d / f"clip{i:03d}.mp4")], check=True)  # fmt: skip
    return d


def ffmpeg_bound(clips: Path, threads: int) -> float:
    t0 = time.perf_counter()
    for c in sorted(clips.glob("*.mp4")):
        subprocess.run(["ffmpeg", "-v", "error", "-threads", str(threads), "-i", str(c), "-vf", "fps=10", "-f", "null", "-"],
                       check=True)  # fmt: skip
    return time.perf_counter() - t0


def stage(clips: Path, workers: int) -> tuple[float, int]:
    out = ROOT / f"shards-w{workers}"
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "vidreward", "shards", "--source", "folder", "--input", str(clips), "--output",
                    str(out), "--size", "128", "--workers", str(workers), "--decode-threads", "1"], check=True, stderr=subprocess.DEVNULL)  # fmt: skip
    dt = time.perf_counter() - t0
    import pandas as pd

    return dt, int(pd.read_parquet(out / "manifest.parquet")["num_frames"].sum())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--clips", type=int, default=16)
    ap.add_argument("--seconds", type=int, default=20)
    ap.add_argument("--size", default="640x480")
    a = ap.parse_args()
    clips = make_clips(a.clips, a.seconds, a.size)
    frames = a.clips * a.seconds * 10
    res = {}
    for name, fn in [("ffmpeg_1thread", lambda: ffmpeg_bound(clips, 1)), ("stage_1worker", lambda: stage(clips, 1)[0]),
                     ("stage_2workers", lambda: stage(clips, 2)[0])]:  # fmt: skip
        dt = fn()
        res[name] = {"seconds": round(dt, 2), "frames_per_s": round(frames / dt, 1)}
    res["stage_vs_ffmpeg_per_worker"] = round(
        res["stage_1worker"]["frames_per_s"] / res["ffmpeg_1thread"]["frames_per_s"], 3
    )
    res["speedup_2_vs_1_workers"] = round(
        res["stage_2workers"]["frames_per_s"] / res["stage_1worker"]["frames_per_s"], 3
    )
    res["clips"], res["output_frames"] = a.clips, frames
    print(json.dumps(res, indent=2))
    (ROOT / "bench_shards.json").write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
