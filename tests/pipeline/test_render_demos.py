import json

import numpy as np

from vidreward.datasets import FrameShards
from vidreward.datasets.metaworld_render import Jitter, jitter_pose
from vidreward.pipeline.render_demos import RenderConfig, camera_pose, episode_split, run_render
from vidreward.pipeline.shards import ShardsConfig, run_shards


def test_render_demos_ssv2_layout_and_lerobot(tmp_path):
    out, lr = tmp_path / "demos", tmp_path / "lerobot"
    cfg = RenderConfig(output=out, tasks=["reach-v3"], episodes=2, cameras=["corner", "gripperPOV"],
                       camera_jitter=10, size=32, val_fraction=0.5, lerobot=lr)  # fmt: skip
    records = run_render(cfg)
    assert all(r["success_at"] is not None for r in records)
    train = json.loads((out / "labels" / "train.json").read_text())
    val = json.loads((out / "labels" / "validation.json").read_text())
    assert len(train) == 2 and len(val) == 2
    assert {e["camera"] for e in train} == {"corner", "gripperPOV"}
    assert {"id", "label", "template", "placeholders", "task", "camera", "seed"} <= set(train[0])
    for e in train + val:
        assert (out / "videos" / f"{e['id']}.webm").stat().st_size > 0
    # The real SSv2 path reads it back at 10 fps; clips are at 80 Hz, so ~steps/8 frames.
    run_shards(ShardsConfig(source="ssv2", input=out, output=tmp_path / "s", size=32))
    shards = FrameShards(tmp_path / "s")
    assert len(shards) == 4 and (shards.clips["source_fps"] == 80).all()
    row = shards.clips.iloc[0]
    rec = next(r for r in records if r["episode"] == row["episode"])
    assert abs(row["num_frames"] - (rec["steps"] + 1) / 8) <= 1
    assert row["task"] == row["class"] == "reach-v3"
    # The task's dense reward per source frame (80 Hz here), rising to the reached goal; eval reads it at the
    # shards' frames (one value per 10 fps frame: the control step shown there).
    from vidreward.eval.evaluate import clip_progress

    for e in train + val:
        rec = next(r for r in records if r["episode"] == e["episode"])
        assert len(e["task_reward"]) == rec["steps"] + 1 and e["task_reward"][-1] > e["task_reward"][0]
    progress = clip_progress(shards.clips)
    for (_, r), p in zip(shards.clips.iterrows(), progress):
        src = next(e for e in train + val if e["id"] == r["clip_id"])["task_reward"]
        assert p is not None and len(p) == r["num_frames"]
        np.testing.assert_allclose(p, [src[min(8 * k, len(src) - 1)] for k in range(len(p))])
    # The two views of an episode are one source video: never each other's negatives.
    assert shards.clips.groupby("episode")["source_video"].nunique().eq(1).all()
    assert shards.clips["source_video"].nunique() == 2
    # Same episodes as a LeRobot dataset, sharded through the lerobot adapter.
    run_shards(ShardsConfig(source="lerobot", input=lr, output=tmp_path / "l", size=32))
    lshards = FrameShards(tmp_path / "l")
    assert len(lshards) == 4 and set(lshards.clips["camera"]) == {"corner", "gripperPOV"}
    # The dataset's next.reward becomes the same per-frame task_reward (the reward of arriving at each frame; the
    # reset frame has none of its own in a LeRobot dataset, so frame 0 is left out).
    by_episode = {(r["episode"], r["camera"]): p for (_, r), p in zip(shards.clips.iterrows(), progress)}
    for (_, r), p in zip(lshards.clips.iterrows(), clip_progress(lshards.clips)):
        q = by_episode[(r["episode_index"], r["camera"])]
        m = min(len(p), len(q))
        assert m >= len(q) - 1
        np.testing.assert_allclose(p[1:m], q[1:m], atol=1e-4)
    # Rerunning skips rendered episodes and gives the same label files.
    again = RenderConfig(output=out, tasks=["reach-v3"], episodes=2, cameras=["corner", "gripperPOV"],
                         camera_jitter=10, size=32, val_fraction=0.5)  # fmt: skip
    run_render(again)
    assert json.loads((out / "labels" / "train.json").read_text()) == train


