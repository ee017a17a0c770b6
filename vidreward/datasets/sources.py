"""Source adapters: each turns a dataset in its published layout into a stream of ``ClipSpec``.

An adapter only reads annotations; decoding happens in the shard workers. An annotation entry that
cannot become a clip (no id, invalid action, bad timestamps) is yielded with ``error`` set, so it
lands in ``rejects.jsonl`` instead of stopping the run. A missing input root or annotation file is
a ``SourceError`` (one clear line, non-zero exit).
"""

from __future__ import annotations

import csv
import itertools
import json
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

VIDEO_EXTENSIONS = {".mp4", ".webm", ".mkv", ".avi", ".mov", ".m4v", ".mpg", ".mpeg", ".ogv", ".3gp"}


class SourceError(Exception):
    """The input as a whole cannot be read (missing root, missing or malformed annotation file)."""


@dataclass(frozen=True)
class ClipSpec:
    """One clip to decode: ``[start_sec, end_sec)`` of ``source_path`` (``end_sec=None``: to the end)."""

    clip_id: str
    source: str
    split: str
    label: str
    source_path: str
    start_sec: float = 0.0
    end_sec: float | None = None
    extra: dict = field(default_factory=dict)  # carried into the manifest as columns (task, camera ...)
    error: str | None = None  # set when the annotation itself is unusable
    class_name: str = ""  # the dataset's own action class (manifest column ``class``); "" when unlabelled
    source_video: str = ""  # the recording the clip is cut from (default: ``source_path``)


def _load_json(path: Path):
    if not path.exists():
        raise SourceError(f"annotation file not found: {path}")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise SourceError(f"malformed JSON in {path}: {err}") from None


def _hash_split(key: str, val_fraction: float = 0.1) -> str:
    """A stable train/validation split for sources that publish none."""
    return "validation" if (zlib.crc32(key.encode()) % 1000) < val_fraction * 1000 else "train"


SSV2_SPLITS = ("train", "validation", "test")


def _ssv2_file(root: Path, name: str) -> Path | None:
    """``labels/<name>.json`` or the published ``something-something-v2-<name>.json`` (at the root or in labels/)."""
    for path in (root / "labels" / f"{name}.json", root / f"something-something-v2-{name}.json",
                 root / "labels" / f"something-something-v2-{name}.json"):  # fmt: skip
        if path.exists():
            return path
    return None


def ssv2_class(template: str) -> str:
    """SSv2's class of an entry: its template with the placeholder brackets removed (the keys of labels.json)."""
    return " ".join(template.replace("[", "").replace("]", "").split())


def ssv2(root: Path) -> Iterator[ClipSpec]:
    """Something-Something-v2: ``videos/<id>.webm`` (or ``20bn-something-something-v2/``) and
    ``labels/{train,validation,test}.json`` (or ``something-something-v2-{train,validation,test}.json``): lists of
    ``{id, label, template, placeholders}``. The class is the template without brackets, checked against
    ``labels.json`` ({class: index}) where present; an entry's own ``class`` key (vidreward's demo renderer
    writes the task) wins. ``test.json`` entries carry only ids: class "" (unlabelled)."""
    video_dir = next((root / d for d in ("videos", "20bn-something-something-v2") if (root / d).is_dir()), None)
    if video_dir is None:
        raise SourceError(f"no videos/ or 20bn-something-something-v2/ folder under {root}")
    label_files = {s: _ssv2_file(root, s) for s in SSV2_SPLITS}
    if not any(label_files.values()):
        raise SourceError(f"no labels/train.json or labels/validation.json under {root}")
    classes_path = _ssv2_file(root, "labels")
    class_index = _load_json(classes_path) if classes_path else {}
    for split, path in label_files.items():
        if path is None:
            continue
        entries = _load_json(path)
        if not isinstance(entries, list):
            raise SourceError(f"{path}: expected a JSON list of entries")
        for i, entry in enumerate(entries):
            if not isinstance(entry, dict) or not str(entry.get("id", "")).strip():
                yield ClipSpec(f"{split}[{i}]", "ssv2", split, "", str(path), error="entry without an id")
                continue
            vid = str(entry["id"])
            known = {"id", "label", "template", "placeholders", "class", "source_video"}
            extra = {k: v for k, v in entry.items() if k not in known}
            extra["template"] = entry.get("template", "")
            extra["placeholders"] = json.dumps(entry.get("placeholders", []))
            cls = str(entry.get("class") or ssv2_class(str(entry.get("template", ""))))
            if cls in class_index:
                extra["class_index"] = int(class_index[cls])
            yield ClipSpec(
                clip_id=vid,
                source="ssv2",
                split=split,
                label=str(entry.get("label", "")),
                source_path=str(video_dir / f"{vid}.webm"),
                extra=extra,
                class_name=cls,
                source_video=str(entry.get("source_video") or vid),
            )


