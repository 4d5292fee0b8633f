"""A Kalman disturbance observer from joint positions only, in its steady-state form."""

from __future__ import annotations

import numpy as np

from .._discrete import expm
from ..exceptions import ParameterError
from ..robot import RobotModel
from .linear import LinearObserver

#: The disturbance models: its order in the per-joint state ``[q, v, d(, ḋ)]``.
DISTURBANCES = {"random_walk": 3, "integrated": 4}


def kalman_gain(order: int, omega: float, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The steady-state filter of one joint: ``Φ``, ``Γ`` (the held ``a``) and the gain ``K``.

    The joint ``q̈ = a + d`` with ``d`` (``order`` 3) or ``ḋ`` (``order`` 4) driven by
    white noise of intensity ``w``, ``q`` sampled every ``h`` with a noise of variance
    ``r``: only ``w / r`` sets the gains, ``h ω^(2·order)``, which puts the continuous
    filter's poles on the circle of radius ``ω`` (the Butterworth pattern of an
    ``order``-fold integrator). Solved in the states scaled by ``ω^−i``, where the
    discrete Riccati equation is well conditioned.
    """
    from scipy import linalg  # here, not at the top: a new period only

    k = order
    lin = np.diag(np.ones(k - 1), 1)  # q' = v, v' = a + d, d' (= ḋ)
    # Van Loan: Φ and the process noise over one period, for unit intensity on the last state
    van_loan = np.zeros((2 * k, 2 * k))
    van_loan[:k, :k] = -lin
    van_loan[k - 1, 2 * k - 1] = 1.0
    van_loan[k:, k:] = lin.T
    e = expm(van_loan * h)
    phi = e[k:, k:].T
    noise = phi @ e[:k, k:]
    aug = np.zeros((k + 1, k + 1))  # a held over the period enters v
    aug[:k, :k] = lin
    aug[1, k] = 1.0
    gamma = expm(aug * h)[:k, k]
    scale = omega ** -np.arange(k, dtype=float)  # z = diag(scale) x
    phi_z = phi * scale[:, None] / scale[None, :]
    noise_z = noise * np.outer(scale, scale) * h * omega ** (2 * k)  # per unit r
    c = np.zeros((1, k))
    c[0, 0] = 1.0
    try:
        p = linalg.solve_discrete_are(phi_z.T, c.T, noise_z, np.ones((1, 1)))
    except (linalg.LinAlgError, ValueError):
        p = np.full((k, k), np.nan)
    gain = (p[:, 0] / (p[0, 0] + 1.0)) / scale
    closed = (np.eye(k) - np.outer(gain, c[0])) @ phi
    if not (np.all(np.isfinite(gain)) and np.all(np.abs(np.linalg.eigvals(closed)) < 1.0)):
        raise ParameterError(
            "omega", omega, f"a bandwidth the Riccati equation solves at dt={h:g} s "
            f"(omega x dt between about 1e-4 and 1; got {omega * h:.3g})",
        )  # fmt: skip
    return phi, gamma, gain


class KalmanObserver(LinearObserver):
    r"""Steady-state Kalman filter of each joint's velocity and disturbance from ``q``.

    Per joint, with ``a = M⁻¹(τ − n)`` the model's acceleration held over the period:

    .. math::

        \ddot q = a + d, \qquad \dot d = w \;\text{(random walk)} \quad\text{or}\quad
        \ddot d = w \;\text{(integrated random walk)}

    with ``q`` measured every period with white noise of variance ``r`` (an encoder's
    quantisation ``Δ²/12`` and its noise). The filter predicts over the period exactly
    (zero-order hold on ``a``) and corrects with the steady-state gain of the discrete
    Riccati equation:

        x_k = (I − K C)(Φ x_{k−1} + Γ a_{k−1}) + K q_k

    The disturbance is in acceleration, ``d = M⁻¹ τ_ext``, so the per-joint model is
    exact whatever ``M`` is and the gains do not change with the pose (no
    linear-parameter-varying form is needed); ``τ̂_ext = M d̂``. A force whose size
    is steady is a steady ``M d`` rather than ``d``: the filter takes ``d``'s changes as
    its driving noise, which is what a pose change does too.

    Only the ratio of the process noise to ``r`` sets the gains; it is given as the
    radius ``ω`` of the continuous filter's poles (``w / r_c = ω^{2k}`` with ``r_c = r h``
    the measurement's spectral density, ``k`` the order): the Butterworth pattern. At the
    same ``ω`` its estimate rises faster than a triple pole's (the ESO's: 9.2 against
    17.0 ms at 250 rad/s) and passes more noise; at the same rise time it passes less
    (0.011 against 0.033 rad/s² at 13.7 ms, 20-bit): see
    :func:`~sensorless_admittance.tune_observer` for ``ω`` from a rise time.

    Args:
        robot: The robot model.
        omega: The filter's bandwidth ω [rad/s] (its poles' radius).
        disturbance: ``"random_walk"`` (state ``[q, v, d]``; a step's estimate overshoots
            by 8 %) or ``"integrated"`` (``ḋ`` a random walk: ``[q, v, d, ḋ]``, no lag on a
            ramp, but a step's estimate overshoots by about 60 %, 61 % at 290 rad/s).
    """

    def __init__(self, robot: RobotModel, omega: float, disturbance: str = "random_walk"):
        if not isinstance(disturbance, str) or disturbance not in DISTURBANCES:
            raise ParameterError("disturbance", disturbance, " or ".join(map(repr, DISTURBANCES)))
        self._disturbance = disturbance
        super().__init__(robot, omega)

    @property
    def disturbance(self) -> str:
        """The disturbance model, ``"integrated"`` or ``"random_walk"``."""
        return self._disturbance

    def _continuous(self, omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        k = DISTURBANCES[self._disturbance]
        lin = np.diag(np.ones(k - 1), 1)
        b_a = np.zeros(k)
        b_a[1] = 1.0
        h_out = np.zeros((2, k + 1))
        h_out[0, 1] = h_out[1, 2] = 1.0  # x̂2 = v, d̂ = d
        return lin, np.zeros(k), b_a, h_out

    def _initial_state(self, q0: np.ndarray, v0: np.ndarray) -> np.ndarray:
        y = np.zeros((self._k, q0.size))
        y[0], y[1] = q0, v0
        return y

    def _set_period(self, dt: float) -> None:
        k = self._k
        phi, gamma, gain = kalman_gain(k, self._omega, dt)
        correct = np.eye(k) - np.outer(gain, np.eye(k)[0])
        g, out = self._op.gain, self._op.out
        g[:] = 0.0
        g[:, :k] = correct @ phi
        g[:, k + 1] = gain  # the new sample
        g[:, k + 2] = correct @ gamma
        out[:] = 0.0
        out[:, :k] = self._h[:, :k]