def test_jitter_preserves_look_at_and_distance():
    pos = np.array([1.0, -0.5, 0.8])
    fwd = -pos / np.linalg.norm(pos)  # looks at the origin
    z = -fwd
    x = np.cross([0, 0, 1.0], z)
    x /= np.linalg.norm(x)
    mat = np.stack([x, np.cross(z, x), z], axis=1)
    new_pos, new_mat = jitter_pose(pos, mat, Jitter(azimuth=20, elevation=5), world_fixed=True)
    d = np.linalg.norm(pos)
    np.testing.assert_allclose(np.linalg.norm(new_pos), d, rtol=1e-6)  # same distance to look-at point
    np.testing.assert_allclose(new_pos + d * (-new_mat[:, 2]), 0, atol=1e-6)  # still looks at it
    assert not np.allclose(new_pos, pos)
    np.testing.assert_allclose(new_mat.T @ new_mat, np.eye(3), atol=1e-9)
    assert Jitter.sample(10, 1, "corner") == Jitter.sample(10, 1, "corner") != Jitter.sample(10, 2, "corner")


def test_bad_render_arguments(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="--workers"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], workers=0)
    with pytest.raises(ValueError, match="unknown camera"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], cameras=["nope"])
    with pytest.raises(ValueError, match="unknown Meta-World task"):
        RenderConfig(output=tmp_path, tasks=["reach-v9"])


def test_train_validation_test_episodes(tmp_path):
    import pytest

    cfg = RenderConfig(output=tmp_path, tasks=["reach-v3"], episodes=10, val_fraction=0.1, test_fraction=0.2)
    assert [episode_split(e, cfg) for e in range(10)] == ["train"] * 7 + ["validation"] + ["test"] * 2
    with pytest.raises(ValueError, match="must not exceed 1"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], val_fraction=0.6, test_fraction=0.6)


def test_pose_groups_are_shared_across_tasks_and_pair_consecutive_episodes(tmp_path):
    cfg = RenderConfig(output=tmp_path, tasks=["reach-v3"], episodes=10, camera_jitter=10, poses_per_camera=3,
                       val_fraction=0.1, test_fraction=0.2)  # fmt: skip
    poses = [camera_pose(cfg, "corner", e, episode_seed_=1000 + e) for e in range(10)]
    assert [p for p, _ in poses] == [f"corner/p{k}" for k in (0, 0, 1, 1, 2, 2, 0, 0, 1, 1)]
    assert poses[0][1] == poses[6][1] != poses[2][1]  # the same pose, the same jitter, whatever the episode seed
    assert poses[8][0] == poses[9][0]  # the two test episodes share a pose: a pose-matched same-task pair
    assert camera_pose(cfg, "corner", 0, 5)[1] != camera_pose(cfg, "corner3", 0, 5)[1]
    flat = RenderConfig(output=tmp_path, tasks=["reach-v3"], camera_jitter=10)
    assert camera_pose(flat, "corner", 3, 77)[0] == "corner/s77"  # a pose per episode without K
    assert camera_pose(RenderConfig(output=tmp_path, tasks=["reach-v3"]), "corner", 3, 77)[0] == "corner"


