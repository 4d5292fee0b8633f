"""Generalized momentum observer (De Luca et al.), the industrial baseline."""

from __future__ import annotations

import math

import numpy as np

from .._validation import positive_real
from ..dynamics import RobotState
from ..robot import RobotModel
from .base import Observer, ObserverEstimate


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

    def __init__(self, robot: RobotModel, gain: float, velocity_cutoff: float | None = None):
        super().__init__(robot)
        self._gain = positive_real(gain, "gain")
        self._cutoff = positive_real(
            10.0 * self._gain if velocity_cutoff is None else velocity_cutoff, "velocity_cutoff"
        )
        self._h = self._filt = self._lag = 0.0
        self._q_prev, self._v, self._r = np.zeros(self._n), np.zeros(self._n), np.zeros(self._n)
        self._p_prev: np.ndarray | None = None
        self._beta_prev = np.zeros(self._n)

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

    def _reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        self._q_prev = q0.copy()
        self._v = v0.copy()
        self._r = np.zeros(self._n)
        self._p_prev = None

    def _set_period(self, dt: float) -> None:
        self._h = dt
        self._filt = math.exp(-self._cutoff * dt)
        self._lag = math.exp(-self._gain * dt)

    def _rebased(
        self, state: RobotState, shift: np.ndarray, disturbance: np.ndarray
    ) -> ObserverEstimate:
        # the residual is τ̂_ext itself; momentum and drift restart on the new model
        self._r = state.M @ disturbance
        self._p_prev, self._beta_prev = self._momentum_terms(state)
        return self._make_estimate(state, disturbance, self._r.copy())

    def _momentum_terms(self, st: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """Momentum ``p = M v`` and drift ``β = Cᵀv − G`` at a state."""
        return st.M @ st.v, self._dynamics.momentum_terms(st.q, st.v)

    def _update(self, q: np.ndarray, tau: np.ndarray, accel: np.ndarray) -> ObserverEstimate:
        if self._p_prev is None:
            self._p_prev, self._beta_prev = self._momentum_terms(self.estimate.state)
        h = self._h
        self._v = self._filt * self._v + (1.0 - self._filt) * (q - self._q_prev) / h
        self._q_prev = q
        st = self._dynamics.compute(q, self._v)  # a new array each step: the state keeps it
        p, beta = self._momentum_terms(st)
        rate = (p - self._p_prev) / h - tau - self._beta_prev
        self._r = self._lag * self._r + (1.0 - self._lag) * rate
        self._p_prev, self._beta_prev = p, beta
        return self._make_estimate(st, st.solve_mass(self._r), self._r)