def _ego4d_class(act: dict) -> tuple[str, str]:
    """(verb, noun) of a narrated action: its structured verb and the structured noun of its object of
    change (the FHO taxonomy), "" where not annotated."""
    verb = str(act.get("structured_verb") or "")
    noun = ""
    for frame in act.get("frames") or []:
        for box in frame.get("boxes") or []:
            if box.get("object_type") == "object_of_change" and box.get("structured_noun"):
                noun = str(box["structured_noun"])
                break
        if noun:
            break
    return verb, noun


def ego4d(root: Path) -> Iterator[ClipSpec]:
    """Ego4D FHO: ``v2/annotations/fho_main.json`` (or ``fho_main.json`` at the root) and canonical videos
    ``v2/full_scale/<video_uid>.mp4`` (or clips ``v2/clips/<clip_uid>.mp4``, then the ``clip_*_sec`` fields
    are used). One clip per narrated action; actions marked invalid or rejected become rejects. The class is
    ``structured_verb:structured_noun`` where annotated (else the narration); the source video is the
    ``video_uid`` (narrated windows of one video overlap)."""
    ann_path = root / "v2" / "annotations" / "fho_main.json"
    ann = _load_json(ann_path if ann_path.exists() else root / "fho_main.json")
    full, clips = root / "v2" / "full_scale", root / "v2" / "clips"
    for video in ann.get("videos", []):
        vuid = video.get("video_uid", "")
        split = _hash_split(vuid)
        for interval in video.get("annotated_intervals", []):
            cuid = interval.get("clip_uid")
            use_clip = not (full / f"{vuid}.mp4").exists() and cuid and (clips / f"{cuid}.mp4").exists()
            for i, act in enumerate(interval.get("narrated_actions", [])):
                clip_id = f"{vuid}_{act.get('uid', i)}"
                text = act.get("narration_text", "") or ""
                verb, noun = _ego4d_class(act)
                extra = {"video_uid": vuid, "clip_uid": cuid or "", "verb": verb, "noun": noun}
                cls = f"{verb}:{noun}" if verb else " ".join(text.removeprefix("#C C ").split())
                path = str(clips / f"{cuid}.mp4") if use_clip else str(full / f"{vuid}.mp4")
                if act.get("is_rejected") or act.get("is_invalid_annotation") or not act.get("is_valid_action", False):
                    yield ClipSpec(clip_id, "ego4d", split, text, path, error="invalid or rejected action")
                    continue
                key = ("clip_start_sec", "clip_end_sec") if use_clip else ("start_sec", "end_sec")
                start, end = act.get(key[0]), act.get(key[1])
                if start is None or end is None or not end > start:
                    yield ClipSpec(clip_id, "ego4d", split, text, path, error=f"bad action times {start}..{end}")
                    continue
                yield ClipSpec(clip_id, "ego4d", split, text, path, float(start), float(end), extra,
                               class_name=cls, source_video=vuid)  # fmt: skip


def parse_timestamp(ts: str) -> float:
    """EPIC-KITCHENS ``HH:MM:SS.ss`` to seconds."""
    h, m, s = ts.strip().split(":")
    return int(h) * 3600 + int(m) * 60 + float(s)


