import math
import subprocess

import cv2
import numpy as np
import pytest
from factories import gray_index, rotate_metadata, write_video

from vidreward.datasets.video import VideoError, decode_resampled


@pytest.mark.parametrize("src_fps", [12.0, 25.0, 30.0, 30000 / 1001, 60.0])
def test_constant_rate_picks_frame_shown_at_each_tick(tmp_path, src_fps):
    n = 50 if src_fps > 40 else 30
    path = write_video(tmp_path / "v.mp4", n, src_fps)
    res = decode_resampled(path, fps=10, size=None)
    duration = n / src_fps
    assert len(res.frames) == math.ceil(duration * 10 - 1e-6)
    for k, frame in enumerate(res.frames):
        assert gray_index(frame) == math.floor(k / 10 * src_fps + 1e-6), k
    np.testing.assert_allclose(res.times, np.arange(len(res.frames)) / 10)


def test_variable_frame_rate_uses_timestamps(tmp_path):
    # Bursts and gaps: frame i is shown from pts[i] until pts[i + 1].
    pts = [0.0, 0.02, 0.05, 0.31, 0.33, 0.62, 0.64, 0.66, 0.95, 1.25]
    path = write_video(tmp_path / "vfr.mp4", pts_sec=pts)
    res = decode_resampled(path, fps=10, size=None)
    expected = [max(i for i, p in enumerate(pts) if p <= k / 10 + 1e-9) for k in range(len(res.frames))]
    assert [gray_index(f) for f in res.frames] == expected
    assert len(res.frames) == 13  # last frame (1.25 s) stays for the median gap (0.02..0.3 s)


def test_rotation_is_applied_like_ffmpeg_autorotate(tmp_path):
    w, h = 64, 32
    img = np.zeros((h, w, 3), np.uint8)
    img[:8, :8] = 255  # marker in the top-left corner
    src = write_video(tmp_path / "src.mp4", frames=[img] * 10, fps=10, size=(w, h))
    rotated = rotate_metadata(src, tmp_path / "rot.mp4", 90)
    res = decode_resampled(rotated, fps=10, size=None)
    # Reference: the frame ffmpeg itself displays (it applies the display matrix by default).
    png = tmp_path / "ref.png"
    subprocess.run(["ffmpeg", "-v", "error", "-y", "-i", str(rotated), "-frames:v", "1", str(png)], check=True)
    ref = cv2.cvtColor(cv2.imread(str(png)), cv2.COLOR_BGR2RGB)
    frame = res.frames[0]
    assert res.rotation in (90, 270)
    assert frame.shape == ref.shape == (w, h, 3)  # portrait now
    assert np.abs(frame.astype(int) - ref.astype(int)).mean() < 8


def test_resize_keeps_aspect_ratio(tmp_path):
    path = write_video(tmp_path / "v.mp4", 10, 10, size=(160, 96))
    res = decode_resampled(path, fps=10, size=48)
    assert res.frames.shape[1:] == (48, 80, 3)


def test_clip_window_from_long_video(tmp_path):
    path = write_video(tmp_path / "long.mp4", 60, 10.0)  # 6 s; frame i at i/10 s
    res = decode_resampled(path, fps=5, size=None, start_sec=2.0, end_sec=3.0)
    assert [gray_index(f) for f in res.frames] == [20, 22, 24, 26, 28]


def test_truncated_file_counts_only_decoded_frames(tmp_path):
    path = write_video(tmp_path / "full.mkv", 60, 15.0, codec="mpeg4")  # header says 4 s
    import av

    with av.open(str(path)) as c:
        assert abs(float(c.duration / 1e6) - 4.0) < 0.1
    data = path.read_bytes()
    cut = tmp_path / "cut.mkv"
    cut.write_bytes(data[: len(data) // 3])
    res = decode_resampled(cut, fps=10, size=None)
    last = gray_index(res.frames[-1])
    assert 2 <= len(res.frames) < 40
    # Every emitted frame is a real decoded one, and the count matches the decoded span.
    assert len(res.frames) == math.ceil((last + 1) / 15.0 * 10 - 1e-6)


@pytest.mark.parametrize(
    "make, reason",
    [
        (lambda p: p, "missing file"),
        (lambda p: (p.write_bytes(b""), p)[1], "empty file"),
        (lambda p: (p.write_text("hello"), p)[1], "not a video"),
    ],
)
def test_bad_files_raise_video_error(tmp_path, make, reason):
    path = make(tmp_path / "x.mp4")
    with pytest.raises(VideoError, match=reason):
        decode_resampled(path)


def test_fewer_than_two_frames_is_rejected(tmp_path):
    path = write_video(tmp_path / "one.mp4", 1, 10.0)
    with pytest.raises(VideoError, match="fewer than 2 frames"):
        decode_resampled(path, fps=10)
