import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from factories import write_video

from vidreward.datasets import FrameShards
from vidreward.datasets.shards import ShardWriter, decode_jpeg, encode_jpeg, read_clip_jpegs
from vidreward.pipeline.cli import main
from vidreward.pipeline.shards import ShardsConfig, run_shards

VR = [sys.executable, "-m", "vidreward.pipeline.cli"]


def folder_of_clips(root, n=12, frames=30):
    for i in range(n):
        write_video(root / f"c{i:02d}.mp4", frames, 30.0, size=(32, 32))
    return root


def compare(a, b):
    cols = ["clip_id", "num_frames", "split", "label"]
    pd.testing.assert_frame_equal(
        pd.read_parquet(a / "manifest.parquet")[cols], pd.read_parquet(b / "manifest.parquet")[cols]
    )
    sa, sb = FrameShards(a), FrameShards(b)
    for cid in sa.clips["clip_id"]:
        np.testing.assert_array_equal(sa.frames(cid), sb.frames(cid))


def test_round_trip_and_per_clip_chunks(tmp_path):
    from mcap.reader import make_reader

    ramp = np.linspace(0, 200, 24)[None, :, None] + np.linspace(0, 50, 16)[:, None, None]
    clips = {f"k{i}": np.stack([np.broadcast_to(ramp + 3 * t + 10 * i, (16, 24, 3)) for t in range(5 + i)]).astype(np.uint8)
             for i in range(3)}  # fmt: skip
    path = tmp_path / "s.mcap"
    with ShardWriter(path) as w:
        assert not path.exists()  # only the temp file while writing
        for cid, fr in clips.items():
            w.add_clip(cid, [encode_jpeg(f, 100) for f in fr], np.arange(len(fr)) / 10)
    assert path.exists() and not path.with_name("s.mcap.tmp").exists()
    for cid, fr in clips.items():
        got = np.stack([decode_jpeg(b) for b in read_clip_jpegs(path, cid)])
        assert got.shape == fr.shape
        assert np.abs(got.astype(int) - fr).mean() < 3
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    chunk_channels = [set(ci.message_index_offsets) for ci in summary.chunk_indexes]
    assert len(chunk_channels) == 3 and all(len(c) == 1 for c in chunk_channels)  # one clip per chunk
    assert {s.name for s in summary.schemas.values()} == {"foxglove.CompressedImage"}


def test_rerun_is_idempotent(tmp_path):
    root = folder_of_clips(tmp_path / "in", n=4)
    cfg = dict(source="folder", input=root, output=tmp_path / "out", size=16, clips_per_shard=3)
    first = run_shards(ShardsConfig(**cfg))
    before = pd.read_parquet(tmp_path / "out" / "manifest.parquet")
    second = run_shards(ShardsConfig(**cfg))
    assert first.written == 4 and second.written == 0 and second.skipped == 4
    pd.testing.assert_frame_equal(before, pd.read_parquet(tmp_path / "out" / "manifest.parquet"))
    assert sorted(p.name for p in (tmp_path / "out" / "shards").iterdir()) == ["shard-00000.mcap", "shard-00001.mcap"]


def test_resume_after_sigkill_matches_uninterrupted_run(tmp_path):
    root = folder_of_clips(tmp_path / "in", n=16, frames=90)
    ref, out = tmp_path / "ref", tmp_path / "out"
    args = ["shards", "--source", "folder", "--input", str(root), "--size", "16", "--clips-per-shard", "2"]
    assert main(args + ["--output", str(ref)]) == 0
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    for _ in range(3):  # the kill must land mid-run; on a busy machine the first try may come too late or early
        shutil.rmtree(out, ignore_errors=True)
        proc = subprocess.Popen(VR + args + ["--output", str(out)], env=env, stderr=subprocess.DEVNULL)
        deadline = time.time() + 60
        while time.time() < deadline and not (out / "manifest.parquet").exists():
            time.sleep(0.01)
        time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        partial = pd.read_parquet(out / "manifest.parquet")
        if 0 < len(partial) < 16:
            break
    assert 0 < len(partial) < 16, "the kill should land mid-run"
    assert main(args + ["--output", str(out)]) == 0
    compare(ref, out)
    names = pd.read_parquet(out / "manifest.parquet")["clip_id"]
    assert names.is_unique and len(names) == 16
    assert not list((out / "shards").glob("*.tmp"))


def test_ray_executor_matches_local(tmp_path):
    root = folder_of_clips(tmp_path / "in", n=6)
    base = dict(source="folder", input=root, size=16, workers=2)
    run_shards(ShardsConfig(**base, output=tmp_path / "local"))
    run_shards(ShardsConfig(**base, output=tmp_path / "ray", executor="ray"))
    compare(tmp_path / "local", tmp_path / "ray")


def test_process_pool_matches_single_worker(tmp_path):
    root = folder_of_clips(tmp_path / "in", n=5)
    run_shards(ShardsConfig(source="folder", input=root, size=16, output=tmp_path / "one"))
    run_shards(ShardsConfig(source="folder", input=root, size=16, output=tmp_path / "two", workers=2))
    compare(tmp_path / "one", tmp_path / "two")


def test_bad_input_keeps_good_clips_and_exits_zero(ssv2_root, tmp_path, capsys):
    assert main(["shards", "--source", "ssv2", "--input", str(ssv2_root), "--output", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "3 clips written" in out and "3 rejected" in out


@pytest.mark.parametrize(
    "args, message",
    [
        (["--source", "ssv2", "--input", "/nonexistent/root"], "input root not found"),
        (["--source", "folder", "--input", "{tmp}", "--fps", "0"], "--fps must be positive"),
        (["--source", "folder", "--input", "{tmp}", "--workers", "0"], "--workers must be at least 1"),
        (["--source", "ssv2", "--input", "{tmp}"], "no videos/"),
    ],
)
def test_bad_arguments_give_one_line_error(tmp_path, args, message):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    res = subprocess.run(VR + ["shards", *args, "--output", str(tmp_path / "o")], capture_output=True, text=True)
    assert res.returncode == 2
    assert message in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_unwritable_output(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = subprocess.run(VR + ["shards", "--source", "folder", "--input", str(tmp_path), "--output", str(blocker / "o")],
                         capture_output=True, text=True)  # fmt: skip
    assert res.returncode == 2 and "not writable" in res.stderr and "Traceback" not in res.stderr
