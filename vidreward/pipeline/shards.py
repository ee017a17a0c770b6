"""``vidreward shards``: decode clips from a source layout into 10 fps JPEG frame shards.

Crash safety: a shard becomes visible (renamed from ``.tmp``) before the manifest that names it, and
the manifest and rejects are rewritten atomically after every shard, so a run killed at any point and
started again skips exactly the clips already committed and ends with the same manifest.
"""

from __future__ import annotations

import json
import logging
import re
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from vidreward.datasets.shards import ShardWriter, encode_jpeg, write_manifest, write_rejects
from vidreward.datasets.sources import SOURCES, ClipSpec, iter_clips
from vidreward.datasets.video import VideoError, decode_resampled
from vidreward.pipeline.executors import ordered_map

log = logging.getLogger(__name__)


@dataclass
class ShardsConfig:
    source: str  # one of SOURCES: ssv2, ego4d, epic, lerobot, folder
    input: Path  # dataset root in the source's published layout
    output: Path  # shard directory to write (manifest.parquet, rejects.jsonl, shards/)
    fps: float = 10.0  # target frame rate; frames are those shown at t = k / fps
    size: int = 128  # short side in pixels after resizing (aspect ratio kept)
    workers: int = 1  # parallel decode processes (or Ray CPUs)
    executor: str = "local"  # local | ray
    ray_address: str | None = None  # Ray cluster address; a local cluster when absent
    clips_per_shard: int = 64  # roll over to a new shard after this many clips
    jpeg_quality: int = 90
    decode_threads: int | None = None  # per clip; default: FFmpeg's choice with 1 worker, 1 thread per worker otherwise

    def __post_init__(self) -> None:
        self.input, self.output = Path(self.input), Path(self.output)
        if self.source not in SOURCES:
            raise ValueError(f"unknown --source {self.source!r}; choose from {', '.join(SOURCES)}")
        if self.fps <= 0:
            raise ValueError(f"--fps must be positive, got {self.fps}")
        if self.size < 8:
            raise ValueError(f"--size must be at least 8 pixels, got {self.size}")
        if self.workers < 1:
            raise ValueError(f"--workers must be at least 1, got {self.workers}")
        if self.executor not in ("local", "ray"):
            raise ValueError(f"--executor must be local or ray, got {self.executor!r}")
        if self.clips_per_shard < 1:
            raise ValueError("--clips-per-shard must be at least 1")


@dataclass
class ShardsSummary:
    written: int
    rejected: int
    frames: int
    seconds: float
    skipped: int

    def line(self, output: Path) -> str:
        return (
            f"shards: {self.written} clips written ({self.skipped} already done), {self.rejected} rejected, "
            f"{self.frames} frames, {self.seconds:.1f} s -> {output}"
        )


def process_clip(spec: ClipSpec, fps: float, size: int, quality: int, threads: int = 0) -> dict:
    """Worker task: decode and JPEG-encode one clip; returns a manifest row with ``jpegs`` or a reject."""
    reject = {"clip_id": spec.clip_id, "source_path": spec.source_path}
    if spec.error:
        return {"reject": {**reject, "reason": spec.error}}
    try:
        res = decode_resampled(spec.source_path, fps=fps, size=size, start_sec=spec.start_sec, end_sec=spec.end_sec,
                               threads=threads)  # fmt: skip
    except VideoError as err:
        return {"reject": {**reject, "reason": str(err)}}
    except Exception as err:  # noqa: BLE001  (a decoder crash on one file must not stop the run)
        return {"reject": {**reject, "reason": f"decode failed: {type(err).__name__}: {err}"}}
    n, h, w = res.frames.shape[:3]
    row = {
        "clip_id": spec.clip_id, "source": spec.source, "split": spec.split, "label": spec.label,
        "class": spec.class_name, "source_video": spec.source_video or spec.source_path,
        "num_frames": int(n), "fps": float(fps), "height": int(h), "width": int(w),
        "duration_s": float(n / fps), "source_path": spec.source_path,
        "start_sec": float(spec.start_sec), "end_sec": float(spec.end_sec) if spec.end_sec is not None else None,
        "source_fps": res.source_fps, "rotation": res.rotation,
    }  # fmt: skip
    row.update({k: v for k, v in spec.extra.items() if k not in row})
    return {"row": row, "jpegs": [encode_jpeg(f, quality) for f in res.frames], "times": res.times}