def test_tasks_per_pose_gives_each_block_of_tasks_its_own_pose_groups(tmp_path):
    """Blocks of N tasks (the last takes the remainder) get their own poses and looks; block 0 keeps the ids and
    draws of data rendered without blocks, so older data sets stay reproducible."""
    import pytest

    from vidreward.pipeline.render_demos import episode_appearance, episode_views, pose_block

    tasks = ["reach-v3", "push-v3", "drawer-open-v3", "drawer-close-v3", "door-open-v3"]
    kw = dict(output=tmp_path, tasks=tasks, episodes=4, camera_jitter=10, poses_per_camera=6, views=2, appearance=True)
    shared, blocks = RenderConfig(**kw), RenderConfig(**kw, tasks_per_pose=2)
    assert [pose_block(blocks, t) for t in tasks] == [0, 0, 1, 1, 1] and pose_block(shared, "door-open-v3") == 0
    ids = lambda cfg, t, e: {v: pose for v, (pose, _) in episode_views(cfg, e, 1000 + e, t).items()}
    assert (
        ids(blocks, "push-v3", 3) == ids(shared, "door-open-v3", 3) == ids(shared, "push-v3", 3)
    )  # block 0: as before
    assert ids(blocks, "drawer-close-v3", 3) == ids(blocks, "door-open-v3", 3)  # one block, one pose group
    other = ids(blocks, "door-open-v3", 3)
    assert other["corner"] == "corner/p1b1" and other["v0"] == "random/p1b1v0"
    assert all(other[v] != ids(blocks, "reach-v3", 3)[v] for v in other)  # another block: other ids
    v_a, v_b = episode_views(blocks, 3, 7, "reach-v3")["v0"][1], episode_views(blocks, 3, 7, "door-open-v3")["v0"][1]
    assert v_a != v_b  # and other viewpoints ...
    assert camera_pose(blocks, "corner", 3, 7, "reach-v3")[1] != camera_pose(blocks, "corner", 3, 7, "door-open-v3")[1]
    assert (
        episode_appearance(blocks, 3, 7, "reach-v3")[1] != episode_appearance(blocks, 3, 7, "door-open-v3")[1]
    )  # looks
    with pytest.raises(ValueError, match="tasks-per-pose"):
        RenderConfig(output=tmp_path, tasks=tasks, tasks_per_pose=-1)
    with pytest.raises(ValueError, match="tasks-per-pose needs --poses-per-camera"):
        RenderConfig(output=tmp_path, tasks=tasks, tasks_per_pose=2)  # silently ignored otherwise


def test_slower_demonstrators_with_hesitations_make_longer_clips(tmp_path):
    import pytest

    full = run_render(RenderConfig(output=tmp_path / "a", tasks=["drawer-close-v3"], episodes=1, cameras=["corner"],
                                   size=32, val_fraction=0.0))[0]  # fmt: skip
    slow = run_render(RenderConfig(output=tmp_path / "b", tasks=["drawer-close-v3"], episodes=1, cameras=["corner"],
                                   size=32, val_fraction=0.0, speed_range=(0.3, 0.3), pause_prob=0.05))[0]  # fmt: skip
    assert full["speed"] == 1.0 and slow["speed"] == pytest.approx(0.3)
    assert slow["success_at"] is not None and slow["steps"] > 2 * full["steps"]
    entry = json.loads((tmp_path / "b" / "labels" / "train.json").read_text())[0]
    assert entry["speed"] == pytest.approx(0.3)
    with pytest.raises(ValueError, match="speed-range"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], speed_range=(0.9, 0.2))


def test_synchronised_random_views_and_appearance(tmp_path):
    """One simulation per episode, rendered from a named camera and two random views at 10 fps: the views of an
    episode have the same frames count and timing, differ in pixels, and share pose ids (and appearance) across
    tasks by pose group, so negatives can be matched on both."""
    from vidreward.datasets.metaworld_render import VIEW_RANGES

    out = tmp_path / "d"
    cfg = RenderConfig(output=out, tasks=["reach-v3", "drawer-close-v3"], episodes=2, cameras=["corner"], views=2,
                       appearance=True, fps=10, poses_per_camera=2, episodes_per_pose=1, camera_jitter=5, size=32,
                       val_fraction=0.0)  # fmt: skip
    run_render(cfg)
    entries = json.loads((out / "labels" / "train.json").read_text())
    assert len(entries) == 2 * 2 * 3
    run_shards(ShardsConfig(source="ssv2", input=out, output=tmp_path / "s", size=32))
    clips = FrameShards(tmp_path / "s").clips
    assert (clips["source_fps"] == 10).all()
    per_episode = clips.groupby("source_video")
    assert per_episode["num_frames"].nunique().eq(1).all()  # synchronised views
    assert per_episode["view"].nunique().eq(3).all() and set(clips["camera"]) == {"corner", "random"}
    shards = FrameShards(tmp_path / "s")
    a, b = (shards.frames(f"reach-s0-e000-{v}") for v in ("v0", "v1"))
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 10  # different viewpoints
    # Pose groups: episode e of every task uses group e, with the same random views and appearance.
    by = {(e["task"], e["episode"], e["view"]): e for e in entries}
    assert by["reach-v3", 0, "v0"]["pose"] == by["drawer-close-v3", 0, "v0"]["pose"] != by["reach-v3", 1, "v0"]["pose"]
    assert by["reach-v3", 0, "v0"]["view_params"] == by["drawer-close-v3", 0, "v0"]["view_params"]
    assert by["reach-v3", 1, "corner"]["appearance"] == by["drawer-close-v3", 1, "v1"]["appearance"] == "p1"
    lo, hi = VIEW_RANGES["azimuth_excluded"]
    for e in entries:
        if e["camera"] == "random":
            p = e["view_params"]
            assert (
                not lo <= p["azimuth"] <= hi
                and VIEW_RANGES["elevation"][0] <= p["elevation"] <= VIEW_RANGES["elevation"][1]
            )


