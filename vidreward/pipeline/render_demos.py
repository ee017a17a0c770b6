"""``vidreward render-demos``: Meta-World expert videos written in the Something-Something-v2 layout.

For each task and episode, Meta-World's scripted expert runs from a seeded random initial state; every
control step (80 Hz) is rendered offscreen from each camera. Only successful episodes are kept, with a
few steps after success. Output::

    DIR/videos/<id>.webm                 VP9 at --fps (80 = every control step), one per view per episode
    DIR/labels/{train,validation,test}.json
                                         [{"id", "label", "template", "placeholders", "class", "source_video",
                                           "task", "camera", "pose", "seed", "episode", "jitter",
                                           "task_reward": Meta-World's dense reward at each frame}]
    DIR/.episodes/<task>-e<k>.json       per-episode record, so an interrupted run resumes

``--lerobot DIR2`` also writes the episodes as a LeRobot v3.0 dataset (state, action, reward, success,
one video key per camera).
"""

from __future__ import annotations

import json
import logging
import sys
import zlib
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

import av
import numpy as np
from tqdm import tqdm

from vidreward.datasets.lerobot_io import write_lerobot
from vidreward.datasets.metaworld_render import (
    CAMERAS,
    CONTROL_HZ,
    Appearance,
    FrameRenderer,
    Jitter,
    View,
    expert_policy,
    make_env,
)
from vidreward.datasets.shards import write_atomic
from vidreward.pipeline.executors import ordered_map

log = logging.getLogger(__name__)

ORBIT_ELEVATION = -35.0  # --orbit cameras' default elevation (deg below the horizon; corner2 looks from about -35)
ORBIT_DISTANCE = 1.6  # and distance from VIEW_LOOKAT (m; the middle of VIEW_RANGES' distance)

DEFAULT_TASKS = (
    "reach-v3", "push-v3", "drawer-open-v3", "drawer-close-v3", "door-open-v3", "button-press-v3",
    "button-press-topdown-v3",
)  # fmt: skip

# SSv2-style labels: template with [something] placeholders, filled in as the label.
TASK_TEXT = {
    "reach-v3": ("Moving [something] to [something]", ["gripper", "a target"]),
    "push-v3": ("Pushing [something] to [something]", ["a puck", "a target"]),
    "drawer-open-v3": ("Opening [something]", ["a drawer"]),
    "drawer-close-v3": ("Closing [something]", ["a drawer"]),
    "door-open-v3": ("Opening [something]", ["a door"]),
    "door-close-v3": ("Closing [something]", ["a door"]),
    "button-press-v3": ("Pushing [something]", ["a button"]),
    "button-press-topdown-v3": ("Pushing [something] from above", ["a button"]),
    "window-open-v3": ("Sliding [something] open", ["a window"]),
    "window-close-v3": ("Sliding [something] closed", ["a window"]),
    "faucet-open-v3": ("Turning [something] on", ["a faucet"]),
    "faucet-close-v3": ("Turning [something] off", ["a faucet"]),
}


def task_text(task: str) -> tuple[str, str, list[str]]:
    """(label, template, placeholders) for ``task``, SSv2 style."""
    template, ph = TASK_TEXT.get(task, ("Doing [something]", [task.removesuffix("-v3").replace("-", " ")]))
    label = template
    for p in ph:
        label = label.replace("[something]", p, 1)
    return label, template, ph


