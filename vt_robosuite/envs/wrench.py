"""The wrist force/torque readout: the Panda's wrist sensors as the external wrench on the hand.

robosuite's Panda carries a force and a torque sensor (``gripper0_right_force_ee`` / ``gripper0_right_torque_ee``) at
the site ``gripper0_right_ft_frame``. MuJoCo's sensors give the wrench the arm (parent) exerts on the hand (child), in
the site frame. The static balance of the hand (parent wrench + weight + external wrench = 0) turns that into what
the tasks observe:

* the wrench the environment exerts on the hand (fingers included), at the sensor site, in **world axes** (x forward,
  y left, z up), with the static weight of the hand and fingers removed: at rest it reads ~0; in free motion only
  inertial terms show; pressing down onto a surface gives Fz > 0. A held object's weight shows up, as on a real
  gravity-compensated sensor.
* Gaussian noise (``force_noise_std`` N, ``torque_noise_std`` N m) is added to every sample by the env, drawn from
  its seeded episode generator.

Within a control step the env calls ``record(j)`` at K physics steps (``registration.WRENCH_SAMPLES``); ``history``
converts the K samples at once.
"""

from __future__ import annotations

import numpy as np


class WristSensor:
    """K raw samples of the wrist sensors (readings, site frame, lever arm of the hand's weight) and their
    conversion to the external wrench (K, 6) in world axes."""

    def __init__(self, sim, samples: int):
        m = sim.model
        self.model, self.data = m._model, sim.data._data
        self.force_adr = int(m.sensor_adr[m.sensor_name2id("gripper0_right_force_ee")])
        self.torque_adr = int(m.sensor_adr[m.sensor_name2id("gripper0_right_torque_ee")])
        self.site = m.site_name2id("gripper0_right_ft_frame")
        self.body = int(m.site_bodyid[self.site])
        self.samples = samples
        self._ft, self._rot, self._arm = np.zeros((samples, 6)), np.zeros((samples, 9)), np.zeros((samples, 3))
        self._gravity = np.array(self.model.opt.gravity)

    @property
    def _weight(self) -> np.ndarray:
        """The weight of the hand's subtree (read live: a task may change a held object's mass per episode)."""
        return self.model.body_subtreemass[self.body] * self._gravity

    def record(self, j: int) -> None:
        """Keep the current sensor readings, site frame and hand COM as sample ``j`` (of the state before the
        physics step that follows)."""
        d, fa, ta = self.data, self.force_adr, self.torque_adr
        self._ft[j, :3] = d.sensordata[fa : fa + 3]
        self._ft[j, 3:] = d.sensordata[ta : ta + 3]
        self._rot[j] = d.site_xmat[self.site]
        self._arm[j] = d.subtree_com[self.body] - d.site_xpos[self.site]

    def hold(self) -> None:
        """Every sample = the current reading (the history of a reset observation: the static reading, repeated)."""
        for j in range(self.samples):
            self.record(j)

    def history(self, rng: np.random.Generator, force_noise_std: float = 0.0,
                torque_noise_std: float = 0.0) -> np.ndarray:
        """The K samples as the external wrench on the hand (K, 6) float32, world axes, hand weight removed, plus
        Gaussian noise when a std is > 0."""
        R = self._rot.reshape(-1, 3, 3)
        f = np.einsum("nij,nj->ni", R, self._ft[:, :3])
        t = np.einsum("nij,nj->ni", R, self._ft[:, 3:])
        weight = self._weight
        out = np.empty((self.samples, 6), dtype=np.float64)
        out[:, :3] = -f - weight
        out[:, 3:] = -t - np.cross(self._arm, weight)
        if force_noise_std > 0 or torque_noise_std > 0:
            noise = rng.standard_normal(out.shape)
            out[:, :3] += noise[:, :3] * force_noise_std
            out[:, 3:] += noise[:, 3:] * torque_noise_std
        return out.astype(np.float32)

    def read(self) -> np.ndarray:
        """The current external wrench (6,) from the live sensors, without noise."""
        d = self.data
        R = d.site_xmat[self.site].reshape(3, 3)
        arm = d.subtree_com[self.body] - d.site_xpos[self.site]
        weight = self._weight
        out = np.empty(6)
        out[:3] = -(R @ d.sensordata[self.force_adr : self.force_adr + 3]) - weight
        out[3:] = -(R @ d.sensordata[self.torque_adr : self.torque_adr + 3]) - np.cross(arm, weight)
        return out