def test_orbit_cameras_are_the_same_fixed_views_for_every_episode(tmp_path):
    """--orbit: one fixed free camera per azimuth, identical for every episode and task (a viewpoint sweep), each
    its own ``camera`` label and pose, rendered from the same simulation as the named cameras."""
    out = tmp_path / "d"
    run_render(RenderConfig(output=out, tasks=["reach-v3", "drawer-close-v3"], episodes=2, cameras=["corner"],
                            orbit=(30, 147.5), orbit_elevation=-40, orbit_distance=1.5, fps=10, size=32,
                            val_fraction=0.0))  # fmt: skip
    entries = json.loads((out / "labels" / "train.json").read_text())
    assert len(entries) == 2 * 2 * 3
    orbit = [e for e in entries if e["camera"] != "corner"]
    assert (
        {e["camera"] for e in orbit}
        == {e["pose"] for e in orbit}
        == {e["view"] for e in orbit}
        == {"orbit030", "orbit147.5"}
    )
    for e in orbit:  # the same camera in every episode of every task
        p = e["view_params"]
        assert (p["azimuth"], p["elevation"], p["distance"]) == (
            30.0 if e["camera"] == "orbit030" else 147.5,
            -40.0,
            1.5,
        )
    run_shards(ShardsConfig(source="ssv2", input=out, output=tmp_path / "s", size=32))
    shards = FrameShards(tmp_path / "s")
    assert shards.clips.groupby("source_video")["num_frames"].nunique().eq(1).all()
    a, b = (shards.frames(f"reach-s0-e000-{v}") for v in ("orbit030", "orbit147.5"))
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 10  # other azimuth, other picture


def test_appearance_changes_the_scene_not_the_state():
    from vidreward.datasets.metaworld_render import Appearance, FrameRenderer, View, make_env

    env = make_env("reach-v3", 0)
    env.reset(seed=0)
    r = FrameRenderer(env, 32, 32)
    try:
        view = View(azimuth=60, elevation=-30, distance=1.5)
        plain = r.render(view)
        r.set_appearance(Appearance.sample(np.random.default_rng(3)))
        tinted = r.render(view)
        r.set_appearance(Appearance())
        again = r.render(view)
    finally:
        r.close()
    assert np.abs(plain.astype(int) - tinted.astype(int)).mean() > 3
    np.testing.assert_array_equal(plain, again)  # relative to the scene's own look, so reversible


