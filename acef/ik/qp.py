"""One differential IK step as a DAQP problem, built for a 1 kHz loop.

The objective is mink's: each task's weighted residual (W_i, e_i, μ_i), stacked into
H = WᵀW + (damping + Σμ)·I and c = −eᵀW. The difference is in the limits. mink states joint
position and velocity limits as ±I rows of a general inequality G·Δq ≤ h and solves through
qpsolvers; both are plain bounds on Δq, which DAQP takes natively ("simple bounds"), so here
they are folded into one lower and one upper bound per joint and DAQP is called directly. Any
other mink limit (the table collision) stays a general row. Same solution, less than half the
time: the IK is the largest stage of the tick.
"""

from __future__ import annotations

from collections.abc import Sequence

import daqp
import mink
import mujoco
import numpy as np

from acef.robots.model import as_slice

INFINITY = 1e30  # DAQP's "no bound"


class BoundedIK:
    """Builds and solves the QP for a model of hinge and slide joints only (an arm)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        position: mink.ConfigurationLimit,
        velocity: mink.VelocityLimit,
        others: Sequence[mink.Limit] = (),
    ):
        if np.any(np.isin(model.jnt_type, (mujoco.mjtJoint.mjJNT_FREE,
                                           mujoco.mjtJoint.mjJNT_BALL))):
            raise ValueError("BoundedIK needs a model of hinge and slide joints only")
        nv = model.nv
        self.nv = nv
        # hinges and slides: one qpos per dof, so q − q_limit is the tangent displacement
        q_index = model.jnt_qposadr[[int(np.flatnonzero(model.jnt_dofadr == d)[0])
                                     for d in range(nv)]]
        self._q_index = as_slice(q_index)
        self._gain = position.gain
        self._q_low = np.full(nv, -INFINITY)
        self._q_high = np.full(nv, INFINITY)
        dofs = np.asarray(position.indices, dtype=int)
        self._q_low[dofs] = position.lower[q_index[dofs]]
        self._q_high[dofs] = position.upper[q_index[dofs]]
        self._v_max = np.full(nv, INFINITY)
        self._v_max[np.asarray(velocity.indices, dtype=int)] = velocity.limit
        self.others = list(others)
        self._no_rows = np.zeros((0, nv))
        self._sense = np.zeros(nv, dtype=np.intc)

    def solve(self, configuration: mink.Configuration, tasks: Sequence[mink.Task], dt: float,
              damping: float) -> np.ndarray:
        """The joint velocity of one step; raises `mink.NoSolutionFound` when infeasible."""
        weighted, errors, mu = [], [], damping
        for task in tasks:
            w, e, m = task.compute_qp_residual(configuration)
            weighted.append(w)
            errors.append(e)
            mu += m
        W = np.concatenate(weighted)
        H = W.T.dot(W)
        H.flat[:: self.nv + 1] += mu
        c = -np.concatenate(errors).dot(W)
        lower, upper = self._bounds(configuration.q, dt)
        rows = [r for r in (limit.compute_qp_inequalities(configuration, dt)
                            for limit in self.others) if not r.inactive]
        if rows:
            G = np.concatenate([r.G for r in rows])
            h = np.concatenate([r.h for r in rows])
            bupper = np.concatenate([upper, h])
            blower = np.concatenate([lower, np.full(h.size, -INFINITY)])
            sense = np.zeros(bupper.size, dtype=np.intc)
        else:
            G, bupper, blower, sense = self._no_rows, upper, lower, self._sense
        x, _, exitflag, _ = daqp.solve(H, c, G, bupper, blower, sense)
        if exitflag <= 0:
            raise mink.NoSolutionFound("daqp")
        return x / dt

    def _bounds(self, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint bounds on Δq: mink's position limit (gain · distance to each limit) and
        its velocity limit (±v_max·dt), whichever is tighter."""
        q_now = q[self._q_index]
        step = self._v_max * dt
        lower = np.maximum(self._gain * (self._q_low - q_now), -step)
        upper = np.minimum(self._gain * (self._q_high - q_now), step)
        return lower, upper