@dataclass
class RenderConfig:
    output: Path  # SSv2-layout directory to write
    tasks: list[str] = field(default_factory=lambda: list(DEFAULT_TASKS))  # Meta-World v3 task names
    episodes: int = 8  # successful episodes per task
    seed: int = 0  # base seed; each episode's seed derives from (seed, task, episode)
    cameras: list[str] = field(default_factory=lambda: ["corner", "corner3"])  # one clip per camera
    camera_jitter: float = 0.0  # max random camera perturbation in degrees (see Jitter.sample)
    poses_per_camera: int = 0  # K > 0: K jittered poses per camera shared by every task (so same-task and
    # other-task negatives can share the positive's viewpoint); 0: a pose per episode
    episodes_per_pose: int | None = None  # with K: episode e uses pose (e // M) % K, so consecutive episodes pair
    # up (a validation or test split of two episodes per task still has a same-pose pair); None: 2 with K, and
    # giving it without K is an error (it would be ignored)
    tasks_per_pose: int = 0  # with K: N > 0 gives each block of N tasks (in --tasks order; the last block takes the
    # remainder) its own K pose groups, so the data holds about len(tasks) / N times more viewpoints and looks;
    # 0: every task shares the same K (with E episodes per task only E / M groups exist, however many tasks)
    views: int = 0  # V > 0: also V random free-camera views per episode (``camera`` "random"; VIEW_RANGES), drawn
    # per pose group like the jittered poses, all rendered from the one simulation
    hand_views: int = 0  # H > 0: also H random hand-carried views per episode (``camera`` "hand";
    # HAND_VIEW_RANGES): cameras that move with the end effector, as egocentric and wrist cameras do
    orbit: tuple[float, ...] = ()  # azimuths (deg, free-camera convention): also one fixed free camera per azimuth
    # looking at VIEW_LOOKAT from orbit_elevation / orbit_distance, the same for every episode (``camera``
    # "orbit<az>"): a viewpoint sweep around the workspace, for measuring where a reward stops transferring
    orbit_elevation: float | None = None  # deg below the horizon; None: ORBIT_ELEVATION (corner2's, about -35)
    orbit_distance: float | None = None  # m from the look-at point; None: ORBIT_DISTANCE (the middle of VIEW_RANGES)
    orbit_fovy: float | None = None  # deg; None: the free camera's global 45 (the random views' default)
    appearance: bool = False  # randomise texture tints and lights per pose group (APPEARANCE_RANGES)
    random_fov: bool = False  # random and hand views get a random field of view (VIEW_RANGES / HAND_VIEW_RANGES
    # "fovy"); named cameras keep their own
    fps: float = CONTROL_HZ  # video frame rate: a frame every CONTROL_HZ / fps control steps (80 Hz control)
    size: int = 128  # rendered frame size (square)
    val_fraction: float = 0.2  # share of episodes per task listed in validation.json (checkpoint selection)
    test_fraction: float = 0.0  # share of episodes per task listed in test.json (reported, never selected on)
    tail_steps: int = 8  # steps kept after the first success
    max_steps: int = 500  # give up an episode after this many steps (at full speed; scaled by 1 / speed)
    speed_range: tuple[float, float] = (1.0, 1.0)  # per-episode demonstrator speed s ~ U(lo, hi): the expert's
    # motion commands (not the gripper) are scaled by s, so clips last about 1/s times longer
    pause_prob: float = 0.0  # per step, the chance the demonstrator hesitates (holds still) for 2-8 steps
    start_offset: float = 0.0  # per-episode offset (metres, each axis ~ U(-o, o)) of the hand's start position,
    # within the task's mocap box: clips that all start from one arm pose let a model read progress off how far the
    # arm has moved from it (``bench/perturbed_rollouts.py``'s drift episodes)
    start_anywhere: bool = False  # the hand starts anywhere in START_BOX (uniform), not around the task's own start:
    # offsets centred on the one start still leave "far from that pose" correlated with time
    workers: int = 1
    lerobot: Path | None = None  # also write a LeRobot v3.0 dataset here

    def __post_init__(self) -> None:
        self.output = Path(self.output)
        bad = [c for c in self.cameras if c not in CAMERAS]
        if bad:
            raise ValueError(f"unknown camera(s) {', '.join(bad)}; choose from {', '.join(CAMERAS)}")
        from metaworld.policies import ENV_POLICY_MAP

        bad = [t for t in self.tasks if t not in ENV_POLICY_MAP]
        if bad:
            raise ValueError(f"unknown Meta-World task(s) or no expert policy: {', '.join(bad)}")
        if self.episodes < 1:
            raise ValueError("--episodes must be at least 1")
        if not 0.0 <= self.val_fraction <= 1.0 or not 0.0 <= self.test_fraction <= 1.0:
            raise ValueError("--val-fraction and --test-fraction must be in [0, 1]")
        if self.val_fraction + self.test_fraction > 1.0 + 1e-9:
            raise ValueError("--val-fraction + --test-fraction must not exceed 1")
        if self.size < 16:
            raise ValueError("--size must be at least 16")
        if self.workers < 1:
            raise ValueError(f"--workers must be at least 1, got {self.workers}")
        if len(self.speed_range) != 2:
            raise ValueError(f"--speed-range takes two values lo,hi, got {','.join(map(str, self.speed_range))}")
        lo, hi = self.speed_range
        if not 0.05 <= lo <= hi <= 1.0:
            raise ValueError(f"--speed-range must satisfy 0.05 <= lo <= hi <= 1, got {lo},{hi}")
        if not 0.0 <= self.pause_prob < 0.5:
            raise ValueError(f"--pause-prob must be in [0, 0.5), got {self.pause_prob}")
        if not 0.0 <= self.start_offset <= 0.2:
            raise ValueError(f"--start-offset must be in [0, 0.2] metres, got {self.start_offset}")
        if self.start_anywhere and self.start_offset:
            raise ValueError("--start-anywhere and --start-offset exclude each other")
        if self.views < 0 or self.hand_views < 0:
            raise ValueError(f"--views and --hand-views must be >= 0, got {self.views} and {self.hand_views}")
        if not self.cameras and not self.views and not self.hand_views and not self.orbit:
            raise ValueError("nothing to render: give --cameras, --views, --hand-views or --orbit")
        self.orbit = tuple(float(a) for a in self.orbit)
        bad = [f"{a:g}" for a in self.orbit if not 0.0 <= a < 360.0]
        if bad or len(set(self.orbit)) != len(self.orbit):
            raise ValueError(
                f"--orbit takes distinct azimuths in [0, 360) degrees, got {','.join(f'{a:g}' for a in self.orbit)}"
            )
        given = [
            f
            for f, v in (
                ("--orbit-elevation", self.orbit_elevation),
                ("--orbit-distance", self.orbit_distance),
                ("--orbit-fovy", self.orbit_fovy),
            )
            if v is not None
        ]
        if given and not self.orbit:
            raise ValueError(
                f"{' and '.join(given)} {'needs' if len(given) == 1 else 'need'} --orbit AZ,... "
                "(without orbit cameras it would be ignored)"
            )
        self.orbit_elevation = ORBIT_ELEVATION if self.orbit_elevation is None else float(self.orbit_elevation)
        self.orbit_distance = ORBIT_DISTANCE if self.orbit_distance is None else float(self.orbit_distance)
        if not -90.0 < self.orbit_elevation < 0.0 or not 0.1 <= self.orbit_distance <= 5.0:
            raise ValueError(
                "--orbit-elevation must be in (-90, 0) degrees and --orbit-distance in [0.1, 5] m, got "
                f"{self.orbit_elevation:g} and {self.orbit_distance:g}"
            )
        if self.orbit_fovy is not None and not 1.0 <= self.orbit_fovy <= 170.0:  # View's own bound, named by flag
            raise ValueError(f"--orbit-fovy must be in [1, 170] degrees, got {self.orbit_fovy:g}")
        if self.fps <= 0 or abs(CONTROL_HZ / self.fps - round(CONTROL_HZ / self.fps)) > 1e-6:
            raise ValueError(
                f"--fps must divide the {CONTROL_HZ:g} Hz control rate (80, 40, 20, 16, 10, ...), got {self.fps}"
            )
        if self.tail_steps < CONTROL_HZ / self.fps:
            raise ValueError(f"--fps {self.fps:g} keeps no frame after success with {self.tail_steps} tail steps")
        if self.lerobot is not None and self.fps != CONTROL_HZ:
            raise ValueError(f"--lerobot records every control step: use --fps {CONTROL_HZ:g} with it")
        if self.episodes_per_pose is not None and not self.poses_per_camera:
            raise ValueError(
                "--episodes-per-pose needs --poses-per-camera K (without K every episode has its own poses)"
            )
        if self.episodes_per_pose is None:
            self.episodes_per_pose = 2
        if self.poses_per_camera < 0 or self.episodes_per_pose < 1:
            raise ValueError("--poses-per-camera must be >= 0 and --episodes-per-pose >= 1")
        if self.tasks_per_pose < 0:
            raise ValueError(f"--tasks-per-pose must be >= 0, got {self.tasks_per_pose}")
        if self.tasks_per_pose and not self.poses_per_camera:
            raise ValueError("--tasks-per-pose needs --poses-per-camera K (without K every episode has its own poses)")
        if self.lerobot is not None:
            self.lerobot = Path(self.lerobot)