def test_hand_views_move_with_the_hand(tmp_path):
    """A hand-carried view renders what a world-fixed free camera at the hand's current position renders, so it
    follows the end effector; ``--hand-views`` clips are labelled camera "hand" and sampled inside their ranges."""
    from dataclasses import replace

    import pytest

    from vidreward.datasets.metaworld_render import HAND_VIEW_RANGES, FrameRenderer, View, expert_policy, make_env

    env = make_env("reach-v3", 0)
    obs, _ = env.reset(seed=0)
    r = FrameRenderer(env, 32, 32)
    policy = expert_policy("reach-v3")
    hand = View(azimuth=90, elevation=-35, distance=0.3, lookat=(0.0, 0.05, -0.03), track="hand")
    try:
        first = r.render(hand)
        start = env.unwrapped.data.body("hand").xpos.copy()
        for _ in range(40):
            obs, *_ = env.step(np.clip(policy.get_action(obs), -1, 1))
        moved = env.unwrapped.data.body("hand").xpos.copy()
        later = r.render(hand)
        fixed = replace(hand, lookat=tuple(np.asarray(hand.lookat) + moved), track="world")
        np.testing.assert_array_equal(later, r.render(fixed))
        stale = replace(hand, lookat=tuple(np.asarray(hand.lookat) + start), track="world")
        assert np.linalg.norm(moved - start) > 0.05
        assert np.abs(later.astype(int) - r.render(stale).astype(int)).mean() > 3
        assert np.abs(first.astype(int) - later.astype(int)).mean() > 3
    finally:
        r.close()
    with pytest.raises(ValueError, match="track must be 'world' or 'hand'"):
        View(azimuth=90, elevation=-35, distance=0.3, track="wrist")
    out = tmp_path / "d"
    run_render(RenderConfig(output=out, tasks=["reach-v3"], episodes=1, cameras=[], hand_views=2, fps=10, size=32,
                            val_fraction=0.0))  # fmt: skip
    entries = json.loads((out / "labels" / "train.json").read_text())
    assert [e["view"] for e in entries] == ["h0", "h1"] and {e["camera"] for e in entries} == {"hand"}
    for e in entries:
        p = e["view_params"]
        assert (
            p["track"] == "hand" and HAND_VIEW_RANGES["distance"][0] <= p["distance"] <= HAND_VIEW_RANGES["distance"][1]
        )
        for value, (lo, hi) in zip(p["lookat"], HAND_VIEW_RANGES["lookat_offset"]):
            assert lo <= value <= hi


def test_random_fov_widens_the_lens_and_keeps_the_pose(tmp_path):
    """``--random-fov``: free views get a field of view inside their documented range, drawn after the pose (so
    the poses equal those of a run without it); a wider lens shows a different image from the same pose, and the
    model's global field of view (the named cameras' renders) is left as it was."""
    from dataclasses import replace

    import pytest

    from vidreward.datasets.metaworld_render import HAND_VIEW_RANGES, VIEW_RANGES, FrameRenderer, View, make_env

    env = make_env("reach-v3", 0)
    env.reset(seed=0)
    r = FrameRenderer(env, 32, 32)
    try:
        corner = r.render("corner")
        view = View(azimuth=60, elevation=-30, distance=1.5)
        narrow, wide = r.render(view), r.render(replace(view, fovy=90.0))
        assert np.abs(narrow.astype(int) - wide.astype(int)).mean() > 3
        np.testing.assert_array_equal(narrow, r.render(replace(view, fovy=r.model.vis.global_.fovy)))
        np.testing.assert_array_equal(corner, r.render("corner"))
        assert r.model.vis.global_.fovy == 45.0
    finally:
        r.close()
    with pytest.raises(ValueError, match="fovy must be in"):
        View(azimuth=90, elevation=-35, distance=0.3, fovy=0.0)
    base = dict(tasks=["reach-v3"], episodes=2, cameras=["corner"], views=1, hand_views=1, fps=10, size=32,
                poses_per_camera=2, episodes_per_pose=1, val_fraction=0.0)  # fmt: skip
    labels = {}
    for fov in (False, True):
        run_render(RenderConfig(output=tmp_path / str(fov), random_fov=fov, **base))
        labels[fov] = json.loads((tmp_path / str(fov) / "labels" / "train.json").read_text())
    for plain, widened in zip(labels[False], labels[True]):
        assert plain["id"] == widened["id"]
        if "view_params" not in plain:
            continue  # the named camera keeps its own lens
        p, w = plain["view_params"], widened["view_params"]
        assert p.pop("fovy") is None and {k: v for k, v in w.items() if k != "fovy"} == p
        lo, hi = (HAND_VIEW_RANGES if p["track"] == "hand" else VIEW_RANGES)["fovy"]
        assert lo <= w["fovy"] <= hi
    fovs = [e["view_params"]["fovy"] for e in labels[True] if "view_params" in e]
    assert len(set(fovs)) == len(fovs) == 4  # drawn per view and pose group


