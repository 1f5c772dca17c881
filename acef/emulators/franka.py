"""A stand-in for panda-py's `Panda` on acef's MuJoCo Panda, enforcing the library's semantics.

Franka's FCI (TCP 1337 with version-checked packed structs, then UDP at 1 kHz) is not
emulated: this stands in at the API level for the part of panda-py acef uses — `Panda`
(`start_controller`, `stop_controller`, `get_state`, `get_model`, `raise_error`, `recover`)
and `controllers.JointPosition` (`set_control`, `set_stiffness`, `set_damping`,
`set_filter`) — with what they do on a robot:

- asynchronous control: `start_controller` returns at once, the controller runs in a 1 kHz
  thread of its own on the latest `set_control`; errors stop it silently and surface only
  when `raise_error` is called (a RuntimeError naming libfranka's errors);
- the 1 kHz deadline: a stall of the control link longer than `max_missed_cycles` cycles
  (`stall(seconds)` injects one) is a `communication_constraints_violation`;
- reflexes: a commanded joint torque above the Panda's limits (`joint_reflex`), a joint
  speed above its limit (`joint_velocity_violation`), a contact force above the collision
  threshold (`cartesian_reflex`); after one the robot holds (brakes) until `recover`;
- libfranka's external wrench estimate `O_F_ext_hat_K` with libfranka's sign: the force the
  robot applies to the environment (the contact force on the robot, low-passed, negated);
- libfranka's gravity compensation: the controller's torque is applied *plus* g(q), and
  `JointPosition` compensates Coriolis as panda-py's does.

The tests check the stand-in's method names and arities against the real panda-py classes.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from types import SimpleNamespace

import mujoco
import numpy as np

from acef.emulators.arm_plant import ArmPlant
from acef.robots.registry import get_spec
from acef.robots.scene import TableLayout
from acef.sim.contact import ContactForce

TORQUE_LIMITS = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
VELOCITY_LIMITS = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
CARTESIAN_COLLISION_N = 40.0  # the upper contact threshold Desk sets by default is 20–40 N
K_IDLE, K_MOVE, K_REFLEX = "kIdle", "kMove", "kReflex"


class JointPosition:
    """`panda_py.controllers.JointPosition`: joint impedance towards the latest setpoint."""

    def __init__(self, stiffness: np.ndarray, damping: np.ndarray, filter_coeff: float = 1.0):
        self.stiffness = np.asarray(stiffness, dtype=float)
        self.damping = np.asarray(damping, dtype=float)
        self.filter_coeff = filter_coeff
        self.position: np.ndarray | None = None
        self.velocity = np.zeros(7)
        self._lock = threading.Lock()
        self._time = 0.0

    def set_control(self, position: np.ndarray, velocity: np.ndarray | None = None) -> None:
        with self._lock:
            self.position = np.array(position, dtype=float)
            self.velocity = np.zeros(7) if velocity is None else np.array(velocity, float)

    def set_stiffness(self, stiffness: np.ndarray) -> None:
        self.stiffness = np.asarray(stiffness, dtype=float)

    def set_damping(self, damping: np.ndarray) -> None:
        self.damping = np.asarray(damping, dtype=float)

    def set_filter(self, filter_coeff: float) -> None:
        self.filter_coeff = filter_coeff

    def get_time(self) -> float:
        return self._time

    def torque(self, plant: ArmPlant, coriolis: np.ndarray) -> np.ndarray:
        with self._lock:
            target, velocity = self.position, self.velocity
        if target is None:
            target = plant.q
        return (self.stiffness * (target - plant.q) + self.damping * (velocity - plant.qd)
                + coriolis)


controllers = SimpleNamespace(JointPosition=JointPosition)


@dataclass
class StandInState:
    """The fields of `libfranka.RobotState` acef reads."""

    q: list[float]
    dq: list[float]
    tau_J: list[float]  # noqa: N815 (libfranka's names)
    O_F_ext_hat_K: list[float]
    robot_mode: str
    current_errors: str
    time: float


class StandInModel:
    """`libfranka.Model.mass(state)`: the 7×7 mass matrix, column-major, as 49 numbers."""

    def __init__(self, panda: PandaStandIn):
        self.panda = panda

    def mass(self, robot_state: StandInState) -> list[float]:
        return self.panda.mass_matrix().reshape(-1, order="F").tolist()


class PandaStandIn:
    """`panda_py.Panda` on a MuJoCo Panda (see the module's docstring)."""

    def __init__(self, hostname: str = "stand-in", name: str = "panda", *,
                 layout: TableLayout | None = None, max_missed_cycles: int = 20):
        self.spec = get_spec("panda")
        self.plant = ArmPlant(self.spec, layout or TableLayout(timestep=0.001))
        self.contact = ContactForce(self.plant.model)
        self.max_missed_cycles = max_missed_cycles
        self.controller: JointPosition | None = None
        self.mode = K_IDLE
        self.errors: list[str] = []
        self.hold_q = self.plant.q
        self.force = np.zeros(3)  # on the robot; O_F_ext_hat_K reports its opposite
        self._stalled_until = 0.0
        self._missed = 0
        self._recording: list[tuple[float, ...]] | None = None
        self._last_tau = self.plant.gravity()
        self.plant.law = self._law
        self.plant.after_step = self._watch
        self.plant.start()

    # ------------------------------------------------------------- the library's API
    def start_controller(self, controller: JointPosition) -> None:
        with self.plant.lock:
            if self.errors:
                raise RuntimeError(f"cannot start a controller: {self._errors()}; recover()")
            self.controller = controller
            self.mode = K_MOVE

    def stop_controller(self) -> None:
        with self.plant.lock:
            self.controller = None
            self.hold_q = self.plant.q
            if self.mode == K_MOVE:
                self.mode = K_IDLE

    def get_state(self) -> StandInState:
        with self.plant.lock:
            p = self.plant
            return StandInState(p.q.tolist(), p.qd.tolist(), p.tau.tolist(),
                                [*(-self.force), 0.0, 0.0, 0.0], self.mode, self._errors(),
                                p.time)

    def get_model(self) -> StandInModel:
        return StandInModel(self)

    def raise_error(self) -> None:
        with self.plant.lock:
            if self.errors:
                raise RuntimeError(f"libfranka: Motion aborted by reflex! {self._errors()}")

    def recover(self) -> None:
        with self.plant.lock:
            self.errors.clear()
            self.mode = K_IDLE
            self.hold_q = self.plant.q

    @property
    def q(self) -> np.ndarray:
        return self.plant.q

    # ------------------------------------------------------------------ faults, truth
    def stall(self, seconds: float) -> None:
        """The control link goes silent for `seconds` (no packets either way)."""
        self._stalled_until = time.perf_counter() + seconds

    def mass_matrix(self) -> np.ndarray:
        with self.plant.lock:
            full = np.zeros((self.plant.model.nv, self.plant.model.nv))
            mujoco.mj_fullM(self.plant.model, self.plant.data, full)
            dof = self.plant.index.dof
            return full[np.ix_(dof, dof)]

    def record(self) -> None:
        with self.plant.lock:
            self._recording = []

    def recorded(self) -> np.ndarray:
        with self.plant.lock:
            return np.array(self._recording or [], dtype=float).reshape(-1, 4)

    def close(self) -> None:
        self.plant.close()

    # -------------------------------------------------------------------- the robot
    def _errors(self) -> str:
        return "[" + ", ".join(self.errors) + "]"

    def _fault(self, error: str) -> None:
        if error not in self.errors:
            self.errors.append(error)
        self.mode = K_REFLEX
        self.controller = None
        self.hold_q = self.plant.q

    def _law(self, plant: ArmPlant) -> np.ndarray:
        gravity = plant.gravity()  # libfranka's own gravity compensation
        if self.controller is None or self.mode != K_MOVE:  # idle or after a reflex: brakes
            return 2000.0 * (self.hold_q - plant.q) - 100.0 * plant.qd + plant.bias()
        if time.perf_counter() < self._stalled_until:
            self._missed += 1
            if self._missed > self.max_missed_cycles:
                self._fault("communication_constraints_violation")
            return self._last_tau  # the robot keeps the last command it got
        self._missed = 0
        coriolis = plant.bias() - gravity
        command = self.controller.torque(plant, coriolis)
        if np.any(np.abs(command) > TORQUE_LIMITS):
            self._fault("joint_reflex")
            return plant.bias()
        self._last_tau = command + gravity
        return self._last_tau

    def _watch(self, plant: ArmPlant) -> None:
        true = self.contact.on_robot(plant.data)
        self.force += (plant.dt / (plant.dt + 0.01)) * (true - self.force)
        if self._recording is not None:
            self._recording.append((time.perf_counter(), *true))
        if self.mode != K_MOVE:
            return
        if np.any(np.abs(plant.qd) > VELOCITY_LIMITS):
            self._fault("joint_velocity_violation")
        elif float(np.sqrt(self.force @ self.force)) > CARTESIAN_COLLISION_N:
            self._fault("cartesian_reflex")
