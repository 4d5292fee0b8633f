"""Generalized momentum observer (De Luca et al.), the industrial baseline."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .._jit import kernel, layout, take, take2
from .._validation import positive_real
from ..dynamics import DynamicsState, DynamicsWork, PinocchioViews, solve_mass
from ..friction import FrictionParams, add_friction
from ..robot import RobotModel
from .base import (
    EstimateState,
    Observer,
    joint_samples,
    observer_residual,
    observer_update,
)


class MomentumParams(NamedTuple):
    """Attributes: ``s = [β_v, e^{−Kh}, h]``: the velocity filter, the lag, the period."""

    s: np.ndarray


class MomentumState(NamedTuple):
    """Attributes: ``x`` rows ``q_prev, v, r, p_prev, β_prev`` (5 x n); scratch p, beta, f."""

    x: np.ndarray
    p: np.ndarray
    beta: np.ndarray
    f: np.ndarray


@layout
def momentum_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int, order: int
) -> tuple[MomentumParams, MomentumState, int, int]:
    """The momentum observer's records in the step's buffers."""
    s, ob = take(B, ob, 3)
    x, ob = take2(B, ob, 5, n)
    p, ob = take(B, ob, n)
    beta, ob = take(B, ob, n)
    f, ob = take(B, ob, n)
    return MomentumParams(s), MomentumState(x, p, beta, f), ob, oi


@observer_update.register(MomentumParams)
def momentum_update(op: MomentumParams, os: MomentumState, q: np.ndarray, acc: np.ndarray,
                    v: np.ndarray, dist: np.ndarray) -> None:  # fmt: skip
    """The filtered finite difference ``v_k = β v_{k-1} + (1 − β)(q_k − q_{k-1}) / h``."""
    x, filt, h = os.x, op.s[0], op.s[2]
    for j in range(v.size):
        x[1, j] = filt * x[1, j] + (1.0 - filt) * (q[j] - x[0, j]) / h
        x[0, j] = q[j]
        v[j] = x[1, j]


@kernel
def momentum_terms(ds: DynamicsState, fp: FrictionParams, pv: PinocchioViews, os: MomentumState,
                   p: np.ndarray, beta: np.ndarray) -> None:  # fmt: skip
    """Momentum ``p = M v`` and drift ``β = Cᵀ v − G − τ_f(v)`` at the state."""
    n = ds.v.size
    for i in range(n):
        s = 0.0
        c = 0.0
        for j in range(n):
            s += ds.M[i, j] * ds.v[j]
            c += pv.Ct[i, j] * ds.v[j]
        p[i] = s
        beta[i] = c - pv.g[i]
    if fp.form[0]:
        f = os.f
        for i in range(n):
            f[i] = 0.0
        add_friction(fp, ds.v, f)
        for i in range(n):
            beta[i] -= f[i]


@observer_residual.register(MomentumParams)
def momentum_residual(op: MomentumParams, os: MomentumState, ds: DynamicsState, dw: DynamicsWork,
                      fp: FrictionParams, est: EstimateState, tau: np.ndarray,
                      pv: PinocchioViews) -> None:  # fmt: skip
    """The residual ``r_k`` (see :class:`MomentumObserver`); ``τ̂_ext = r``, ``d̂ = M⁻¹ r``."""
    x, lag, h = os.x, op.s[1], op.s[2]
    momentum_terms(ds, fp, pv, os, os.p, os.beta)
    for i in range(ds.v.size):
        rate = (os.p[i] - x[3, i]) / h - tau[i] - x[4, i]
        x[2, i] = lag * x[2, i] + (1.0 - lag) * rate
        x[3, i] = os.p[i]
        x[4, i] = os.beta[i]
        est.torque[i] = x[2, i]
        est.dist[i] = x[2, i]
    solve_mass(ds, dw, est.dist)


class MomentumObserver(Observer):
    r"""First-order observer of the external joint torque from the momentum.

    Continuous form (De Luca & Mattone 2003):

    .. math::

        r = K\Big(M(q)\dot q - \int_0^t (u + C^T(q,\dot q)\dot q - G(q) + r)\,ds - p_0\Big),
        \qquad \dot r = K(\tau_{ext} - r)

    It needs ``q̇``; with positions only it uses a filtered finite difference

        v_k = β v_{k-1} + (1 − β) (q_k − q_{k-1}) / h,    β = exp(−ω_v h)

    and the residual is discretised exactly for the first-order lag:

        r_k = e^{−Kh} r_{k-1} + (1 − e^{−Kh}) ((p_k − p_{k-1})/h − u_{k-1} − Cᵀv_{k-1} + G_{k-1})

    with ``p = M(q) v``. The estimate reports ``τ̂_ext = r`` and
    ``d̂ = M⁻¹ r``; its velocity is the filtered difference ``v_k``.

    Args:
        robot: The robot model.
        gain: Residual gain K [1/s] (the residual's bandwidth).
        velocity_cutoff: Cut-off ω_v of the velocity filter [rad/s]; default ``10 K``.
            A stiff inner loop (the paper's k2 = 200) goes unstable with the lag
            of a narrow filter: K = 100, ω_v = 200 diverges on the 2-DOF arm
            at 1 kHz, ω_v = 1000 does not.
    """

    views = staticmethod(momentum_views)
    needs_coriolis = True

    def __init__(self, robot: RobotModel, gain: float, velocity_cutoff: float | None = None):
        self._gain = positive_real(gain, "gain")
        self._cutoff = positive_real(
            10.0 * self._gain if velocity_cutoff is None else velocity_cutoff, "velocity_cutoff"
        )
        super().__init__(robot)

    @property
    def gain(self) -> float:
        """Residual gain K [1/s]."""
        return self._gain

    @property
    def bandwidth(self) -> float:
        """The residual gain K [1/s]."""
        return self._gain

    @property
    def velocity_cutoff(self) -> float:
        """Velocity filter cut-off ω_v [rad/s]."""
        return self._cutoff

    def disturbance_response(self, q: ArrayLike, dt: float) -> np.ndarray:
        """``d̂`` of one joint of unit inertia fed ``q`` from rest (see :class:`Observer`).

        The residual ``r`` with ``p = v``, ``a = 0``: the disturbance seen through the
        motion it causes, through the velocity filter's lag. Where a controller holds
        the arm against the force the residual sees it in the applied torque instead,
        without that lag (a faster response: the Panda's push rose in 12.1 ms for
        13.7 ms here).
        """
        q_ = joint_samples(q)
        h = positive_real(dt, "dt")
        beta, lag = math.exp(-self._cutoff * h), math.exp(-self._gain * h)
        v = r = q_prev = 0.0
        out = np.empty(q_.size)
        for k in range(q_.size):
            v_new = beta * v + (1.0 - beta) * (q_[k] - q_prev) / h
            r = lag * r + (1.0 - lag) * (v_new - v) / h
            v, q_prev = v_new, q_[k]
            out[k] = r
        return out

    def _reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        x = self._os.x
        x[0], x[1], x[2] = q0, v0, 0.0
        momentum_terms(self._ds, self._fp, self._pv, self._os, x[3], x[4])

    def _set_period(self, dt: float) -> None:
        self._op.s[:] = math.exp(-self._cutoff * dt), math.exp(-self._gain * dt), dt

    def _rebased(self, shift: np.ndarray, disturbance: np.ndarray) -> None:
        # the residual is τ̂_ext itself; momentum and drift restart on the new model
        x = self._os.x
        x[2] = self._ds.M @ disturbance
        momentum_terms(self._ds, self._fp, self._pv, self._os, x[3], x[4])