def test_render_flag_errors(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="--fps must divide"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], fps=30)
    with pytest.raises(ValueError, match="--lerobot records every control step"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], fps=10, lerobot=tmp_path / "lr")
    with pytest.raises(ValueError, match="nothing to render"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], cameras=[], views=0)
    with pytest.raises(ValueError, match="--orbit takes distinct azimuths"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], orbit=(0, 360))
    with pytest.raises(ValueError, match="--orbit takes distinct azimuths"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], orbit=(90, 90))
    with pytest.raises(ValueError, match="--orbit-elevation must be in"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], orbit=(90,), orbit_elevation=10)
    with pytest.raises(ValueError, match="^--orbit-fovy needs --orbit"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], orbit_fovy=60)
    with pytest.raises(ValueError, match="^--orbit-elevation and --orbit-distance need --orbit"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], orbit_elevation=-40, orbit_distance=1.5)
    defaults = RenderConfig(output=tmp_path, tasks=["reach-v3"], orbit=(90,))
    assert (defaults.orbit_elevation, defaults.orbit_distance) == (-35.0, 1.6)
    with pytest.raises(ValueError, match="--orbit-fovy must be in"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], orbit=(90,), orbit_fovy=500)
    assert RenderConfig(output=tmp_path, tasks=["reach-v3"], cameras=[], orbit=(90,)).orbit == (90.0,)
    with pytest.raises(ValueError, match="--episodes-per-pose needs --poses-per-camera"):
        RenderConfig(output=tmp_path, tasks=["reach-v3"], episodes_per_pose=3)
    assert RenderConfig(output=tmp_path, tasks=["reach-v3"]).episodes_per_pose == 2
    assert RenderConfig(output=tmp_path, tasks=["reach-v3"], poses_per_camera=4).episodes_per_pose == 2


def test_start_offset_moves_the_hands_start_and_nothing_else(tmp_path):
    """--start-offset: the episode starts with the hand elsewhere (within the offset per axis), the expert still
    succeeds, the demonstrator's own draws (speed) are those of the unoffset episode, and the last retry
    (attempt 4) is the expert from the task's own start."""
    import pytest

    from vidreward.pipeline.render_demos import rollout

    kw = dict(output=tmp_path, tasks=["drawer-close-v3"], cameras=["corner"], size=32, speed_range=(0.3, 0.6))
    plain, moved = RenderConfig(**kw), RenderConfig(**kw, start_offset=0.1)
    a, b = (rollout("drawer-close-v3", 0, 11, 0, c, render=False) for c in (plain, moved))
    assert a is not None and b is not None and b["speed"] == a["speed"]
    shift = np.abs(b["states"][0][:3] - a["states"][0][:3])
    assert shift.max() > 0.01 and (shift < 0.1 + 0.01).all()  # the mocap reaches its target within ~5 mm
    last = rollout("drawer-close-v3", 0, 11, 4, moved, render=False)
    np.testing.assert_allclose(
        last["states"][0], rollout("drawer-close-v3", 0, 11, 4, plain, render=False)["states"][0]
    )
    with pytest.raises(ValueError, match="start-offset"):
        RenderConfig(**kw, start_offset=0.5)


def test_start_anywhere_draws_the_start_from_the_workspace_box(tmp_path):
    """--start-anywhere: the hand starts at a point of START_BOX that is not a small offset of the task's start
    (episodes spread over the box), the expert still succeeds, and it cannot be combined with --start-offset."""
    import pytest

    from vidreward.pipeline.render_demos import START_BOX, rollout

    kw = dict(output=tmp_path, tasks=["reach-v3"], cameras=["corner"], size=32)
    cfg = RenderConfig(**kw, start_anywhere=True)
    starts = np.array([rollout("reach-v3", e, 1000 + e, 0, cfg, render=False)["states"][0][:3] for e in range(4)])
    lo, hi = np.array(START_BOX)
    assert ((starts > lo - 0.01) & (starts < hi + 0.01)).all()
    plain = rollout("reach-v3", 0, 1000, 0, RenderConfig(**kw), render=False)["states"][0][:3]
    assert np.abs(starts - plain).max() > 0.2  # beyond what --start-offset allows
    assert np.ptp(starts[:, 0]) > 0.2  # not one pose
    with pytest.raises(ValueError, match="exclude each other"):
        RenderConfig(**kw, start_anywhere=True, start_offset=0.1)


