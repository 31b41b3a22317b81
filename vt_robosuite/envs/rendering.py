"""Fast camera for small observation images.

robosuite's default offscreen pipeline renders an 84x84 camera at ~15-19 frames/s on a CPU (Mesa llvmpipe): a 4096^2
shadow map, 4x MSAA, a 640x480 offscreen buffer and the Panda's 350k-vertex visual meshes. ``FastCamera`` renders the
same scene through its own ``mujoco.Renderer`` sized to the camera, with no shadow map, no MSAA, no reflections and no
skybox, and draws the robot with its (low-poly) collision meshes coloured like the visual ones
(``show_light_robot``), so the picture stays a faithful view of the scene at ~10x the speed. Static scenery the task
camera cannot see is moved out of the observation's geom groups once (``cull_offview_scenery``).
"""

from __future__ import annotations

import atexit
import weakref

import mujoco
import numpy as np

_LIVE: "weakref.WeakSet[FastCamera]" = weakref.WeakSet()
_EXIT_HOOK = []


def _close_all() -> None:
    # Free GL contexts while EGL is still loaded; left to garbage collection at interpreter exit they raise.
    for cam in list(_LIVE):
        try:
            cam.close()
        except Exception:  # noqa: BLE001 - best effort at exit
            pass


# Geom groups:
#   0: collision geoms of the scene (not drawn), 1: visual geoms of the scene, occluders, markers,
#   2: robot collision geoms, recoloured: the light robot drawn in observations,
#   3: robot visual meshes (heavy; drawn only in `render()` frames for videos),
#   4: static scenery outside the task camera's view (drawn only in `render()` frames).
ROBOT_PROXY_GROUP = 2
ROBOT_VISUAL_GROUP = 3
OFFVIEW_GROUP = 4
HIDDEN_GROUP = 5  # never drawn
OBS_GROUPS = (1, ROBOT_PROXY_GROUP)
VIDEO_GROUPS = (1, ROBOT_VISUAL_GROUP, OFFVIEW_GROUP)
# Colours for the robot's collision meshes when they stand in for the visual meshes in observations.
_PANDA_WHITE = np.array([0.92, 0.92, 0.92, 1.0])
_PANDA_DARK = np.array([0.25, 0.25, 0.27, 1.0])


def lookat_quat(pos, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """MuJoCo camera quaternion (w, x, y, z) looking from ``pos`` at ``target`` (camera -z forward, +y up)."""
    pos, target, up = (np.asarray(v, dtype=float) for v in (pos, target, up))
    fwd = target - pos
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, fwd)
    mat = np.stack([right, cam_up, -fwd], axis=1)  # columns: camera x, y, z in world
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, mat.reshape(-1))
    return quat


def show_light_robot(model, robot_geoms) -> np.ndarray:
    """Move the robot's heavy visual meshes to ROBOT_VISUAL_GROUP and show its collision meshes, coloured like a
    Panda, in ROBOT_PROXY_GROUP instead; anything else left in that group (robosuite's eef-target markers) is never
    drawn. Returns the proxy geoms (moving: ``FastCamera`` culls them per frame)."""
    m = model
    robot = set(np.asarray(robot_geoms).tolist())
    for g in robot:
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
            m.geom_group[g] = ROBOT_VISUAL_GROUP
            continue
        m.geom_group[g] = ROBOT_PROXY_GROUP
        dark = "finger" in name or "pad" in name or "mount0_" in name or "link7" in name  # dark on a real Panda
        m.geom_rgba[g] = _PANDA_DARK if dark else _PANDA_WHITE
    for g in range(m.ngeom):
        if m.geom_group[g] == ROBOT_PROXY_GROUP and g not in robot:
            m.geom_group[g] = HIDDEN_GROUP
    return np.array([g for g in range(m.ngeom) if m.geom_group[g] == ROBOT_PROXY_GROUP], dtype=np.int64)


def cull_offview_scenery(model, data, camera: str, keep, table_top_z: float) -> None:
    """Static visual geoms (group 1, welded to the world) whose bounding sphere lies outside ``camera``'s frustum
    go to OFFVIEW_GROUP: they could not appear in observations but each still costs a draw call on a software
    renderer. ``keep``: geoms to leave where they are (occluders, which move); the table's legs count as unseen
    from a camera above the table top."""
    m, d = model, data
    mujoco.mj_kinematics(m, d)
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    p, R = d.cam_xpos[cam], d.cam_xmat[cam].reshape(3, 3)
    t = np.tan(np.deg2rad(m.cam_fovy[cam]) / 2)
    norm = np.sqrt(1 + t * t)
    keep = set(np.asarray(keep).tolist())
    for g in range(m.ngeom):
        if m.geom_group[g] != 1 or g in keep or m.body_weldid[m.geom_bodyid[g]] != 0:
            continue
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith("table_leg") and p[2] > table_top_z:
            m.geom_group[g] = OFFVIEW_GROUP  # under the table top, seen from above
            continue
        v = R.T @ (d.geom_xpos[g] - p)
        r = m.geom_rbound[g]
        depth = -v[2]
        if depth < -r or any((s * v[k] - t * depth) / norm > r for k in (0, 1) for s in (1, -1)):
            m.geom_group[g] = OFFVIEW_GROUP


