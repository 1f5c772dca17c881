"""The true contact force on the robot, which the physics engine knows and the cue estimates."""

from __future__ import annotations

import mujoco
import numpy as np

from acef.robots.model import GRIPPER_PREFIX
from acef.robots.scene import ROBOT_PREFIX
from acef.robots.spec import HandSpec


def robot_geom_mask(model: mujoco.MjModel, prefix: str = ROBOT_PREFIX) -> np.ndarray:
    """True for the geoms of the robot (arm and gripper): the scene attaches them under prefix."""
    robot_bodies = {b for b in range(model.nbody) if model.body(b).name.startswith(prefix)}
    return np.array([int(model.geom_bodyid[g]) in robot_bodies for g in range(model.ngeom)])


class Contacts:
    """One step's contacts: geom pairs, and forces on demand (world frame, N).

    MuJoCo's contact frame has its x axis along the normal from geom1 to geom2, and a positive
    normal force pushes the two apart, so the frame's force is the one acting on geom2.
    Forces are extracted only for the contacts asked about: most checks need pairs only.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.data = model, data
        n = data.ncon
        self.geom1 = data.contact.geom1[:n].copy()
        self.geom2 = data.contact.geom2[:n].copy()

    @classmethod
    def read(cls, model: mujoco.MjModel, data: mujoco.MjData) -> Contacts:
        return cls(model, data)

    def between(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Indices of contacts between geom set `a` and geom set `b` (boolean masks by geom)."""
        return np.flatnonzero((a[self.geom1] & b[self.geom2]) | (b[self.geom1] & a[self.geom2]))

    def force_on_2(self, i: int) -> np.ndarray:
        """World force of contact `i` on its geom2."""
        local = np.zeros(6)
        mujoco.mj_contactForce(self.model, self.data, i, local)
        return self.data.contact.frame[i].reshape(3, 3).T @ local[:3]

    def force_on(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Total world force that geoms `b` exert on geoms `a` (N)."""
        total = np.zeros(3)
        for i in self.between(a, b):
            sign = 1.0 if a[self.geom2[i]] else -1.0
            total += sign * self.force_on_2(int(i))
        return total

    def points(self, idx: np.ndarray) -> np.ndarray:
        return self.data.contact.pos[idx].copy()

    def touching(self, a: np.ndarray, b: np.ndarray) -> bool:
        return bool(self.between(a, b).size)


class ContactForce:
    """Sum of the world-frame forces that everything else exerts on the robot's geoms."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.robot = robot_geom_mask(model)

    def on_robot(self, data: mujoco.MjData) -> np.ndarray:
        return Contacts.read(self.model, data).force_on(self.robot, ~self.robot)


class FingerForces:
    """Per finger of a dexterous hand, the magnitude of what the world pushes on it (N): the
    contact forces on the finger's links (from its first joint outwards) from non-robot geoms."""

    def __init__(self, model: mujoco.MjModel, hand: HandSpec, prefix: str = ROBOT_PREFIX):
        self.model = model
        self.fingers = [f for f in hand.fingers]
        self.robot = robot_geom_mask(model, prefix)
        self.masks = []
        for finger in self.fingers:
            root = int(model.jnt_bodyid[model.joint(
                prefix + GRIPPER_PREFIX + hand.fingers[finger].joints[0]).id])
            bodies = [b for b in range(model.nbody) if self._below(b, root)]
            self.masks.append(np.isin(model.geom_bodyid, bodies))

    def _below(self, body: int, root: int) -> bool:
        while body > 0:
            if body == root:
                return True
            body = int(self.model.body_parentid[body])
        return False

    def read(self, data: mujoco.MjData) -> np.ndarray:
        contacts = Contacts.read(self.model, data)
        return np.array([float(np.linalg.norm(contacts.force_on(mask, ~self.robot)))
                         for mask in self.masks])