def test_an_episode_the_expert_cannot_finish_is_a_reject_record_not_a_crash(tmp_path):
    """When every attempt fails (here: a 1-step budget), the episode is listed in rejects.json, the labels hold
    no clip of it, nothing else is lost, and a rerun reads the record instead of retrying."""
    from vidreward.pipeline.render_demos import run_render

    cfg = RenderConfig(output=tmp_path, tasks=["reach-v3"], episodes=2, cameras=["corner"], size=32, max_steps=1)
    assert run_render(cfg) == []
    rejects = json.loads((tmp_path / "rejects.json").read_text())
    assert [(r["task"], r["episode"]) for r in rejects] == [("reach-v3", 0), ("reach-v3", 1)]
    assert json.loads((tmp_path / "labels" / "train.json").read_text()) == []
    records = sorted((tmp_path / ".episodes").glob("*.json"))
    stamps = [p.stat().st_mtime_ns for p in records]
    assert run_render(cfg) == [] and [p.stat().st_mtime_ns for p in records] == stamps
    # A run of other tasks into the same folder keeps these listed (the labels merge the same way).
    other = RenderConfig(
        output=tmp_path, tasks=["drawer-close-v3"], episodes=1, cameras=["corner"], size=32, max_steps=1
    )
    assert run_render(other) == []
    rejects = json.loads((tmp_path / "rejects.json").read_text())
    assert [(r["task"], r["episode"]) for r in rejects] == [("drawer-close-v3", 0), ("reach-v3", 0), ("reach-v3", 1)]


def test_frames_rendered_from_snapshots_equal_frames_rendered_while_simulating(tmp_path):
    """render-demos simulates each attempt once and renders the successful one from snapshots of the simulation;
    every view (a jittered named camera, a random view, a hand-carried view, randomised appearance) gets exactly
    the frames rendering during the simulation gives (and they move: a snapshot is a copy, not a live view)."""
    from vidreward.pipeline.render_demos import rollout

    cfg = RenderConfig(output=tmp_path, tasks=["drawer-close-v3"], cameras=["corner"], views=1, hand_views=1,
                       appearance=True, camera_jitter=10, poses_per_camera=2, fps=10, speed_range=(0.5, 0.5),
                       size=32)  # fmt: skip
    replay = rollout("drawer-close-v3", 0, 11, 0, cfg, render=True)
    live = rollout("drawer-close-v3", 0, 11, 0, cfg, render=True, live=True)
    assert (
        replay is not None
        and live is not None
        and replay["views"].keys() == live["views"].keys() == {"corner", "v0", "h0"}
    )
    for v in live["views"]:
        a, b = np.stack(replay["frames"][v]), np.stack(live["frames"][v])
        assert len(a) >= 5 and a.shape == b.shape and (a == b).all(), v
        assert np.abs(a[-1].astype(int) - a[0].astype(int)).mean() > 1  # the frames do move
    assert replay["states"] and np.allclose(replay["states"][-1], live["states"][-1])


def test_the_experts_clipped_action_warning_is_silenced_and_nothing_else():
    import warnings

    from vidreward.datasets.metaworld_render import expert_policy, make_env

    env = make_env("push-v3", seed=0)
    obs, _ = env.reset(seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        policy = expert_policy("push-v3")
        for _ in range(30):
            obs, *_ = env.step(policy.get_action(obs))
        warnings.warn("another warning", UserWarning, stacklevel=1)
    messages = [str(w.message) for w in caught]
    assert not [m for m in messages if "Constant(s) may be too high" in m]
    assert "another warning" in messages
    env.close()
