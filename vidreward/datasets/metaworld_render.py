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
        env = gym.make("Meta-World/MT1", **kwargs)
    except (ValueError, KeyError) as err:
        raise ValueError(f"unknown Meta-World task {task!r}: {err}") from None
    if max_episode_steps is not None:  # the task's own limits (500 steps) would cut slow demonstrations short
        env.unwrapped.max_path_length = max_episode_steps
        inner = env
        while hasattr(inner, "env"):
            if isinstance(inner, gym.wrappers.TimeLimit):
                inner._max_episode_steps = max_episode_steps
            inner = inner.env
    return env


def expert_policy(task: str):
    """Meta-World's own scripted expert for ``task``."""
    import warnings

    from metaworld.policies import ENV_POLICY_MAP

    # The experts' proportional controllers ask for more than the action bound on most steps and warn each time (the
    # env clips it, as the warning says): hundreds of identical lines per episode that hide the progress bar.
    warnings.filterwarnings("ignore", message=r"Constant\(s\) may be too high", module="metaworld.policies.policy")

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


# Random views: a free camera on a sphere around the workspace. The azimuth band around the named ``corner2``
# camera (about 148 deg) is left out, so that camera stays an unseen viewpoint for evaluation.
VIEW_LOOKAT = (0.0, 0.6, 0.05)  # workspace centre (m), between the robot base and the far table edge
VIEW_RANGES = {
    "azimuth": (0.0, 360.0),  # deg, MuJoCo free-camera convention (0 looks along +x)
    "azimuth_excluded": (123.0, 173.0),  # deg: corner2's azimuth +-25
    "elevation": (-60.0, -15.0),  # deg below the horizon
    "distance": (1.2, 2.0),  # m from the look-at point
    "lookat_shift": 0.1,  # m, uniform per axis around VIEW_LOOKAT
    "fovy": (30.0, 75.0),  # deg, vertical field of view with random_fov (else MuJoCo's global 45 deg): zoomed to
    # wide third-person cameras (a phone's main camera is about 50-65 deg vertically on a square crop)
}


# Hand-carried views: a free camera that follows the end effector, like a head- or wrist-mounted camera
# (egocentric video, robot wrist cameras): close to the hand, behind it and looking over it into the
# workspace. ``lookat`` is an offset from the hand's position; the camera keeps its world orientation.
HAND_VIEW_RANGES = {
    "azimuth": (20.0, 160.0),  # deg around +y (90: looking away from the robot base over the hand)
    "elevation": (-50.0, -20.0),  # deg below the horizon (steeper views from behind look into the arm)
    "distance": (0.2, 0.45),  # m from the look-at point
    "lookat_offset": ((-0.05, 0.05), (0.0, 0.12), (-0.08, 0.0)),  # m per axis from the hand (ahead and below it)
    "fovy": (60.0, 110.0),  # deg with random_fov: wide lenses, as head-mounted (Ego4D's GoPros) and wrist cameras
}


@dataclass(frozen=True)
class View:
    """A free camera looking at ``lookat`` from ``distance`` m, at ``azimuth`` / ``elevation`` degrees;
    with ``track="hand"`` ``lookat`` is an offset from the end effector, so the camera moves with the hand."""

    azimuth: float
    elevation: float
    distance: float
    lookat: tuple[float, float, float] = VIEW_LOOKAT
    track: str = "world"
    fovy: float | None = None  # vertical field of view (deg); None: the model's global free-camera one (45)
    name: str | None = None  # the clips' ``camera`` label (None: "random", or "hand" when tracking the hand)

    def __post_init__(self) -> None:
        if self.track not in ("world", "hand"):
            raise ValueError(f"View track must be 'world' or 'hand', got {self.track!r}")
        if self.fovy is not None and not 1.0 <= self.fovy <= 170.0:
            raise ValueError(f"View fovy must be in [1, 170] degrees, got {self.fovy}")

    @staticmethod
    def sample(rng: np.random.Generator, random_fov: bool = False) -> View:
        """A viewpoint drawn uniformly from ``VIEW_RANGES`` (the excluded azimuth band removed); with
        ``random_fov`` its field of view too (drawn last, so the pose is the same with or without it)."""
        r = VIEW_RANGES
        lo, hi = r["azimuth_excluded"]
        width = (r["azimuth"][1] - r["azimuth"][0]) - (hi - lo)
        az = r["azimuth"][0] + rng.uniform(0, width)
        az = az + (hi - lo) if az >= lo else az
        el, dist = rng.uniform(*r["elevation"]), rng.uniform(*r["distance"])
        look = np.asarray(VIEW_LOOKAT) + rng.uniform(-1, 1, 3) * r["lookat_shift"]
        fovy = float(rng.uniform(*r["fovy"])) if random_fov else None
        return View(float(az % 360.0), float(el), float(dist), tuple(float(v) for v in look), fovy=fovy)

    @staticmethod
    def sample_hand(rng: np.random.Generator, random_fov: bool = False) -> View:
        """A hand-carried viewpoint drawn uniformly from ``HAND_VIEW_RANGES`` (``random_fov``: as ``sample``)."""
        r = HAND_VIEW_RANGES
        az, el, dist = rng.uniform(*r["azimuth"]), rng.uniform(*r["elevation"]), rng.uniform(*r["distance"])
        offset = tuple(float(rng.uniform(lo, hi)) for lo, hi in r["lookat_offset"])
        fovy = float(rng.uniform(*r["fovy"])) if random_fov else None
        return View(float(az), float(el), float(dist), offset, track="hand", fovy=fovy)


