"""`acef bench ik`: the augmented IK against a plain mink solve, on the same trajectory.

The trajectory is a long loop of TCP poses (the FK of a smooth joint-space loop around home, so
every pose is reachable), sampled at 500 Hz. Three solvers run it from home in the same
process, interleaved sample by sample: the augmented IK with acef's bounded DAQP step (what
the loop uses), the same augmented IK through mink's `solve_ik` and qpsolvers (the same QP,
so the difference is the solver path alone), and a plain mink FrameTask with the same limits
(the baseline: what the extra tasks cost).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import mink
import mujoco
import numpy as np

from acef.ik.solver import AugmentedIK, IKConfig
from acef.robots.model import TCP_SITE
from acef.robots.registry import builtin_robots, get_spec

RATE_HZ = 500.0
LOOP_PERIOD_S = 10.0
MINK_SOLVER = "daqp"  # through qpsolvers, as `mink.solve_ik` is used


@dataclass(frozen=True)
class Trajectory:
    positions: np.ndarray
    quats: np.ndarray
    dt: float


def reachable_loop(ik: AugmentedIK, seconds: float, rate: float) -> Trajectory:
    """A long closed loop of TCP poses, reachable by construction: the FK of a smooth joint loop.

    Each joint swings ±0.3 rad around home at its own frequency, kept 0.35 rad inside its
    limits, so the TCP sweeps tens of centimetres and degrees, easing in from rest at home.
    """
    model, index = ik.model, ik.index
    data = mujoco.MjData(model)
    t = np.arange(int(seconds * rate)) / rate
    w = 2 * np.pi / LOOP_PERIOD_S
    envelope = np.minimum(1.0, t)
    joints = np.flatnonzero(np.isin(model.jnt_qposadr, index.qpos))
    low, high = model.jnt_range[joints].T
    limited = model.jnt_limited[joints].astype(bool)
    margin = 0.35
    home = ik.spec.home
    low, high = np.minimum(low + margin, home), np.maximum(high - margin, home)
    positions = np.empty((t.size, 3))
    quats = np.empty((t.size, 4))
    for k, tk in enumerate(t):
        q = ik.spec.home + 0.3 * envelope[k] * np.sin(w * tk * (1 + np.arange(joints.size) % 3)
                                                       + np.arange(joints.size))
        q = np.where(limited, np.clip(q, low, high), q)
        data.qpos[index.qpos] = q
        mujoco.mj_kinematics(model, data)
        positions[k] = data.site_xpos[index.tcp_site]
        mujoco.mju_mat2Quat(quats[k], data.site_xmat[index.tcp_site])
    return Trajectory(positions, quats, 1.0 / rate)


def pose_errors(
    pos: np.ndarray, quat: np.ndarray, target_pos: np.ndarray, target_quat: np.ndarray
) -> tuple[float, float]:
    """Position error (m) and orientation error (rad) between two poses."""
    rot = np.empty(3)
    mujoco.mju_subQuat(rot, quat, target_quat)
    return float(np.linalg.norm(pos - target_pos)), float(np.linalg.norm(rot))


class PlainIK:
    """The baseline: one mink FrameTask with configuration and velocity limits, nothing else."""

    def __init__(self, ik: AugmentedIK):
        self.model = ik.model
        self.index = ik.index
        self.configuration = mink.Configuration(self.model)
        self.task = mink.FrameTask(TCP_SITE, "site", position_cost=ik.config.position_cost,
                                   orientation_cost=ik.config.orientation_cost)
        self.limits = ik.limits[:2]
        self.solver = MINK_SOLVER
        self.damping = ik.config.damping
        self._target = mink.SE3.identity()

    def reset(self, q: np.ndarray) -> None:
        full = self.model.qpos0.copy()
        full[self.index.qpos] = q
        self.configuration.update(full)

    def step(self, position: np.ndarray, quat: np.ndarray, dt: float) -> np.ndarray:
        self._target.wxyz_xyz[:4] = quat
        self._target.wxyz_xyz[4:] = position
        self.task.set_target(self._target)
        velocity = mink.solve_ik(self.configuration, [self.task], dt, self.solver,
                                 damping=self.damping, limits=self.limits)
        self.configuration.integrate_inplace(velocity, dt)
        return self.configuration.q[self.index.qpos]

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        pose = self.configuration.get_transform_frame_to_world(TCP_SITE, "site")
        return pose.translation(), pose.rotation().wxyz


def _errors(solver: AugmentedIK | PlainIK, p: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    pos, quat = solver.tcp_pose()
    return pose_errors(pos, quat, p, q)


def bench_robot(name: str, seconds: float = 10.0, config: IKConfig | None = None) -> dict:
    """The solvers step the same trajectory, interleaved sample by sample, so that a change
    in machine load hits all alike and their ratios stay meaningful."""
    spec = get_spec(name)
    config = config or IKConfig()
    ik = AugmentedIK(spec, config)
    through_mink = AugmentedIK(spec, replace(config, solver=MINK_SOLVER))
    plain = PlainIK(ik)
    traj = reachable_loop(ik, seconds, RATE_HZ)
    solvers = (ik, plain, through_mink)
    for solver in solvers:
        solver.reset(spec.home)
    n = len(traj.positions)
    times = np.empty((len(solvers), n))
    worst = np.zeros((len(solvers), 2))
    for i, (p, q) in enumerate(zip(traj.positions, traj.quats, strict=True)):
        for k, solver in enumerate(solvers):
            start = time.perf_counter()
            solver.step(p, q, traj.dt)
            times[k, i] = time.perf_counter() - start
            worst[k] = np.maximum(worst[k], _errors(solver, p, q))
    median = np.median(times, axis=1) * 1e6
    p99 = np.percentile(times, 99, axis=1) * 1e6
    return {
        "robot": spec.name,
        "dof": spec.dof,
        "samples": n,
        "rate_hz": RATE_HZ,
        "median_us": float(median[0]),
        "p99_us": float(p99[0]),
        "max_pos_err_mm": float(worst[0, 0] * 1e3),
        "max_rot_err_deg": float(np.degrees(worst[0, 1])),
        "baseline_median_us": float(median[1]),
        "baseline_p99_us": float(p99[1]),
        "baseline_max_pos_err_mm": float(worst[1, 0] * 1e3),
        "baseline_max_rot_err_deg": float(np.degrees(worst[1, 1])),
        "ratio": float(median[0] / median[1]),
        "mink_qpsolvers_median_us": float(median[2]),
        "mink_qpsolvers_p99_us": float(p99[2]),
        "solver_speedup": float(median[2] / median[0]),
        "tasks": [type(t).__name__ for t in ik.tasks],
    }


def bench_ik(robots: list[str] | None = None, seconds: float = 10.0) -> list[dict]:
    return [bench_robot(name, seconds) for name in robots or builtin_robots()]


def format_table(rows: list[dict]) -> str:
    header = (
        f"{'robot':<9}{'dof':>4}{'median µs':>11}{'p99 µs':>9}{'via mink':>10}{'speedup':>9}"
        f"{'plain µs':>10}{'ratio':>7}{'max mm':>8}{'max °':>7}"
    )
    lines = [header, "-" * len(header)]
    for r in rows:
        lines.append(
            f"{r['robot']:<9}{r['dof']:>4}{r['median_us']:>11.1f}{r['p99_us']:>9.1f}"
            f"{r['mink_qpsolvers_median_us']:>10.1f}{r['solver_speedup']:>9.2f}"
            f"{r['baseline_median_us']:>10.1f}{r['ratio']:>7.2f}{r['max_pos_err_mm']:>8.2f}"
            f"{r['max_rot_err_deg']:>7.2f}"
        )
    lines.append("median/p99: augmented IK, bounded DAQP step; via mink: the same QP through "
                 "mink.solve_ik + qpsolvers; plain: a mink FrameTask alone; ratio = "
                 "augmented / plain")
    lines.append(f"{len(rows[0]['tasks']) if rows else 0} tasks max; trajectory at "
                 f"{RATE_HZ:.0f} Hz, {rows[0]['samples'] if rows else 0} samples per robot")
    return "\n".join(lines)
