"""Frame shards: MCAP files of JPEG frames (``foxglove.CompressedImage``) plus a parquet manifest.

Layout of a shard directory::

    DIR/manifest.parquet     one row per clip (see MANIFEST_COLUMNS), sorted by clip_id
    DIR/rejects.jsonl        one JSON line per unusable input: {"clip_id", "source_path", "reason"}
    DIR/shards/shard-00000.mcap

Each clip is one MCAP topic ``/clip/<clip_id>`` whose messages are its frames in order (log time =
frame time in ns from the clip start); the writer closes a zstd chunk at the end of every clip, so the
chunk index lets a reader fetch one clip without reading its neighbours. A shard is written to
``*.mcap.tmp`` and renamed only once complete; the manifest only ever names complete shards.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from vidreward.datasets.image import decode_jpeg, encode_jpeg  # noqa: F401  (re-exported: the shard codec)

MANIFEST_COLUMNS = [
    "clip_id", "source", "split", "label", "class", "source_video", "num_frames", "fps", "height", "width",
    "duration_s", "shard", "source_path", "start_sec", "end_sec",
]  # fmt: skip
# ``label``: the free-text caption or narration. ``class``: the dataset's own action class (SSv2 template,
# EPIC verb_class:noun_class, Ego4D structured verb:noun, a demo's task); "" where the split has no labels.
# ``source_video``: the recording a clip was cut from; clips sharing one are never each other's negatives.
TOPIC_PREFIX = "/clip/"


class ShardWriter:
    """Writes clips into one MCAP shard; use as a context manager. ``path`` appears only after ``close``."""

    def __init__(self, path: str | Path, chunk_size: int = 4 << 20):
        from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
        from mcap.writer import CompressionType, Writer
        from mcap_protobuf.schema import register_schema

        self.path = Path(path)
        self.tmp = self.path.with_name(self.path.name + ".tmp")
        self._file = self.tmp.open("wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="vidreward")
        self._schema_id = register_schema(self._writer, CompressedImage)
        self._msg_type = CompressedImage
        self.num_clips = 0

    def add_clip(self, clip_id: str, jpegs: list[bytes], times: np.ndarray, meta: dict | None = None) -> None:
        """Append one clip: ``jpegs`` encoded frames at ``times`` (seconds from the clip start)."""
        from mcap.well_known import MessageEncoding

        channel = self._writer.register_channel(
            topic=TOPIC_PREFIX + clip_id, message_encoding=MessageEncoding.Protobuf, schema_id=self._schema_id
        )
        for i, (data, t) in enumerate(zip(jpegs, times, strict=True)):
            ns = int(round(float(t) * 1e9))
            msg = self._msg_type(frame_id=clip_id, data=data, format="jpeg")
            msg.timestamp.FromNanoseconds(ns)
            self._writer.add_message(channel, log_time=ns, data=msg.SerializeToString(), publish_time=ns, sequence=i)
        if meta:
            self._writer.add_metadata(f"clip:{clip_id}", {k: str(v) for k, v in meta.items()})
        self._writer.flush()  # end the chunk: one clip never shares a chunk with the next
        self.num_clips += 1

    def close(self) -> None:
        if self._file.closed:
            return
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        if not self._file.closed:
            self._file.close()
        self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> ShardWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.abort() if exc_type else self.close()


def read_clip_jpegs(shard_path: str | Path, clip_id: str) -> list[bytes]:
    """The encoded frames of one clip, read through the shard's chunk index."""
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from mcap.reader import make_reader

    out = []
    with open(shard_path, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=[TOPIC_PREFIX + clip_id]):
            out.append(CompressedImage.FromString(message.data).data)
    return out


def write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_manifest(root: Path, rows: list[dict]) -> pd.DataFrame:
    df = pd.DataFrame(rows)
    if df.empty:
        df = pd.DataFrame(columns=MANIFEST_COLUMNS)
    for col in MANIFEST_COLUMNS:
        if col not in df.columns:
            df[col] = None
    extra = sorted(c for c in df.columns if c not in MANIFEST_COLUMNS)
    df = df[MANIFEST_COLUMNS + extra].sort_values("clip_id", kind="stable").reset_index(drop=True)
    tmp = root / "manifest.parquet.tmp"
    df.to_parquet(tmp, index=False)
    os.replace(tmp, root / "manifest.parquet")
    return df