# Appearance randomisation: texture tints (floor, table, walls) and light intensity / direction.
APPEARANCE_RANGES = {"tint": (0.55, 1.0), "light_scale": (0.5, 1.6), "light_yaw": (-60.0, 60.0)}
TINTED_MATERIALS = ("basic_floor", "table_wood", "wall_metal")


@dataclass(frozen=True)
class Appearance:
    """Per-channel tints of the floor, table and wall textures and a light intensity and yaw (degrees)."""

    tints: tuple[tuple[float, float, float], ...] = ((1.0, 1.0, 1.0),) * len(TINTED_MATERIALS)
    light_scale: float = 1.0
    light_yaw: float = 0.0

    @staticmethod
    def sample(rng: np.random.Generator) -> Appearance:
        r = APPEARANCE_RANGES
        tints = tuple(tuple(float(v) for v in rng.uniform(*r["tint"], 3)) for _ in TINTED_MATERIALS)
        return Appearance(tints, float(rng.uniform(*r["light_scale"])), float(rng.uniform(*r["light_yaw"])))


# What ``mjv_updateScene`` reads from MjData to draw a frame (the poses MuJoCo's kinematics derive: bodies, geoms,
# sites, cameras, lights, joint axes, tendon paths, flex vertices), plus the state they came from. Note that after
# ``mj_step`` these poses are those of the state *before* the last substep, so re-deriving them from the state
# (``mj_forward``) would draw a slightly different frame: they are copied, not recomputed.
SNAPSHOT_FIELDS = (
    "qpos", "qvel", "act", "ctrl", "mocap_pos", "mocap_quat",
    "xpos", "xquat", "xmat", "xipos", "ximat", "xanchor", "xaxis", "subtree_com",
    "geom_xpos", "geom_xmat", "site_xpos", "site_xmat", "cam_xpos", "cam_xmat", "light_xpos", "light_xdir",
    "ten_wrapadr", "ten_wrapnum", "ten_length", "wrap_obj", "wrap_xpos", "flexvert_xpos",
)  # fmt: skip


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
        self.size = (height, width)
        self._gl = None  # the offscreen GL context, made at the first render (simulating alone needs none)
        self._saved: dict[int, tuple] = {}
        self._free = mujoco.MjvCamera()
        self._free.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._look0 = (self.model.mat_rgba.copy(), self.model.light_diffuse.copy(), self.model.light_dir.copy())

    @property
    def renderer(self):
        if self._gl is None:
            mj = self._mj
            self._gl = mj.Renderer(self.model, *self.size)
            self._gl.scene.flags[mj.mjtRndFlag.mjRND_SHADOW] = 0
            self._gl.scene.flags[mj.mjtRndFlag.mjRND_REFLECTION] = 0
        return self._gl

    def snapshot(self) -> dict[str, np.ndarray]:
        """A copy of what a render reads from the simulation now (``SNAPSHOT_FIELDS`` of MjData): ``restore`` it
        later and ``render`` gives exactly the image it gives now, without simulating again."""
        d = self.env.data
        return {k: getattr(d, k).copy() for k in SNAPSHOT_FIELDS}

    def restore(self, snap: dict[str, np.ndarray]) -> None:
        d = self.env.data
        for k, v in snap.items():
            getattr(d, k)[...] = v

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

    def set_appearance(self, appearance: Appearance) -> None:
        """Tint the textured materials and scale / turn the lights (relative to the scene's own look)."""
        m, mj = self.model, self._mj
        rgba, diffuse, direction = self._look0
        m.mat_rgba[:] = rgba
        for name, tint in zip(TINTED_MATERIALS, appearance.tints):
            mid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_MATERIAL, name)
            if mid >= 0:
                m.mat_rgba[mid, :3] = rgba[mid, :3] * np.asarray(tint)
        m.light_diffuse[:] = np.clip(diffuse * appearance.light_scale, 0.0, 1.0)
        m.light_dir[:] = direction @ _axis_angle(np.array([0.0, 0.0, 1.0]), appearance.light_yaw).T

    def render_view(self, view: View) -> np.ndarray:
        """(H, W, 3) uint8 RGB from a free camera (``View``)."""
        cam = self._free
        lookat = np.asarray(view.lookat)
        if view.track == "hand":
            lookat = lookat + self.env.data.body("hand").xpos
        cam.lookat[:], cam.azimuth, cam.elevation, cam.distance = lookat, view.azimuth, view.elevation, view.distance
        vis, fovy0 = self.model.vis.global_, self.model.vis.global_.fovy
        if view.fovy is not None:
            vis.fovy = view.fovy  # a free camera takes the model's global field of view
        try:
            self.renderer.update_scene(self.env.data, camera=cam)
        finally:
            vis.fovy = fovy0
        return self.renderer.render().copy()

    def render(self, camera: str | View) -> np.ndarray:
        if isinstance(camera, View):
            return self.render_view(camera)
        if self._saved:  # refresh camera poses after a jitter change (derived quantities only)
            self._mj.mj_camlight(self.model, self.env.data)
        self.renderer.update_scene(self.env.data, camera=self.camera_id(camera))
        return self.renderer.render().copy()

    def close(self) -> None:
        if self._gl is None:
            return
        try:
            self._gl.close()
        except Exception:  # noqa: BLE001  (EGL teardown at interpreter exit can fail harmlessly)
            pass
