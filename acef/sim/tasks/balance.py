"""A two-pan balance scale: a beam on a hinge, one pan at each end, and a count of its uses.

A use is one weighing: blocks resting untouched on both pans, for a pair not weighed just
before (taking a block off and putting another on starts a new weighing; a block lying alone
on a pan weighs nothing against anything). `placements` counts blocks put down on a pan.

The pans hang below the pivot (arms run down from a hub on a post), so every load lowers the
centre of mass: the beam settles at a tilt that grows with the mass difference instead of
falling over, up to the hinge's limit. Pans are rigid with the beam; at the ±0.06 rad limit a
block with friction 1 stays put. The tilt is a `jointpos` sensor, as a digital read-out.
Positive tilt: the far (+x) pan is lower, i.e. heavier.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from acef.sim.tasks.base import Contacts, SceneIndex

PAN_HALF_THICKNESS = 0.008
VISUAL = {"contype": 0, "conaffinity": 0, "group": 1}


@dataclass
class _Resting:
    """Debounced "block lies on a pan": it counts once the robot has let go of it."""

    on: bool = False
    since: float = 0.0


class BalanceScale:
    """Geometry (m, kg) of the scale; `centre` is its post on the table (world x, y)."""

    def __init__(
        self,
        centre: tuple[float, float] = (-0.05, 0.25),
        arm: float = 0.13,
        pivot_height: float = 0.10,
        pan_drop: float = 0.065,
        pan_radius: float = 0.05,
        pan_mass: float = 0.1,
        counterweight: float = 0.2,
        max_tilt: float = 0.06,
        dwell: float = 0.1,
        prefix: str = "scale",
    ):
        self.centre = centre
        self.arm = arm
        self.pivot_height = pivot_height
        self.pan_drop = pan_drop
        self.pan_radius = pan_radius
        self.pan_mass = pan_mass
        self.counterweight = counterweight
        self.max_tilt = max_tilt
        self.dwell = dwell
        self.prefix = prefix
        self.uses = 0
        self.placements = 0
        self._pair: tuple[frozenset[str], frozenset[str]] | None = None
        self._pans = np.zeros(0, dtype=bool)
        self._pan_masks: tuple[np.ndarray, np.ndarray] = (self._pans, self._pans)
        self._hinge = (0, 0)
        self._state: dict[str, _Resting] = {}
        self._blocks: dict[str, np.ndarray] = {}

    pan_half_thickness = PAN_HALF_THICKNESS  # public: a person sees how thick a pan is

    @property
    def pan_names(self) -> tuple[str, str]:
        return f"{self.prefix}_pan_near", f"{self.prefix}_pan_far"

    def keep_out(self, margin: float = 0.05) -> tuple[float, float, float]:
        """(x, y, r) disc that objects placed on the table must avoid."""
        return (*self.centre, self.arm + self.pan_radius + margin)

    def pan_centre(self, model: mujoco.MjModel, data: mujoco.MjData, pan: int) -> np.ndarray:
        """World position of a (square) pan's top centre (0 near, 1 far)."""
        geom = model.geom(self.pan_names[pan]).id
        return data.geom_xpos[geom] + data.geom_xmat[geom].reshape(3, 3)[:, 2] * PAN_HALF_THICKNESS

    def build(self, scene: mujoco.MjSpec, table_top: float) -> None:
        cx, cy = self.centre
        h = self.pivot_height
        scene.worldbody.add_geom(
            name=f"{self.prefix}_post", type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.012, 0.012, (h - 0.012) / 2], pos=[cx, cy, table_top + (h - 0.012) / 2],
            rgba=[0.3, 0.3, 0.35, 1],
        )
        beam = scene.worldbody.add_body(name=f"{self.prefix}_beam", pos=[cx, cy, table_top + h])
        beam.add_joint(
            name=f"{self.prefix}_hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0],
            range=[-self.max_tilt, self.max_tilt], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=0.3, armature=0.002,
        )
        beam.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.015, 0, 0], mass=0.02,
                      rgba=[0.6, 0.6, 0.65, 1], **VISUAL)
        beam.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.02, 0, 0], pos=[0, 0, -0.05],
                      mass=self.counterweight, rgba=[0.3, 0.3, 0.35, 1], **VISUAL)
        for side, name in zip((-1, 1), self.pan_names, strict=True):
            x = side * self.arm
            beam.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.005, 0, 0], mass=0.01,
                          fromto=[0, 0, 0, x - side * self.pan_radius, 0, -self.pan_drop],
                          rgba=[0.6, 0.6, 0.65, 1], **VISUAL)
            beam.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
                          size=[self.pan_radius, self.pan_radius, PAN_HALF_THICKNESS],
                          pos=[x, 0, -self.pan_drop],
                          mass=self.pan_mass, rgba=[0.75, 0.75, 0.8, 1])
        scene.add_sensor(name=f"{self.prefix}_tilt", type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                         objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=f"{self.prefix}_hinge")

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, blocks: list[str]) -> None:
        """Level the beam, zero the count and follow `blocks` for placements."""
        joint = model.joint(f"{self.prefix}_hinge")
        self._hinge = (int(joint.qposadr[0]), int(joint.dofadr[0]))
        data.qpos[self._hinge[0]] = 0.0
        data.qvel[self._hinge[1]] = 0.0
        geoms = np.arange(model.ngeom)
        near, far = (geoms == model.geom(n).id for n in self.pan_names)
        self._pan_masks = (near, far)
        self._pans = near | far
        self._state = {name: _Resting() for name in blocks}
        self._blocks = {n: model.geom_bodyid == model.body(n).id for n in blocks}
        self.uses = 0
        self.placements = 0
        self._pair = None

    def pans(self) -> np.ndarray:
        """Boolean geom mask of both pans."""
        return self._pans

    def tilt(self, data: mujoco.MjData) -> float:
        return float(data.qpos[self._hinge[0]])

    def update(self, data: mujoco.MjData, contacts: Contacts, index: SceneIndex) -> None:
        """Follow which blocks rest on the pans (untouched for `dwell` s to count as put down;
        a block stays "on" while it touches a pan, so re-grasping it there is no new placement)
        and count a weighing for each new pair of loads on both pans."""
        now = float(data.time)
        for name, state in self._state.items():
            block = self._blocks[name]
            on_pan = contacts.touching(block, self._pans)
            wanted = on_pan if state.on else on_pan and not contacts.touching(block, index.robot)
            if wanted == state.on:
                state.since = now
            elif now - state.since >= self.dwell:
                state.on = wanted
                self.placements += int(wanted)
        loads = tuple(
            frozenset(n for n, s in self._state.items()
                      if s.on and contacts.touching(self._blocks[n], pan))
            for pan in self._pan_masks
        )
        if not all(loads):
            self._pair = None  # a pan emptied: the next loading is a new weighing
            return
        held = any(contacts.touching(self._blocks[n], index.robot) for load in loads for n in load)
        if not held and loads != self._pair:
            self._pair = (loads[0], loads[1])
            self.uses += 1
