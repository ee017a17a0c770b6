import json

import numpy as np
import pandas as pd
import pytest
from factories import gray_index, write_video

from vidreward.datasets import FrameShards
from vidreward.datasets.sources import SourceError, iter_clips, parse_timestamp
from vidreward.pipeline.shards import ShardsConfig, run_shards


def shard(source, root, out, **kw):
    summary = run_shards(ShardsConfig(source=source, input=root, output=out, size=32, **kw))
    rejects = [json.loads(x) for x in (out / "rejects.jsonl").read_text().splitlines()]
    return summary, FrameShards(out), rejects


def test_ssv2_layout_with_rejects(ssv2_root, tmp_path):
    summary, shards, rejects = shard("ssv2", ssv2_root, tmp_path / "out")
    clips = shards.clips.set_index("clip_id")
    assert list(clips.index) == ["1", "2", "3"]
    assert clips.loc["1", "num_frames"] == 17  # 20 frames at 12 fps = 1.667 s
    assert clips.loc["2", "num_frames"] == 10 and clips.loc["3", "num_frames"] == 15
    assert clips.loc["3", "split"] == "validation" and clips.loc["1", "split"] == "train"
    assert clips.loc["3", "task"] == "pull"  # extra keys are carried
    assert clips.loc["1", "template"] == "Pushing [something]"
    reasons = {r["clip_id"]: r["reason"] for r in rejects}
    assert set(reasons) == {"4", "5", "6"}
    assert "missing" in reasons["4"] and "empty" in reasons["5"] and "not a video" in reasons["6"]
    assert summary.written == 3 and summary.rejected == 3


def test_ssv2_release_folder_name(ssv2_root, tmp_path):
    (ssv2_root / "videos").rename(ssv2_root / "20bn-something-something-v2")
    assert [c.clip_id for c in iter_clips("ssv2", ssv2_root) if not c.error][:3] == ["1", "2", "4"]


def test_ego4d_fho_actions(tmp_path):
    root = tmp_path / "ego4d"
    write_video(root / "v2" / "full_scale" / "vid-a.mp4", 50, 10.0)  # 5 s
    act = lambda uid, s, e, **kw: {
        "uid": uid,
        "start_sec": s,
        "end_sec": e,
        "narration_text": f"#C C does {uid}",
        "is_valid_action": True,
        "is_rejected": False,
        **kw,
    }
    ann = {"videos": [{"video_uid": "vid-a", "annotated_intervals": [{"clip_uid": "c1", "start_sec": 0, "end_sec": 5,
           "narrated_actions": [act("a0", 1.0, 2.0), act("a1", 2.5, 4.0), act("a2", 0, 1, is_valid_action=False),
                                act("a3", 3, 4, is_rejected=True)]}]}]}  # fmt: skip
    (root / "fho_main.json").write_text(json.dumps(ann))
    _, shards, rejects = shard("ego4d", root, tmp_path / "out", fps=10)
    clips = shards.clips.set_index("clip_id")
    assert list(clips.index) == ["vid-a_a0", "vid-a_a1"]
    assert clips.loc["vid-a_a0", "label"] == "#C C does a0"
    assert [gray_index(f) for f in shards.frames("vid-a_a0")] == list(range(10, 20))
    assert clips.loc["vid-a_a1", "num_frames"] == 15
    assert {r["clip_id"] for r in rejects} == {"vid-a_a2", "vid-a_a3"}


def test_ego4d_clip_files_use_clip_relative_times(tmp_path):
    root = tmp_path / "ego4d"
    write_video(root / "v2" / "clips" / "c1.mp4", 30, 10.0)
    act = {"uid": "x", "start_sec": 100.0, "end_sec": 101.0, "clip_start_sec": 1.0, "clip_end_sec": 2.0,
           "narration_text": "t", "is_valid_action": True}  # fmt: skip
    ann = {"videos": [{"video_uid": "vid-b", "annotated_intervals": [{"clip_uid": "c1", "narrated_actions": [act]}]}]}
    (root / "fho_main.json").write_text(json.dumps(ann))
    _, shards, _ = shard("ego4d", root, tmp_path / "out")
    assert [gray_index(f) for f in shards.frames("vid-b_x")] == list(range(10, 20))


