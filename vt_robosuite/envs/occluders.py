"""Visual-only occluders between the task camera and the workspace.

A fixed pool of box geoms (``contype = conaffinity = 0``: they never collide, they are only drawn) lives in the
world body. Each episode, ``Occluders.randomize`` places the ones the occlusion level asks for between the camera and
the workspace (random distance along the viewing ray, random offset across it, random size, yaw/tilt and colour) and
parks the rest far below the floor.
"""

from __future__ import annotations

import numpy as np

MAX_OCCLUDERS = 4

# The occlusion levels, the one list of them: level -> (how many occluders (inclusive range), apparent half-size as
# a fraction of the distance to the camera)
_LEVELS = {
    "none": ((0, 0), (0.0, 0.0)),
    "low": ((1, 2), (0.05, 0.09)),
    "high": ((3, 4), (0.08, 0.14)),
}
OCCLUSION_LEVELS: tuple[str, ...] = tuple(_LEVELS)
DEFAULT_OCCLUSION = "none"  # the original benchmark has no occluders; "low"/"high" are the harder conditions
_PARK = np.array([0.0, 0.0, -5.0])


def check_occlusion(occlusion: str) -> str:
    if occlusion not in OCCLUSION_LEVELS:
        raise ValueError(f"invalid occlusion {occlusion!r}; valid values: {', '.join(map(repr, OCCLUSION_LEVELS))}")
    return occlusion


def occluder_names(n: int = MAX_OCCLUDERS) -> list[str]:
    return [f"vt_occluder{i}" for i in range(n)]


def add_occluders(worldbody, n: int = MAX_OCCLUDERS) -> None:
    """Append the pool of visual-only box geoms to an arena's worldbody (an ``ElementTree`` element)."""
    import xml.etree.ElementTree as ET

    for name in occluder_names(n):
        ET.SubElement(
            worldbody,
            "geom",
            name=name,
            type="box",
            pos="0 0 -5",
            size="0.01 0.01 0.01",
            rgba="0.5 0.5 0.5 1",
            contype="0",
            conaffinity="0",
            group="1",
            mass="0",
        )


def _quat_from_axis_angle(axis, angle):
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def _quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


class Occluders:
    """Handles of the occluder pool in a live model."""

    def __init__(self, model, n: int = MAX_OCCLUDERS):
        import mujoco

        self.model = model
        self.geom_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, nm) for nm in occluder_names(n)])
        if (self.geom_ids < 0).any():
            raise RuntimeError("occluder geoms missing from the model")
        self.active = 0

    def randomize(self, rng: np.random.Generator, level: str, cam_pos, target) -> None:
        """Place ``level``'s occluders between ``cam_pos`` and ``target`` (world frame), park the others."""
        (lo, hi), (smin, smax) = _LEVELS[check_occlusion(level)]
        m = self.model
        n = int(rng.integers(lo, hi + 1)) if hi > 0 else 0
        cam_pos, target = np.asarray(cam_pos, float), np.asarray(target, float)
        ray = target - cam_pos
        dist = np.linalg.norm(ray)
        ray /= dist
        # Two directions across the viewing ray.
        side = np.cross(ray, [0.0, 0.0, 1.0])
        side /= np.linalg.norm(side)
        up = np.cross(side, ray)
        for k, gid in enumerate(self.geom_ids):
            if k >= n:
                m.geom_pos[gid] = _PARK
                m.geom_size[gid] = 0.01
                m.geom_rbound[gid] = 0.02
                continue
            t = rng.uniform(0.35, 0.7) * dist  # distance from the camera along the ray
            half = rng.uniform(smin, smax) * t  # apparent size ~ half / t
            offset = rng.uniform(-1.0, 1.0, size=2) * 0.16 * t  # across the ray: stays within the view
            pos = cam_pos + ray * t + side * offset[0] + up * offset[1]
            aspect = rng.uniform(0.4, 2.5)
            size = np.array([half * np.sqrt(aspect), half / np.sqrt(aspect), 0.004])
            # Face the camera (box z along the ray), then a random roll about the ray.
            z = np.array([0.0, 0.0, 1.0])
            axis = np.cross(z, -ray)
            ang = np.arccos(np.clip(np.dot(z, -ray), -1.0, 1.0))
            q = _quat_from_axis_angle(axis, ang) if np.linalg.norm(axis) > 1e-9 else np.array([1.0, 0, 0, 0])
            q = _quat_mul(q, _quat_from_axis_angle([0, 0, 1], rng.uniform(0, np.pi)))
            m.geom_pos[gid] = pos
            m.geom_quat[gid] = q
            m.geom_size[gid] = size
            m.geom_rbound[gid] = float(np.linalg.norm(size))
            m.geom_rgba[gid] = np.concatenate([rng.uniform(0.05, 0.95, size=3), [1.0]])
        self.active = n
