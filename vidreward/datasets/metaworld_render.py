"""Meta-World environments, scripted experts and a fast offscreen renderer with optional camera jitter.

Shared by ``vidreward render-demos`` (the embedded demo data) and the RL stage, so that the frames a
policy sees are rendered exactly like the video the reward was trained on. Needs ``MUJOCO_GL`` set by
the entry point (``egl`` headless, ``osmesa`` as a fallback) before MuJoCo is first imported.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

CAMERAS = ("corner", "corner2", "corner3", "topview", "behindGripper", "gripperPOV")
CONTROL_HZ = 80.0  # Meta-World: timestep 0.0025 s x frame_skip 5


def make_env(task: str, seed: int, max_episode_steps: int | None = None):
    """A seeded Meta-World v3 MT1 gymnasium env for ``task`` (e.g. ``"drawer-open-v3"``)."""
    import warnings

    import gymnasium as gym
    import metaworld  # noqa: F401  (registers Meta-World/* envs)

    # Meta-World's observations step outside its declared Box; gymnasium's checker warns every step.
    warnings.filterwarnings("ignore", module="gymnasium.utils.passive_env_checker")

    kwargs = {"env_name": task, "seed": seed}
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = max_episode_steps
    try:
        return gym.make("Meta-World/MT1", **kwargs)
    except (ValueError, KeyError) as err:
        raise ValueError(f"unknown Meta-World task {task!r}: {err}") from None


def expert_policy(task: str):
    """Meta-World's own scripted expert for ``task``."""
    from metaworld.policies import ENV_POLICY_MAP

    if task not in ENV_POLICY_MAP:
        raise ValueError(f"no scripted expert policy for task {task!r}")
    return ENV_POLICY_MAP[task]()


@dataclass(frozen=True)
class Jitter:
    """A camera perturbation: degrees of azimuth/elevation, relative distance change, look-at shift (m)."""

    azimuth: float = 0.0
    elevation: float = 0.0
    distance: float = 0.0
    lookat: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @staticmethod
    def sample(max_deg: float, seed: int, camera: str) -> Jitter:
        """Uniform jitter up to ``max_deg`` degrees, ``max_deg`` percent of distance, ``max_deg`` x 5 mm look-at."""
        if max_deg <= 0:
            return Jitter()
        rng = np.random.default_rng([seed, zlib.crc32(camera.encode())])
        az, el = rng.uniform(-max_deg, max_deg, size=2)
        dist = rng.uniform(-max_deg, max_deg) / 100.0
        look = rng.uniform(-1, 1, size=3) * max_deg * 0.005
        return Jitter(float(az), float(el), float(dist), tuple(float(v) for v in look))


def _axis_angle(axis: np.ndarray, deg: float) -> np.ndarray:
    axis = axis / (np.linalg.norm(axis) + 1e-12)
    a = np.deg2rad(deg)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


def jitter_pose(pos: np.ndarray, mat: np.ndarray, jitter: Jitter, world_fixed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Perturb a camera pose (``pos`` (3,), ``mat`` (3, 3) with camera axes as columns) about its look-at point.

    The look-at point is where the optical axis meets the table plane z=0 for world-fixed cameras, or
    0.3 m ahead for cameras carried by the robot. Roll is preserved, so a jittered view keeps the
    orientation of the named camera it comes from.
    """
    forward = -mat[:, 2]
    if world_fixed and forward[2] < -1e-3:
        d = float(np.clip(-pos[2] / forward[2], 0.3, 3.0))
    else:
        d = 0.3
    look = pos + d * forward
    rot = _axis_angle(np.array([0.0, 0.0, 1.0]), jitter.azimuth) @ _axis_angle(mat[:, 0], jitter.elevation)
    new_mat = rot @ mat
    new_look = look + np.asarray(jitter.lookat)
    new_pos = new_look - d * (1.0 + jitter.distance) * (-new_mat[:, 2])
    return new_pos, new_mat


class FrameRenderer:
    """Offscreen MuJoCo renderer of one Meta-World env, shadows and reflections off (about 4x faster on
    the CPU; irrelevant for reward learning).

    ``render(camera)`` returns (H, W, 3) uint8 RGB, oriented exactly as Meta-World's own ``env.render()``.
    """

    def __init__(self, env, width: int = 128, height: int = 128):
        import mujoco

        self._mj = mujoco
        self.env = env.unwrapped
        self.model = self.env.model
        self.renderer = mujoco.Renderer(self.model, height, width)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self._saved: dict[int, tuple] = {}

    def camera_id(self, camera: str) -> int:
        cid = self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_CAMERA, camera)
        if cid < 0:
            raise ValueError(f"unknown camera {camera!r}; choose from {', '.join(CAMERAS)}")
        return cid

    def set_jitter(self, camera: str, jitter: Jitter) -> None:
        """Move ``camera`` by ``jitter`` (relative to its original pose) until ``reset_cameras``."""
        m, cid = self.model, self.camera_id(camera)
        if cid not in self._saved:
            self._saved[cid] = (
                m.cam_pos[cid].copy(),
                m.cam_quat[cid].copy(),
                m.cam_pos0[cid].copy(),
                m.cam_mat0[cid].copy(),
            )
        pos, quat, pos0, mat0 = self._saved[cid]
        if m.cam_mode[cid] == self._mj.mjtCamLight.mjCAMLIGHT_FIXED:
            mat = np.zeros(9)
            self._mj.mju_quat2Mat(mat, quat)
            world_fixed = m.cam_bodyid[cid] == 0
            new_pos, new_mat = jitter_pose(pos, mat.reshape(3, 3), jitter, world_fixed)
            q = np.zeros(4)
            self._mj.mju_mat2Quat(q, new_mat.reshape(-1))
            m.cam_pos[cid], m.cam_quat[cid] = new_pos, q
        else:  # tracking cameras keep a world-frame offset and orientation
            new_pos, new_mat = jitter_pose(pos0, mat0.reshape(3, 3), jitter, False)
            m.cam_pos0[cid], m.cam_mat0[cid] = new_pos, new_mat.reshape(-1)

    def reset_cameras(self) -> None:
        m = self.model
        for cid, (pos, quat, pos0, mat0) in self._saved.items():
            m.cam_pos[cid], m.cam_quat[cid], m.cam_pos0[cid], m.cam_mat0[cid] = pos, quat, pos0, mat0
        self._saved.clear()

    def render(self, camera: str) -> np.ndarray:
        if self._saved:  # refresh camera poses after a jitter change (derived quantities only)
            self._mj.mj_camlight(self.model, self.env.data)
        self.renderer.update_scene(self.env.data, camera=self.camera_id(camera))
        return self.renderer.render().copy()

    def close(self) -> None:
        try:
            self.renderer.close()
        except Exception:  # noqa: BLE001  (EGL teardown at interpreter exit can fail harmlessly)
            pass