def test_epic_kitchens_csv_and_50fps_video(tmp_path):
    root = tmp_path / "epic"
    write_video(root / "P01" / "videos" / "P01_01.MP4", 50, 50.0)  # 1 s at 50 fps
    cols = "narration_id,participant_id,video_id,narration_timestamp,start_timestamp,stop_timestamp,start_frame,stop_frame,narration,verb,verb_class,noun,noun_class,all_nouns,all_noun_classes"
    rows = ["P01_01_0,P01,P01_01,00:00:00.10,00:00:00.20,00:00:00.70,10,35,open tap,open,3,tap,7,['tap'],[7]",
            "P01_01_1,P01,P01_01,00:00:00.10,00:00:00.90,00:00:00.50,45,25,bad,x,0,y,0,[],[]"]  # fmt: skip
    (root / "EPIC_100_train.csv").write_text(cols + "\n" + "\n".join(rows) + "\n")
    _, shards, rejects = shard("epic", root, tmp_path / "out")
    assert [gray_index(f) for f in shards.frames("P01_01_0")] == [10, 15, 20, 25, 30]
    assert shards.clips.iloc[0]["verb"] == "open"
    assert rejects[0]["clip_id"] == "P01_01_1" and "timestamps" in rejects[0]["reason"]
    assert parse_timestamp("01:02:03.50") == pytest.approx(3723.5)


def test_folder_source(tmp_path):
    root = tmp_path / "vids"
    write_video(root / "pour" / "a.mp4", 20, 20.0)
    write_video(root / "b.webm", 10, 10.0, codec="libvpx-vp9")
    (root / "notes.txt").write_text("ignored")
    _, shards, _ = shard("folder", root, tmp_path / "out")
    clips = shards.clips.set_index("clip_id")
    assert list(clips.index) == ["b", "pour__a"]
    assert clips.loc["pour__a", "label"] == "pour"


