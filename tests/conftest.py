"""Shared fixtures; the factories live in tests/factories.py."""

import json
from pathlib import Path

import pytest
from factories import write_video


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
