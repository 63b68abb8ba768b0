"""Fast 64x64 grayscale frames (ITU-R 601 luma), ``render() -> (64, 64) uint8``:
:class:`MujocoFrameRenderer` (``mujoco.Renderer`` tuned for tiny frames: no shadows,
reflections, skybox or multisampling, coarse tessellation, the floor as one textured
quad) and :class:`MountainCarFrameRenderer` (NumPy, directly at 64x64).
"""

from __future__ import annotations

import math

import numpy as np

from ifo_kit import _gl  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from ifo_kit.domains import CameraSpec

FRAME_SIZE = 64
_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def rgb_to_gray(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> (H, W) uint8 luma."""
    return np.rint(rgb @ _LUMA).astype(np.uint8)


class MujocoFrameRenderer:
    """Renders ``env.unwrapped`` (a gymnasium MujocoEnv) to a (64, 64) uint8 frame,
    changing the model's visual settings in place (physics is untouched)."""

    def __init__(self, mujoco_env, camera: CameraSpec, size: int = FRAME_SIZE):
        import mujoco

        self._mujoco = mujoco
        self.model = mujoco_env.model
        self.data = mujoco_env.data
        self.size = size
        model = self.model
        model.vis.global_.offwidth = size
        model.vis.global_.offheight = size
        model.vis.quality.offsamples = 0
        model.vis.quality.numslices = 8
        model.vis.quality.numstacks = 4
        for geom in range(model.ngeom):
            if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_PLANE:
                # the plane's render grid spacing (visual only): one cell per plane
                model.geom_size[geom][2] = max(model.geom_size[geom][:2].max(), 1.0)
        if camera.robot_rgb is not None:
            recolor_robot(model, camera.robot_rgb)
        try:
            self._renderer = mujoco.Renderer(model, size, size)
        except Exception as exc:  # GL context creation failed
            raise _gl.ensure_backend_works(exc) from exc
        flags = self._renderer.scene.flags
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                     mujoco.mjtRndFlag.mjRND_SKYBOX):
            flags[flag] = 0
        self.camera = mujoco.MjvCamera()
        if camera.track_body is None:
            self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
            self.camera.lookat[:] = camera.lookat
        else:
            self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            self.camera.trackbodyid = camera.track_body
        self.camera.distance = camera.distance
        self.camera.elevation = camera.elevation
        self.camera.azimuth = camera.azimuth
        self._rgb = np.empty((size, size, 3), dtype=np.uint8)

    def render(self) -> np.ndarray:
        """The current state as a (size, size) uint8 grayscale frame."""
        self._renderer.update_scene(self.data, self.camera)
        self._renderer.render(out=self._rgb)
        return rgb_to_gray(self._rgb)

    def close(self) -> None:
        self._renderer.close()


def recolor_robot(model, rgb) -> None:
    """Give every geom but the floor plane(s) colour ``rgb`` (in place, visual only),
    their materials too (the floor's material is left alone)."""
    import mujoco

    rgb = np.asarray(rgb, dtype=np.float32)
    if rgb.shape != (3,) or not np.all((rgb >= 0) & (rgb <= 1)):
        raise ValueError(f"robot_rgb must be 3 numbers in [0, 1], got {rgb.tolist()}")
    plane = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    floor_materials = set(model.geom_matid[plane].tolist())
    for geom in np.flatnonzero(~plane):
        model.geom_rgba[geom, :3] = rgb
        material = int(model.geom_matid[geom])
        if material >= 0 and material not in floor_materials:
            model.mat_rgba[material, :3] = rgb


class MountainCarFrameRenderer:
    """MountainCar(Continuous) drawn at 64x64 with NumPy: white sky, black track, a black
    car tilted with the slope, a gray flag at the goal. The static part is drawn once."""

    def __init__(self, env, size: int = FRAME_SIZE):
        self.env = env.unwrapped
        self.size = size
        self.min_x, self.max_x = self.env.min_position, self.env.max_position
        self.scale = size / (self.max_x - self.min_x)  # pixels per world unit
        cols = np.arange(size) + 0.5
        self._px, self._py = np.meshgrid(cols, cols)  # pixel centres, y down
        background = np.full((size, size), 255, dtype=np.uint8)
        xs = self.min_x + cols / self.scale
        track_rows = self._row(self._height(xs))
        for col, row in enumerate(track_rows):  # 2-pixel thick track
            background[max(int(row), 0):min(int(row) + 2, size), col] = 0
        goal = getattr(self.env, "goal_position", 0.45)
        flag_col = int((goal - self.min_x) * self.scale)
        flag_row = int(self._row(self._height(goal)))
        background[max(flag_row - 8, 0):flag_row, flag_col] = 128
        background[max(flag_row - 8, 0):max(flag_row - 5, 0), flag_col:flag_col + 4] = 128
        self._background = background

    @staticmethod
    def _height(x):
        return np.sin(3 * x) * 0.45 + 0.55

    def _row(self, height):
        # 64x64 world window: heights 0..1.1 mapped onto rows, y grows downwards.
        return self.size - 4 - height * self.scale

    def render(self) -> np.ndarray:
        pos = float(self.env.state[0])
        angle = math.atan(1.35 * math.cos(3 * pos))  # slope dh/dx = 1.35 cos(3x)
        cx = (pos - self.min_x) * self.scale
        cy = self._row(self._height(pos)) - 2.5  # the car sits on the track
        dx, dy = self._px - cx, self._py - cy
        cos, sin = math.cos(angle), math.sin(angle)
        along = dx * cos - dy * sin
        across = dx * sin + dy * cos
        car = (np.abs(along) <= 3.5) & (np.abs(across) <= 1.8)
        frame = self._background.copy()
        frame[car] = 0
        return frame

    def close(self) -> None:
        pass


def make_frame_renderer(env, camera: CameraSpec, size: int = FRAME_SIZE):
    """The right renderer for ``env``: MountainCar's own, else MuJoCo's."""
    base = env.unwrapped
    if hasattr(base, "model") and hasattr(base, "data"):
        return MujocoFrameRenderer(base, camera, size)
    if base.__class__.__name__.startswith(("Continuous_MountainCar", "MountainCar")):
        return MountainCarFrameRenderer(env, size)
    raise ValueError(
        f"no 64x64 renderer for {base.__class__.__name__}: the kit renders MuJoCo envs "
        "and MountainCar(Continuous)")