def episode_seed(seed: int, task: str, episode: int, attempt: int) -> int:
    return (seed * 1_000_003 + zlib.crc32(task.encode()) + 7919 * episode + 104_729 * attempt) % (2**31)


def pose_block(cfg: RenderConfig, task: str | None) -> int:
    """Which block of ``tasks_per_pose`` tasks ``task`` shares its pose groups with (0 for every task without it,
    and for an unknown or missing task)."""
    n = cfg.tasks_per_pose
    if n <= 0 or task not in cfg.tasks:
        return 0
    return min(cfg.tasks.index(task) // n, max(len(cfg.tasks) // n, 1) - 1)


def pose_index(cfg: RenderConfig, episode: int, task: str | None) -> tuple[int, int]:
    """(k, block) of ``episode`` with ``poses_per_camera`` K: its pose group (episode // episodes_per_pose) % K
    within the task's ``pose_block``."""
    return (episode // cfg.episodes_per_pose) % cfg.poses_per_camera, pose_block(cfg, task)


def camera_pose(cfg: RenderConfig, camera: str, episode: int, episode_seed_: int,
                task: str | None = None) -> tuple[str, Jitter]:  # fmt: skip
    """(pose id, jitter) of ``camera`` for ``episode``. With ``poses_per_camera`` K the pose depends only on
    (seed, camera, (episode // episodes_per_pose) % K) and the task's ``pose_block``, shared by every task of the
    block; without it each episode has its own; without jitter every clip of a camera shares the named pose."""
    if cfg.camera_jitter <= 0:
        return camera, Jitter()
    if cfg.poses_per_camera > 0:
        k, b = pose_index(cfg, episode, task)
        name = f"{camera}/p{k}" + (f"b{b}" if b else "")
        return name, Jitter.sample(cfg.camera_jitter, cfg.seed * 1_000_003 + 7919 * k + 1 + 104_729 * b, camera)
    return f"{camera}/s{episode_seed_}", Jitter.sample(cfg.camera_jitter, episode_seed_, camera)


def pose_group(cfg: RenderConfig, episode: int, episode_seed_: int, task: str | None = None) -> tuple[str, list[int]]:
    """(group id, rng seed) of the random views and appearance of ``episode``: shared by the tasks of a
    ``pose_block`` and by ``episodes_per_pose`` consecutive episodes with ``poses_per_camera`` K, else the
    episode's own. Block 0 keeps the ids and draws of data rendered before blocks existed."""
    if cfg.poses_per_camera > 0:
        k, b = pose_index(cfg, episode, task)
        return (f"p{k}b{b}", [cfg.seed, 7919, k, b]) if b else (f"p{k}", [cfg.seed, 7919, k])
    return f"s{episode_seed_}", [episode_seed_, 7919]


def episode_views(cfg: RenderConfig, episode: int, episode_seed_: int,
                  task: str | None = None) -> dict[str, tuple[str, str | View]]:  # fmt: skip
    """``{clip suffix: (pose id, camera)}`` for every view of ``episode``: the named cameras (jittered as
    ``camera_pose`` says), then ``cfg.views`` random free-camera views and ``cfg.hand_views`` hand-carried
    views of the episode's pose group, then the fixed ``cfg.orbit`` cameras."""
    group, gseed = pose_group(cfg, episode, episode_seed_, task)
    views = {c: (camera_pose(cfg, c, episode, episode_seed_, task)[0], c) for c in cfg.cameras}
    for j in range(cfg.views):
        views[f"v{j}"] = (f"random/{group}v{j}", View.sample(np.random.default_rng([*gseed, j]), cfg.random_fov))
    for j in range(cfg.hand_views):
        views[f"h{j}"] = (f"hand/{group}h{j}", View.sample_hand(np.random.default_rng([*gseed, 31, j]), cfg.random_fov))
    for az in cfg.orbit:
        name = orbit_name(az)
        views[name] = (name, View(az, cfg.orbit_elevation, cfg.orbit_distance, fovy=cfg.orbit_fovy, name=name))
    return views


def orbit_name(azimuth: float) -> str:
    """The view suffix, pose id and ``camera`` label of an ``orbit`` camera: "orbit150", "orbit147.5"."""
    return f"orbit{azimuth:03.0f}" if float(azimuth).is_integer() else f"orbit{azimuth:g}"


def view_names(cfg: RenderConfig) -> list[str]:
    """The clip suffixes of every episode's views, in ``episode_views`` order (the same for every episode)."""
    return list(episode_views(cfg, 0, 0))


def camera_label(cam: str | View) -> str:
    """The ``camera`` label of a clip: the named camera, "random" for a free view, "hand" for a hand-carried one."""
    if isinstance(cam, View):
        return cam.name or ("hand" if cam.track == "hand" else "random")
    return cam


def episode_appearance(cfg: RenderConfig, episode: int, episode_seed_: int,
                       task: str | None = None) -> tuple[str, Appearance]:  # fmt: skip
    if not cfg.appearance:
        return "default", Appearance()
    group, gseed = pose_group(cfg, episode, episode_seed_, task)
    return group, Appearance.sample(np.random.default_rng([*gseed, 104_729]))


class Demonstrator:
    """The scripted expert played at a per-episode speed, with hesitations: varied timing, as between human
    demonstrators. ``speed`` scales the motion part of each action (xyz deltas; the gripper command is kept);
    with ``pause_prob`` it holds still (zero motion, same gripper) for 2-8 steps now and then."""

    def __init__(self, task: str, speed: float, pause_prob: float, rng: np.random.Generator):
        self.policy, self.speed, self.pause_prob, self.rng = expert_policy(task), speed, pause_prob, rng
        self.hold = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        action = np.clip(self.policy.get_action(obs), -1.0, 1.0)
        if self.hold == 0 and self.pause_prob and self.rng.random() < self.pause_prob:
            self.hold = int(self.rng.integers(2, 9))
        if self.hold:
            self.hold -= 1
            action[:3] = 0.0
        else:
            action[:3] *= self.speed
        return action


def write_webm(path: Path, frames: list[np.ndarray], fps: float) -> None:
    """VP9 in WebM (the SSv2 release format), written to a temp name and renamed when complete."""
    tmp = path.with_name(path.stem + ".tmp.webm")
    with av.open(str(tmp), "w") as container:
        stream = container.add_stream("libvpx-vp9", rate=int(round(fps)))
        stream.width, stream.height = frames[0].shape[1], frames[0].shape[0]
        stream.pix_fmt = "yuv420p"
        stream.options = {"crf": "28", "b:v": "0", "deadline": "realtime", "cpu-used": "8", "row-mt": "1"}
        for img in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    tmp.replace(path)


# Where --start-anywhere puts the hand (metres, world frame): Meta-World's mocap box for the Sawyer tasks
# (x -0.5..0.5, y 0.4..1.0, z 0.05..0.5, faucet tasks lower) less 5 cm on each side, so the mocap can reach it.
START_BOX = ((-0.45, 0.45, 0.1), (0.45, 0.95, 0.45))


def offset_hand_start(
    env, offset: float, rng: np.random.Generator, anywhere: bool = False, shrink: float = 1.0
) -> None:
    """Move the hand's reset position (``hand_init_pos``, where ``reset`` drives the mocap): by U(-offset, offset)
    per axis, or (``anywhere``) to a uniform point of START_BOX, in both cases ``shrink`` of the way from the task's
    own start (retries move back towards it) and clipped to the task's mocap box; nothing when neither is asked.
    Its own generator, so the episode's other draws (speed, hesitations) stay those of an unoffset run."""
    if offset or anywhere:
        u = env.unwrapped
        start = np.asarray(u.hand_init_pos, np.float64)
        target = rng.uniform(*START_BOX) if anywhere else start + rng.uniform(-offset, offset, 3)
        u.hand_init_pos = np.clip(start + shrink * (target - start), u.mocap_low, u.mocap_high)


def rollout(task: str, episode: int, seed: int, attempt: int, cfg: RenderConfig, render: bool,
            live: bool = False) -> dict | None:  # fmt: skip
    """One attempt at an episode: the expert (at this attempt's speed) from the seeded initial state. With
    ``render``, every view is rendered at every ``80 / fps``-th control step: from a snapshot of the simulation
    taken there, once the attempt has succeeded (a failed attempt renders nothing), or with ``live`` while it
    runs; both give the same frames. None when the expert fails."""
    rng = np.random.default_rng([seed, 17])
    # Some scripted experts fail when slowed down (push, door-open): each retry moves the speed a quarter
    # of the way to full speed and hesitates less, so the last attempt is the expert as written.
    drawn = float(rng.uniform(*cfg.speed_range))
    speed = drawn + (1.0 - drawn) * attempt / 4
    pause_prob = cfg.pause_prob * (1 - attempt / 4)
    demonstrator = Demonstrator(task, speed, pause_prob, rng)
    max_steps = int(cfg.max_steps / speed / (1 - pause_prob))
    env = make_env(task, seed, max_episode_steps=max_steps + cfg.tail_steps + 1)
    offset_hand_start(env, cfg.start_offset, np.random.default_rng([seed, 29]), cfg.start_anywhere, 1 - attempt / 4)
    renderer = FrameRenderer(env, cfg.size, cfg.size) if render else None
    every = int(round(CONTROL_HZ / cfg.fps))
    views = episode_views(cfg, episode, seed, task)
    try:
        if renderer is not None:
            for cam in cfg.cameras:
                renderer.set_jitter(cam, camera_pose(cfg, cam, episode, seed, task)[1])
            renderer.set_appearance(episode_appearance(cfg, episode, seed, task)[1])
        obs, _ = env.reset(seed=seed)
        frames: dict[str, list[np.ndarray]] = {v: [] for v in views}
        snaps = []

        def draw() -> None:  # one simulation, every view at the same step
            for v, (_, cam) in views.items():
                frames[v].append(renderer.render(cam))

        def grab() -> None:
            if live:
                draw()
            else:
                snaps.append(renderer.snapshot())

        if renderer is not None:
            grab()
        # Meta-World's dense reward at every rendered frame (the reset state scored with a zero action): the
        # task's own progress, which eval sets beside the frame index (time is only a proxy for progress when
        # the demonstrator hesitates or retries).
        frame_rewards = [float(env.unwrapped.evaluate_state(obs, np.zeros(env.action_space.shape))[0])]
        states, actions, rewards, successes = [obs.copy()], [], [], []
        success_at = None
        for t in range(max_steps + cfg.tail_steps):
            action = demonstrator.act(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            if (t + 1) % every == 0:
                frame_rewards.append(float(reward))
                if renderer is not None:
                    grab()
            states.append(obs.copy())
            actions.append(action.astype(np.float32))
            rewards.append(float(reward))
            successes.append(bool(info["success"]))
            if success_at is None and info["success"]:
                success_at = t
            if success_at is not None and t >= success_at + cfg.tail_steps:
                break
            if truncated and success_at is None:
                break
        if success_at is None:
            return None
        for snap in snaps:
            renderer.restore(snap)
            draw()
    finally:
        if renderer is not None:
            renderer.close()
        env.close()
    return {"success_at": success_at, "speed": speed, "states": states, "actions": actions, "rewards": rewards,
            "successes": successes, "frames": frames, "views": views, "frame_rewards": frame_rewards}  # fmt: skip


def render_episode(job: tuple[str, int], cfg: RenderConfig) -> dict:
    """Worker task: run the expert for one (task, episode), write one webm per view. Each attempt is simulated
    once, keeping a snapshot of the simulation at every frame; only the successful one is rendered (rendering a
    failed slow attempt would be wasted), from its snapshots."""
    task, episode = job
    record_path = cfg.output / ".episodes" / f"{task}-e{episode:04d}.json"
    if record_path.exists():
        return json.loads(record_path.read_text())
    for attempt in range(5):
        seed = episode_seed(cfg.seed, task, episode, attempt)
        run = rollout(task, episode, seed, attempt, cfg, render=True)
        if run is not None:
            break
    else:  # a reject record: the other episodes still render, and a rerun does not retry this one
        record = {"task": task, "episode": episode, "entries": [], "rejected": "the expert failed 5 attempts"}
        record_path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(record_path, json.dumps(record).encode())
        return record
    success_at, speed, views, frames = run["success_at"], run["speed"], run["views"], run["frames"]
    states, actions, rewards, successes = run["states"], run["actions"], run["rewards"], run["successes"]
    look_id = episode_appearance(cfg, episode, seed, task)[0]
    label, template, placeholders = task_text(task)
    entries = []
    for c, (pose, cam) in views.items():
        vid = f"{task.removesuffix('-v3')}-s{cfg.seed}-e{episode:03d}-{c}"
        (cfg.output / "videos").mkdir(parents=True, exist_ok=True)
        write_webm(cfg.output / "videos" / f"{vid}.webm", frames[c], cfg.fps)
        extra = {"view_params": asdict(cam)} if isinstance(cam, View) else {}
        entries.append({**extra,
            "id": vid, "label": label, "template": template, "placeholders": placeholders,
            "speed": round(speed, 4), "class": task, "source_video": f"{task.removesuffix('-v3')}-s{cfg.seed}-e{episode:03d}",
            "task": task, "camera": camera_label(cam), "view": c, "pose": pose,
            "appearance": look_id, "seed": seed, "episode": episode, "jitter": cfg.camera_jitter,
            "task_reward": [round(r, 4) for r in run["frame_rewards"]],
        })  # fmt: skip
    record = {"task": task, "episode": episode, "seed": seed, "steps": len(actions), "success_at": success_at,
              "speed": speed, "entries": entries}  # fmt: skip
    record_path.parent.mkdir(parents=True, exist_ok=True)
    if cfg.lerobot is not None:
        npz = record_path.with_suffix(".npz")
        np.savez_compressed(
            npz, states=np.asarray(states, np.float32), actions=np.asarray(actions, np.float32),
            rewards=np.asarray(rewards, np.float32), successes=np.asarray(successes),
            **{f"frames_{c}": np.asarray(frames[c]) for c in views},
        )  # fmt: skip
        record["arrays"] = npz.name
    write_atomic(record_path, json.dumps(record).encode())
    return record


def _lerobot_episodes(records: list[dict], cfg: RenderConfig):
    for rec in records:
        arr = np.load(cfg.output / ".episodes" / rec["arrays"])
        yield {**{k: arr[k] for k in arr.files}, "task": task_text(rec["task"])[0]}


def episode_split(episode: int, cfg: RenderConfig) -> str:
    """The last ``test_fraction`` of each task's episodes are test, the ``val_fraction`` before them validation."""
    n_test = int(round(cfg.test_fraction * cfg.episodes))
    n_val = int(round(cfg.val_fraction * cfg.episodes))
    if episode >= cfg.episodes - n_test:
        return "test"
    return "validation" if episode >= cfg.episodes - n_test - n_val else "train"


def run_render(cfg: RenderConfig) -> list[dict]:
    (cfg.output / "labels").mkdir(parents=True, exist_ok=True)
    jobs = [(task, ep) for task in cfg.tasks for ep in range(cfg.episodes)]
    fn = partial(render_episode, cfg=cfg)
    records = []
    for rec in tqdm(ordered_map(fn, jobs, "local", cfg.workers), total=len(jobs), desc="render", unit="episode"):
        records.append(rec)
    rejected = [{k: r[k] for k in ("task", "episode", "rejected")} for r in records if r.get("rejected")]
    # Merged like the labels below: another run into this folder (other tasks) keeps its rejects listed.
    path, ours = cfg.output / "rejects.json", set(jobs)
    kept = [r for r in json.loads(path.read_text()) if (r["task"], r["episode"]) not in ours] if path.exists() else []
    write_atomic(path, json.dumps(sorted(kept + rejected, key=lambda r: (r["task"], r["episode"])), indent=1).encode())
    for r in rejected:
        print(f"render-demos: rejected {r['task']} episode {r['episode']}: {r['rejected']}", file=sys.stderr)
    records = [r for r in records if not r.get("rejected")]
    splits: dict[str, list] = {"train": [], "validation": [], "test": []}
    for rec in records:
        splits[episode_split(rec["episode"], cfg)].extend(rec["entries"])
    # Merge with entries other runs wrote into the same folder (e.g. other tasks or cameras).
    ours = {e["id"] for entries in splits.values() for e in entries}
    for split, entries in splits.items():
        path = cfg.output / "labels" / f"{split}.json"
        kept = [e for e in json.loads(path.read_text()) if e["id"] not in ours] if path.exists() else []
        merged = sorted(kept + entries, key=lambda e: e["id"])
        write_atomic(path, json.dumps(merged, indent=1).encode())
    if cfg.lerobot is not None:
        write_lerobot(cfg.lerobot, _lerobot_episodes(records, cfg), int(CONTROL_HZ), view_names(cfg), cfg.size,
                      repo_id="vidreward/metaworld-demos")  # fmt: skip
    return records