def _scene_option(groups) -> mujoco.MjvOption:
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    for g in groups:
        opt.geomgroup[g] = 1
    opt.sitegroup[:] = 0  # no sites (robosuite's grip-site markers etc.)
    return opt


class FastCamera:
    """Renders one named camera of a live ``MjModel``/``MjData`` into a uint8 (H, W, 3) array.

    Args:
        model, data: the raw MuJoCo structs (``sim.model._model``, ``sim.data._data``).
        camera: camera name.
        height, width: image size; the offscreen buffer is sized to exactly this.
        groups: geom groups to draw.
        msaa: multisampling (0 for observations; videos may use 4).
        shadows: draw shadows (off for observations).
    """

    def __init__(
        self, model, data, camera: str, height: int, width: int, groups=OBS_GROUPS, msaa: int = 0, shadows=False,
        cull=None,
    ):
        self.model, self.data = model, data
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.camera_id < 0:
            raise ValueError(f"camera {camera!r} not in the model")
        # The offscreen buffer and the shadow map are allocated from these when the GL context is made.
        vis = model.vis
        old = (vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples, vis.quality.shadowsize)
        vis.global_.offwidth, vis.global_.offheight = int(width), int(height)
        vis.quality.offsamples = int(msaa)
        vis.quality.shadowsize = 2048 if shadows else 0
        try:
            self.renderer = mujoco.Renderer(model, height=int(height), width=int(width))
        finally:
            vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples, vis.quality.shadowsize = old
        self.option = _scene_option(groups)
        flags = self.renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        self._out = np.empty((int(height), int(width), 3), dtype=np.uint8)
        # Geoms (moving ones) to frustum-cull at every frame: those whose bounding sphere is outside the view are
        # left out of the scene (each draw call costs on a software renderer, visible or not).
        self._cull = None if cull is None or len(cull) == 0 else np.asarray(cull, dtype=np.int64)
        t = np.tan(np.deg2rad(model.cam_fovy[self.camera_id]) / 2)
        self._tan, self._norm = t, np.sqrt(1 + t * t)
        _LIVE.add(self)
        if not _EXIT_HOOK:
            # Registered after MuJoCo's EGL module registered its own exit hook (which terminates the display), so
            # that ours runs first (atexit is last-in first-out).
            atexit.register(_close_all)
            _EXIT_HOOK.append(True)

    def _outside(self, ids) -> np.ndarray:
        d, m = self.data, self.model
        v = (d.geom_xpos[ids] - d.cam_xpos[self.camera_id]) @ d.cam_xmat[self.camera_id].reshape(3, 3)
        r = m.geom_rbound[ids] * self._norm
        depth = -v[:, 2]
        lim = self._tan * depth + r
        return (depth < -m.geom_rbound[ids]) | (np.abs(v[:, 0]) > lim) | (np.abs(v[:, 1]) > lim)

    def render(self) -> np.ndarray:
        r = self.renderer
        if self._cull is None:
            r.update_scene(self.data, camera=self.camera_id, scene_option=self.option)
        else:
            groups = self.model.geom_group
            hidden = self._cull[self._outside(self._cull)]
            saved = groups[hidden].copy()
            groups[hidden] = HIDDEN_GROUP
            try:
                r.update_scene(self.data, camera=self.camera_id, scene_option=self.option)
            finally:
                groups[hidden] = saved
        return r.render(out=self._out).copy()

    def close(self) -> None:
        if self.renderer is not None:
            renderer, self.renderer = self.renderer, None
            renderer.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - GL may already be gone
            pass


class TaskCameras:
    """A task's cameras, each made on first use: the observation camera (``pixels``: the light robot, no shadows,
    moving robot geoms culled outside the view) and the video camera (``render()``: full visual meshes, shadows,
    4x MSAA), plus one-off renders of the observation camera at another size."""

    def __init__(self, model, data, observation_camera: str, video_camera: str, *, camera_size: int,
                 render_size: int, cull):
        self._model, self._data, self._cull = model, data, cull
        self._names = (observation_camera, video_camera)
        self._sizes = (int(camera_size), int(render_size))
        self._observation = self._video = None

    def observation(self) -> np.ndarray:
        if self._observation is None:
            n = self._sizes[0]
            self._observation = FastCamera(self._model, self._data, self._names[0], n, n, OBS_GROUPS, cull=self._cull)
        return self._observation.render()

    def video_frame(self, size: int | None = None) -> np.ndarray:
        """A frame of the video camera (its size is fixed by the first call: ``size`` or the render size)."""
        if self._video is None:
            n = int(size or self._sizes[1])
            self._video = FastCamera(self._model, self._data, self._names[1], n, n, VIDEO_GROUPS, msaa=4, shadows=True)
        return self._video.render()

    def observation_at(self, size: int) -> np.ndarray:
        """The observation camera's view (same geom groups as ``pixels``) at another resolution."""
        camera = FastCamera(self._model, self._data, self._names[0], size, size, OBS_GROUPS)
        try:
            return camera.render()
        finally:
            camera.close()

    def close(self) -> None:
        for camera in (self._observation, self._video):
            if camera is not None:
                camera.close()
        self._observation = self._video = None