def epic(root: Path) -> Iterator[ClipSpec]:
    """EPIC-KITCHENS-100: ``EPIC_100_{train,validation}.csv`` and ``<participant_id>/videos/<video_id>.MP4``.
    The class is ``verb_class:noun_class`` (both kept as columns); the source video is ``video_id``."""
    csvs = [root / f"EPIC_100_{s}.csv" for s in ("train", "validation")]
    if not any(p.exists() for p in csvs):
        raise SourceError(f"no EPIC_100_train.csv or EPIC_100_validation.csv under {root}")
    for path in csvs:
        if not path.exists():
            continue
        split = path.stem.removeprefix("EPIC_100_")
        with path.open(newline="") as f:
            for row in csv.DictReader(f):
                nid = row.get("narration_id") or ""
                video = root / row.get("participant_id", "") / "videos" / f"{row.get('video_id', '')}.MP4"
                text = row.get("narration", "")
                extra = {k: row[k] for k in ("participant_id", "video_id", "verb", "noun") if k in row}
                for k in ("verb_class", "noun_class"):
                    if str(row.get(k, "")).strip():
                        extra[k] = int(row[k])
                cls = (f"{extra['verb_class']}:{extra['noun_class']}" if "verb_class" in extra and "noun_class" in extra
                       else f"{row.get('verb', '')}:{row.get('noun', '')}")  # fmt: skip
                try:
                    start = parse_timestamp(row["start_timestamp"])
                    end = parse_timestamp(row["stop_timestamp"])
                    if not end > start:
                        raise ValueError("stop before start")
                except (KeyError, ValueError) as err:
                    yield ClipSpec(
                        nid or f"{path.name}:{row}", "epic", split, text, str(video), error=f"bad timestamps: {err}"
                    )
                    continue
                yield ClipSpec(nid, "epic", split, text, str(video), start, end, extra, class_name=cls,
                               source_video=row.get("video_id", ""))  # fmt: skip


def lerobot(root: Path) -> Iterator[ClipSpec]:
    """A local LeRobot v3.0 dataset: one clip per episode and camera key, cut from the episode's
    ``[from_timestamp, to_timestamp)`` in the chunked video file (AV1, decoded with PyAV)."""
    if not (root / "meta" / "info.json").exists():
        raise SourceError(f"not a LeRobot dataset (no meta/info.json): {root}")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(f"local/{root.name}", root=root, video_backend="pyav")
    meta = ds.meta
    if not meta.video_keys:
        raise SourceError(f"LeRobot dataset {root} has no video keys")
    # A per-frame reward (``next.reward``: after frame t's action) becomes the clip's ``task_reward``, the
    # reward of arriving at each frame (frame 0 takes its own next.reward), which eval ranks rewards against.
    rewards = None
    if "next.reward" in meta.features:
        rewards = np.asarray(ds.hf_dataset.with_format("numpy")["next.reward"], np.float64).reshape(-1)
    for ep in range(meta.total_episodes):
        row = meta.episodes[ep]
        tasks = row.get("tasks") or []
        task = tasks[0] if tasks else ""
        extra = {"episode_index": ep, "task": task}
        if rewards is not None:
            r = rewards[int(row["dataset_from_index"]) : int(row["dataset_to_index"])]
            if r.size:
                extra["task_reward"] = np.concatenate([r[:1], r[:-1]]).round(6).tolist()
        for key in meta.video_keys:
            cam = key.removeprefix("observation.images.")
            start = float(row[f"videos/{key}/from_timestamp"])
            end = float(row[f"videos/{key}/to_timestamp"])
            path = root / meta.get_video_file_path(ep, key)
            yield ClipSpec(
                f"ep{ep:06d}_{cam}",
                "lerobot",
                _hash_split(f"ep{ep}", 0.2),
                task,
                str(path),
                start,
                end,
                {**extra, "camera": cam},
                class_name=task,
                source_video=f"episode{ep:06d}",  # every camera of an episode is one recording
            )


def folder(root: Path) -> Iterator[ClipSpec]:
    """Every video file under ``root`` (by extension); the label is the parent folder's name."""
    for path in sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in VIDEO_EXTENSIONS):
        rel = path.relative_to(root)
        clip_id = str(rel.with_suffix("")).replace("/", "__")
        label = rel.parent.name if rel.parent != Path(".") else ""
        yield ClipSpec(clip_id, "folder", _hash_split(clip_id), label, str(path), class_name=label)


SOURCES: dict[str, Callable[[Path], Iterator[ClipSpec]]] = {
    "ssv2": ssv2,
    "ego4d": ego4d,
    "epic": epic,
    "lerobot": lerobot,
    "folder": folder,
}


def iter_clips(source: str, root: str | Path) -> Iterator[ClipSpec]:
    """The clips of ``root`` read by the adapter named ``source``."""
    if source not in SOURCES:
        raise SourceError(f"unknown source {source!r}; choose from {', '.join(SOURCES)}")
    root = Path(root)
    if not root.is_dir():
        raise SourceError(f"input root not found or not a directory: {root}")
    clips = SOURCES[source](root)
    first = next(clips, None)  # surface a SourceError (bad layout) now, not mid-run
    return itertools.chain([] if first is None else [first], clips)