def _load_state(out: Path) -> tuple[list[dict], list[dict], int]:
    rows, rejects = [], []
    if (out / "manifest.parquet").exists():
        df = pd.read_parquet(out / "manifest.parquet")
        rows = [{k: v for k, v in r.items() if not (v is None or (isinstance(v, float) and v != v))}
                for r in df.to_dict("records")]  # fmt: skip
    if (out / "rejects.jsonl").exists():
        rejects = [json.loads(line) for line in (out / "rejects.jsonl").read_text().splitlines() if line.strip()]
    for tmp in (out / "shards").glob("*.tmp"):
        tmp.unlink()  # a shard interrupted mid-write; its clips are redone
    done_shards = {r["shard"] for r in rows}
    for shard in (out / "shards").glob("shard-*.mcap"):
        if shard.name not in done_shards:
            shard.unlink()  # renamed but killed before the manifest named it
    numbers = [int(m.group(1)) for s in done_shards if (m := re.match(r"shard-(\d+)\.mcap", s))]
    return rows, rejects, max(numbers, default=-1) + 1


def run_shards(cfg: ShardsConfig) -> ShardsSummary:
    t0 = time.time()
    (cfg.output / "shards").mkdir(parents=True, exist_ok=True)
    rows, rejects, next_shard = _load_state(cfg.output)
    done = {r["clip_id"] for r in rows} | {r["clip_id"] for r in rejects}
    skipped = len(rows)
    seen: set[str] = set()
    new_rejects: list[dict] = []

    specs = iter_clips(cfg.source, cfg.input)

    def todo():
        for spec in specs:
            if spec.clip_id in seen:
                if spec.clip_id not in done:
                    new_rejects.append({"clip_id": spec.clip_id + "#dup", "source_path": spec.source_path,
                                        "reason": f"duplicate clip id {spec.clip_id!r}"})  # fmt: skip
                continue
            seen.add(spec.clip_id)
            if spec.clip_id not in done:
                yield spec

    writer: ShardWriter | None = None
    pending_rows: list[dict] = []
    written = frames = 0

    def commit() -> None:
        nonlocal writer, pending_rows
        if writer is not None:
            writer.close()
            writer = None
        rows.extend(pending_rows)
        pending_rows = []
        rejects.extend(new_rejects)
        new_rejects.clear()
        write_manifest(cfg.output, rows)
        write_rejects(cfg.output, rejects)

    threads = cfg.decode_threads if cfg.decode_threads is not None else (0 if cfg.workers == 1 else 1)
    fn = partial(process_clip, fps=cfg.fps, size=cfg.size, quality=cfg.jpeg_quality, threads=threads)
    bar = tqdm(desc="shards", unit="clip", dynamic_ncols=True)
    try:
        for result in ordered_map(fn, todo(), cfg.executor, cfg.workers, cfg.ray_address):
            bar.update(1)
            if "reject" in result:
                new_rejects.append(result["reject"])
                log.info("reject %s: %s", result["reject"]["clip_id"], result["reject"]["reason"])
                continue
            if writer is None:
                writer = ShardWriter(cfg.output / "shards" / f"shard-{next_shard:05d}.mcap")
                next_shard += 1
            row = result["row"]
            row["shard"] = writer.path.name
            writer.add_clip(row["clip_id"], result["jpegs"], result["times"],
                            {"label": row["label"], "fps": row["fps"], "source": row["source"]})  # fmt: skip
            pending_rows.append(row)
            written += 1
            frames += row["num_frames"]
            bar.set_postfix(frames=frames, rejected=len(rejects) + len(new_rejects))
            if writer.num_clips >= cfg.clips_per_shard:
                commit()
        commit()
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    finally:
        bar.close()
    return ShardsSummary(written, len(rejects), frames, time.time() - t0, skipped)