def test_lerobot_dataset_round_trip(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "lerobot"
    feats = {"observation.state": {"dtype": "float32", "shape": (2,), "names": None},
             "observation.images.cam": {"dtype": "video", "shape": (32, 32, 3), "names": ["height", "width", "channels"]}}  # fmt: skip
    ds = LeRobotDataset.create("test/tiny", fps=20, features=feats, root=root, use_videos=True)
    for ep, n in enumerate([20, 30]):
        for t in range(n):
            img = np.full((32, 32, 3), 4 * t, np.uint8)
            ds.add_frame(
                {"observation.state": np.zeros(2, np.float32), "observation.images.cam": img, "task": f"task {ep}"}
            )
        ds.save_episode()
    ds.finalize()
    _, shards, rejects = shard("lerobot", root, tmp_path / "out")
    clips = shards.clips.set_index("clip_id")
    assert not rejects
    assert list(clips.index) == ["ep000000_cam", "ep000001_cam"]
    assert clips.loc["ep000001_cam", "label"] == clips.loc["ep000001_cam", "class"] == "task 1"
    assert clips.loc["ep000001_cam", "source_video"] == "episode000001"  # every camera of the episode
    assert list(clips["num_frames"]) == [10, 15]
    # The second episode starts at its own first frame (gray 0), not the first episode's tail.
    idx = [gray_index(f) for f in shards.frames("ep000001_cam")]
    assert idx[:3] == [0, 2, 4]


@pytest.mark.parametrize("source", ["ssv2", "ego4d", "epic", "lerobot"])
def test_missing_annotations_are_a_source_error(tmp_path, source):
    (tmp_path / "empty").mkdir()
    with pytest.raises(SourceError):
        list(iter_clips(source, tmp_path / "empty"))


def test_manifest_schema(ssv2_root, tmp_path):
    shard("ssv2", ssv2_root, tmp_path / "out")
    df = pd.read_parquet(tmp_path / "out" / "manifest.parquet")
    for col in ["clip_id", "source", "split", "label", "num_frames", "fps", "height", "width", "duration_s",
                "shard", "source_path"]:  # fmt: skip
        assert col in df.columns
    assert (df["duration_s"] == df["num_frames"] / df["fps"]).all()
    assert (df["height"] == 32).all() and (df["width"] == 43).all()  # 64x48 source, short side 32


def test_ssv2_class_from_template_with_published_file_names(tmp_path):
    """The published release: something-something-v2-{train,validation,test,labels}.json at the root; class is
    the template without brackets (labels.json's keys), the test split has ids only."""
    root = tmp_path / "ssv2"
    for i in (10, 11, 12):
        write_video(root / "20bn-something-something-v2" / f"{i}.webm", 12, 12.0, codec="libvpx-vp9")
    classes = {"Pushing something from left to right": "0", "Putting something on a surface": "1"}
    (root / "something-something-v2-labels.json").write_text(json.dumps(classes))
    (root / "something-something-v2-train.json").write_text(json.dumps([
        {"id": "10", "label": "pushing a red cup from left to right", "template": "Pushing [something] from left to right",
         "placeholders": ["a red cup"]},
        {"id": "11", "label": "putting a pen on a table", "template": "Putting [something] on a surface",
         "placeholders": ["a pen"]}]))  # fmt: skip
    (root / "something-something-v2-test.json").write_text(json.dumps([{"id": "12"}]))
    _, shards, rejects = shard("ssv2", root, tmp_path / "out")
    clips = shards.clips.set_index("clip_id")
    assert not rejects
    assert clips.loc["10", "class"] == "Pushing something from left to right"
    assert clips.loc["10", "label"] == "pushing a red cup from left to right"  # the caption stays the label
    assert clips.loc["11", "class_index"] == 1
    assert clips.loc["12", "split"] == "test" and clips.loc["12", "class"] == ""  # unlabelled
    assert clips.loc["10", "source_video"] == "10"


def test_ssv2_labels_folder_and_demo_class_key(ssv2_root, tmp_path):
    _, shards, _ = shard("ssv2", ssv2_root, tmp_path / "out")
    clips = shards.clips.set_index("clip_id")
    assert clips.loc["1", "class"] == clips.loc["2", "class"] == "Pushing something"  # two captions, one class
    # vidreward's demo renderer writes the task as the class and the episode as the source video.
    labels = json.loads((ssv2_root / "labels" / "train.json").read_text())
    labels[0].update({"class": "push-v3", "source_video": "push-s0-e000"})
    (ssv2_root / "labels" / "train.json").write_text(json.dumps(labels))
    spec = next(c for c in iter_clips("ssv2", ssv2_root) if c.clip_id == "1")
    assert (spec.class_name, spec.source_video) == ("push-v3", "push-s0-e000")


def test_epic_class_is_verb_and_noun_class(tmp_path):
    root = tmp_path / "epic"
    write_video(root / "P02" / "videos" / "P02_03.MP4", 50, 50.0)
    cols = "narration_id,participant_id,video_id,narration_timestamp,start_timestamp,stop_timestamp,start_frame,stop_frame,narration,verb,verb_class,noun,noun_class,all_nouns,all_noun_classes"
    rows = ["P02_03_0,P02,P02_03,00:00:00.10,00:00:00.10,00:00:00.50,5,25,open the tap,open,3,tap,7,['tap'],[7]",
            "P02_03_1,P02,P02_03,00:00:00.30,00:00:00.30,00:00:00.90,15,45,turn on tap,turn-on,3,tap,7,['tap'],[7]"]  # fmt: skip
    (root / "EPIC_100_validation.csv").write_text(cols + "\n" + "\n".join(rows) + "\n")
    _, shards, _ = shard("epic", root, tmp_path / "out")
    clips = shards.clips.set_index("clip_id")
    assert list(clips["class"]) == ["3:7", "3:7"]  # different narrations, one class
    assert clips.loc["P02_03_1", "verb_class"] == 3 and clips.loc["P02_03_1", "noun_class"] == 7
    assert set(clips["source_video"]) == {"P02_03"}  # overlapping segments of one video
    assert set(clips["split"]) == {"validation"}


def test_ego4d_published_annotation_path_and_structured_class(tmp_path):
    root = tmp_path / "ego4d"
    write_video(root / "v2" / "full_scale" / "vid-c.mp4", 60, 10.0)
    box = lambda noun: {"frames": [{"frame_type": "pre_frame", "boxes": [
        {"object_type": "left_hand"}, {"object_type": "object_of_change", "structured_noun": noun}]}]}  # fmt: skip
    acts = [{"uid": "a0", "start_sec": 0.0, "end_sec": 3.0, "narration_text": "#C C cuts the onion",
             "structured_verb": "cut_(slice,_chop)", "is_valid_action": True, **box("onion")},
            {"uid": "a1", "start_sec": 1.5, "end_sec": 4.5, "narration_text": "#C C slices an onion",
             "structured_verb": "cut_(slice,_chop)", "is_valid_action": True, **box("onion")},
            {"uid": "a2", "start_sec": 2.0, "end_sec": 5.0, "narration_text": "#C C looks around",
             "is_valid_action": True, "is_invalid_annotation": True}]  # fmt: skip
    ann = {"videos": [{"video_uid": "vid-c", "annotated_intervals": [{"clip_uid": "c9", "narrated_actions": acts}]}]}
    (root / "v2" / "annotations").mkdir(parents=True)
    (root / "v2" / "annotations" / "fho_main.json").write_text(json.dumps(ann))
    _, shards, rejects = shard("ego4d", root, tmp_path / "out")
    clips = shards.clips.set_index("clip_id")
    assert list(clips.index) == ["vid-c_a0", "vid-c_a1"]
    assert set(clips["class"]) == {"cut_(slice,_chop):onion"}
    assert set(clips["source_video"]) == {"vid-c"}
    assert [r["clip_id"] for r in rejects] == ["vid-c_a2"]


def test_folder_class_and_source(tmp_path):
    root = tmp_path / "vids"
    write_video(root / "pour" / "a.mp4", 10, 10.0)
    _, shards, _ = shard("folder", root, tmp_path / "out")
    row = shards.clips.iloc[0]
    assert row["class"] == "pour" and row["source_video"].endswith("pour/a.mp4")
