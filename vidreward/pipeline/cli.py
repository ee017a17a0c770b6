"""The ``vidreward`` command line: one sub-command per pipeline stage.

Each sub-command parses flags into the stage's typed config dataclass (validated in ``__post_init__``),
runs the stage, and turns expected failures (bad flags, missing or unwritable paths, unreadable inputs)
into one line on stderr and exit status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from vidreward.runtime import keep_freed_memory

SUBCOMMANDS: dict = {}


class UserError(Exception):
    """A mistake the user can fix; printed as one line."""


def subcommand(name: str, help: str):
    def register(fn):
        SUBCOMMANDS[name] = (fn, help)
        return fn

    return register


def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def _check_writable(path: Path) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise UserError(f"output directory {path} is not writable: {err.strerror or err}") from None


@subcommand("render-demos", "render Meta-World expert videos in the Something-Something-v2 layout")
def _render_demos(p: argparse.ArgumentParser):
    from vidreward.pipeline.render_demos import DEFAULT_TASKS

    p.add_argument("--tasks", type=_csv, default=list(DEFAULT_TASKS), help="comma-separated Meta-World v3 tasks")
    p.add_argument("--episodes", type=int, default=8, help="successful episodes per task")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cameras", type=_csv, default=["corner", "corner3"], help="comma-separated camera names")
    p.add_argument("--camera-jitter", type=float, default=0.0, help="max random camera perturbation (degrees)")
    p.add_argument("--poses-per-camera", type=int, default=0,
                   help="K jittered poses per camera shared across episodes and tasks (0: one per episode)")  # fmt: skip
    p.add_argument("--episodes-per-pose", type=int, default=None,
                   help="with --poses-per-camera: consecutive episodes sharing a pose (default 2)")  # fmt: skip
    p.add_argument("--tasks-per-pose", type=int, default=0,
                   help="with --poses-per-camera: each block of N tasks (in --tasks order) gets its own K pose groups "
                        "(more viewpoints and looks); 0: all tasks share them")  # fmt: skip

    def speed_range(text: str) -> tuple[float, ...]:  # named: argparse shows it in "invalid speed_range value"
        return tuple(float(v) for v in _csv(text))

    p.add_argument("--speed-range", type=speed_range, default=(1.0, 1.0),
                   help="lo,hi: per-episode demonstrator speed (motion scaled by U(lo, hi)); 1,1 = full speed")  # fmt: skip
    p.add_argument("--pause-prob", type=float, default=0.0, help="per-step chance of a 2-8 step hesitation")
    p.add_argument("--start-offset", type=float, default=0.0,
                   help="per-episode offset (m, each axis U(-o, o)) of the hand's start position")  # fmt: skip
    p.add_argument("--start-anywhere", action="store_true",
                   help="the hand starts at a uniform point of the workspace (START_BOX), not at the task's start")  # fmt: skip
    p.add_argument(
        "--views",
        type=int,
        default=0,
        help="also render V random free-camera views per episode (ranges: VIEW_RANGES; per pose group)",
    )
    p.add_argument("--hand-views", type=int, default=0,
                   help="also render H random hand-carried views per episode, cameras moving with the end effector "
                        "like egocentric and wrist cameras (ranges: HAND_VIEW_RANGES; per pose group)")  # fmt: skip

    def azimuths(text: str) -> tuple[float, ...]:  # named for argparse's "invalid azimuths value"
        return tuple(float(v) for v in _csv(text))

    p.add_argument("--orbit", type=azimuths, default=(),
                   help="AZ,AZ,...: also one fixed free camera per azimuth (deg) around the workspace, the same for "
                        "every episode (camera 'orbit<az>'): a viewpoint sweep")  # fmt: skip
    p.add_argument("--orbit-elevation", type=float, default=None,
                   help="orbit cameras' elevation (deg below the horizon; -35, corner2's)")  # fmt: skip
    p.add_argument("--orbit-distance", type=float, default=None,
                   help="orbit cameras' distance from the workspace (m; 1.6)")  # fmt: skip
    p.add_argument("--orbit-fovy", type=float, default=None, help="orbit cameras' vertical field of view (deg; 45)")
    p.add_argument("--appearance", action="store_true", help="randomise texture tints and lights per pose group")
    p.add_argument("--random-fov", action="store_true",
                   help="random and hand views get a random field of view (VIEW_RANGES / HAND_VIEW_RANGES fovy)")  # fmt: skip
    p.add_argument("--fps", type=float, default=80.0, help="video frame rate (divides the 80 Hz control rate)")
    p.add_argument("--size", type=int, default=128, help="frame size in pixels (square)")
    p.add_argument("--val-fraction", type=float, default=0.2, help="share of episodes in validation.json")
    p.add_argument("--test-fraction", type=float, default=0.0,
                   help="share of episodes in test.json (never used to pick a checkpoint)")  # fmt: skip
    p.add_argument("--workers", type=int, default=1, help="parallel render processes")
    p.add_argument("--lerobot", type=Path, default=None, help="also write a LeRobot v3.0 dataset here")
    p.add_argument("--output", type=Path, required=True)

    def run(a):
        from vidreward.pipeline.render_demos import RenderConfig, run_render

        cfg = RenderConfig(
            output=a.output, tasks=a.tasks, episodes=a.episodes, seed=a.seed, cameras=a.cameras,
            camera_jitter=a.camera_jitter, poses_per_camera=a.poses_per_camera,
            episodes_per_pose=a.episodes_per_pose, tasks_per_pose=a.tasks_per_pose, speed_range=a.speed_range, pause_prob=a.pause_prob,
            start_offset=a.start_offset, start_anywhere=a.start_anywhere, size=a.size,
            views=a.views, hand_views=a.hand_views, orbit=a.orbit, orbit_elevation=a.orbit_elevation,
            orbit_distance=a.orbit_distance, orbit_fovy=a.orbit_fovy, appearance=a.appearance, random_fov=a.random_fov, fps=a.fps,
            val_fraction=a.val_fraction, test_fraction=a.test_fraction, workers=a.workers, lerobot=a.lerobot,
        )  # fmt: skip
        _check_writable(cfg.output)
        records = run_render(cfg)
        clips = sum(len(r["entries"]) for r in records)
        print(
            f"render-demos: {len(records)} episodes, {clips} clips -> {cfg.output}"
            f" ({len(cfg.tasks) * cfg.episodes - len(records)} rejected, listed in rejects.json)"
        )

    return run


@subcommand("shards", "decode clips into 10 fps JPEG frame shards (MCAP) with a parquet manifest")
def _shards(p: argparse.ArgumentParser):
    from vidreward.datasets.sources import SOURCES

    p.add_argument("--source", required=True, choices=sorted(SOURCES), help="input layout")
    p.add_argument("--input", type=Path, required=True, help="dataset root in that layout")
    p.add_argument("--output", type=Path, required=True, help="shard directory to write")
    p.add_argument("--fps", type=float, default=10.0, help="target frame rate")
    p.add_argument("--size", type=int, default=128, help="short side after resizing")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--executor", choices=["local", "ray"], default="local")
    p.add_argument("--ray-address", default=None, help="Ray cluster address (default: start a local one)")
    p.add_argument("--clips-per-shard", type=int, default=64)
    p.add_argument("--decode-threads", type=int, default=None, help="decoder threads per clip (default: auto)")

    def run(a):
        from vidreward.pipeline.shards import ShardsConfig, run_shards

        cfg = ShardsConfig(
            source=a.source, input=a.input, output=a.output, fps=a.fps, size=a.size, workers=a.workers,
            executor=a.executor, ray_address=a.ray_address, clips_per_shard=a.clips_per_shard,
            decode_threads=a.decode_threads,
        )  # fmt: skip
        if not cfg.input.is_dir():
            raise UserError(f"input root not found or not a directory: {cfg.input}")
        _check_writable(cfg.output)
        summary = run_shards(cfg)
        print(summary.line(cfg.output))

    return run


def _extra_subcommands() -> None:
    """Later stages register themselves here (imported lazily to keep ``--help`` fast)."""
    for module in ("vidreward.pipeline.train_cli", "vidreward.pipeline.eval_cli", "vidreward.pipeline.rl_cli"):
        try:
            __import__(module)
        except ModuleNotFoundError as err:
            if err.name != module:
                raise


def build_parser(argv: list[str] | None = None) -> tuple[argparse.ArgumentParser, dict]:
    """The parser; only the sub-command named in ``argv`` gets its flags (they may import torch), so
    ``vidreward shards`` starts fast."""
    _extra_subcommands()
    parser = argparse.ArgumentParser(prog="vidreward", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)
    chosen = next((a for a in (argv or []) if a in SUBCOMMANDS), None)
    runners = {}
    for name, (fn, help_) in SUBCOMMANDS.items():
        sp = sub.add_parser(name, help=help_, description=help_)
        if chosen is None or name == chosen:
            runners[name] = fn(sp)
    return parser, runners


def main(argv: list[str] | None = None) -> int:
    # Headless rendering and offline hubs are process-wide settings, chosen at the entry point only.
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
    keep_freed_memory()  # freed tensors reused, not page-faulted in again (vidreward/runtime.py)
    if not sys.stderr.isatty():  # logs and CI: a progress line every 5 s, not every 0.1 s
        os.environ.setdefault("TQDM_MININTERVAL", "5")
    argv = sys.argv[1:] if argv is None else argv
    parser, runners = build_parser(argv)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    from vidreward.datasets.sources import SourceError

    try:
        runners[args.command](args)
    except (UserError, ValueError, SourceError, FileNotFoundError, FileExistsError, PermissionError) as err:
        print(f"vidreward {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vidreward {args.command}: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    # Run through the importable module so sub-commands register into the same registry.
    from vidreward.pipeline.cli import main as _main

    sys.exit(_main())