def write_rejects(root: Path, rejects: list[dict]) -> None:
    lines = [json.dumps(r, sort_keys=True) for r in sorted(rejects, key=lambda r: r["clip_id"])]
    write_atomic(root / "rejects.jsonl", ("\n".join(lines) + ("\n" if lines else "")).encode())


def _column(df: pd.DataFrame, col: str) -> np.ndarray | None:
    if col not in df:
        return None
    values = df[col]
    if values.isna().all():
        return None
    return values.fillna("").astype(str).to_numpy()


def clip_classes(df: pd.DataFrame) -> np.ndarray:
    """The class that defines "same task" per clip: the manifest's ``class`` column, or for manifests written
    before it existed ``task`` where every clip has one, else ``label``. "" means unlabelled."""
    for col in ("class", "task"):
        values = _column(df, col)
        if values is not None and (col == "class" or (values != "").all()):
            return values
    return df["label"].fillna("").astype(str).to_numpy()


def clip_sources(df: pd.DataFrame) -> np.ndarray:
    """The source video per clip (``source_video``; the clip itself where unknown). Two clips with the same
    source video (overlapping Ego4D windows, EPIC segments of one video, two views of one demo episode) are
    never used as each other's negatives or counterfactual goals."""
    values = _column(df, "source_video")
    ids = df["clip_id"].astype(str).to_numpy()
    return ids if values is None else np.where(values == "", ids, values)


def clip_views(df: pd.DataFrame) -> np.ndarray:
    """The viewpoint group per clip: ``pose`` (a jittered camera pose shared by several episodes) where the
    manifest has it, else ``camera``, else "" (unknown). Negatives and counterfactual goals are drawn from the
    positive's view where there are any, so a viewpoint never gives the answer away."""
    for col in ("pose", "camera"):
        values = _column(df, col)
        if values is not None:
            return values
    return np.full(len(df), "", dtype=object)


def same_view_first(pool: np.ndarray, views: np.ndarray, view: str) -> np.ndarray:
    """The clips of ``pool`` (indices) seen from ``view``, or the whole pool when there are none (or the view is
    unknown): how negatives and counterfactual goals are drawn everywhere."""
    same = pool[views[pool] == view] if view != "" else pool[:0]
    return same if len(same) else pool


class FrameShards:
    """Read access to a shard directory written by ``vidreward shards``.

    ``clips``: the manifest (pandas DataFrame, one row per clip). ``frames(clip_id)``: (T, H, W, 3) uint8 RGB.
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        manifest = self.root / "manifest.parquet"
        if not manifest.exists():
            raise FileNotFoundError(f"no manifest.parquet in {self.root} (run `vidreward shards` first)")
        self.clips = pd.read_parquet(manifest)
        self._index = {cid: i for i, cid in enumerate(self.clips["clip_id"])}

    def __len__(self) -> int:
        return len(self.clips)

    def row(self, clip_id: str) -> pd.Series:
        if clip_id not in self._index:
            raise KeyError(f"clip {clip_id!r} not in {self.root / 'manifest.parquet'}")
        return self.clips.iloc[self._index[clip_id]]

    def jpegs(self, clip_id: str) -> list[bytes]:
        return read_clip_jpegs(self.root / "shards" / self.row(clip_id)["shard"], clip_id)

    def frames(self, clip_id: str) -> np.ndarray:
        return np.stack([decode_jpeg(b) for b in self.jpegs(clip_id)])

    def fingerprint(self) -> str:
        """A hash of the manifest's clip ids and frame counts: identifies the data a model was trained on."""
        h = hashlib.sha256()
        for cid, n in zip(self.clips["clip_id"], self.clips["num_frames"], strict=True):
            h.update(f"{cid}:{n};".encode())
        return h.hexdigest()[:16]
