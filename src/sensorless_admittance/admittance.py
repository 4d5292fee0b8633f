"""The outer admittance loop: the estimated wrench moves the commanded pose."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._discrete import zoh
from ._jit import kernel, layout, take, take3
from ._validation import as_gain_matrix, as_vector, positive_real, readonly
from .exceptions import ParameterError

LEVELS_PER_OCTAVE = 8
"""Damping scales a period can switch between: ``2^(j / 8)``, j ≥ 0."""


MOBILITY_TIME = 1.0
"""[s] Over which :attr:`AdmittanceFilter.mobility_weight` compares how far forces move."""


class AdmittanceParams(NamedTuple):
    """The filter per period.

    Attributes:
        ladder: The step matrix mapping ``[e, ė, F]`` to ``[e⁺, ė⁺, ë⁺]`` per damping
            level (levels x 3m x 3m).
        band: The deadband per task axis (m,) [N, N·m].
        flags: ``[per axis, deadband]`` (2,) (int): the step matrices couple no two
            axes; a deadband is set.
    """

    ladder: np.ndarray
    band: np.ndarray
    flags: np.ndarray


class AdmittanceRecord(NamedTuple):
    """The filter's state.

    Attributes:
        x: ``[e, ė, ë]`` (3m,).
        x_in: Scratch ``[e, ė, F]`` (3m,).
        level: The damping level in use (1,) (int): ``C_d · 2^(level / 8)``.
        asked: The factor the contact-stability mechanism last asked for (1,).
    """

    x: np.ndarray
    x_in: np.ndarray
    level: np.ndarray
    asked: np.ndarray


@layout
def admittance_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, m: int, levels: int
) -> tuple[AdmittanceParams, AdmittanceRecord, int, int]:
    """The filter's records in the step's buffers."""
    ladder, ob = take3(B, ob, levels, 3 * m, 3 * m)
    band, ob = take(B, ob, m)
    flags, oi = take(ints, oi, 2)
    x, ob = take(B, ob, 3 * m)
    x_in, ob = take(B, ob, 3 * m)
    level, oi = take(ints, oi, 1)
    asked, ob = take(B, ob, 1)
    return AdmittanceParams(ladder, band, flags), AdmittanceRecord(x, x_in, level, asked), ob, oi


@kernel
def deadband(ap: AdmittanceParams, wrench: np.ndarray) -> None:
    """``F ← sign(F) max(|F| − band, 0)`` per axis, where a deadband is set."""
    if ap.flags[1]:
        for a in range(wrench.size):
            x = wrench[a]
            mag = max(abs(x) - ap.band[a], 0.0)
            wrench[a] = (1.0 if x > 0 else (-1.0 if x < 0 else 0.0)) * mag


@kernel
def level_of(factor: float) -> int:
    """The ladder level nearest a damping factor ``2^(level / 8)``."""
    return round(LEVELS_PER_OCTAVE * math.log2(factor))


@kernel
def admittance_step(ap: AdmittanceParams, ar: AdmittanceRecord, wrench: np.ndarray) -> None:
    """One period under the wrench: ``[e, ė, ë] ← step(level) [e, ė, F]`` (exact ZOH)."""
    m = wrench.size
    x, xi = ar.x, ar.x_in
    for a in range(2 * m):
        xi[a] = x[a]
    for a in range(m):
        xi[2 * m + a] = wrench[a]
    step = ap.ladder[ar.level[0]]
    if ap.flags[0]:  # 3 x 3 per axis: the other entries are zeros
        for a in range(m):
            for r in range(a, 3 * m, m):
                f = xi[2 * m + a]
                x[r] = step[r, a] * xi[a] + step[r, m + a] * xi[m + a] + step[r, 2 * m + a] * f
    else:
        for r in range(3 * m):
            s = 0.0
            for c in range(3 * m):
                s += step[r, c] * xi[c]
            x[r] = s


class AdmittanceState(NamedTuple):
    """The admittance filter's state after a step (arrays read-only, task order).

    Attributes:
        displacement: ``e = x_c − x_d`` (m,) [m, rad].
        velocity: ``ė`` (m,) [m/s, rad/s].
        acceleration: ``ë`` (m,) [m/s², rad/s²].
    """

    displacement: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class AdmittanceFilter:
    r"""Desired mass-spring-damper between the reference and the commanded pose.

    Passive convention (PAPER_NOTES.md, a deliberate deviation from the sign
    printed in the paper's eq. 13):

    .. math::

        M_d (\ddot x_c - \ddot x_d) + C_d (\dot x_c - \dot x_d)
        + K_d (x_c - x_d) = \hat F_c

    so that at rest ``x_c − x_d = K_d⁻¹ F̂_c``: the end effector yields along
    the applied force. The filter integrates the displacement ``e = x_c − x_d``
    (per task axis; for rotational axes the rotation vector of ``R_c R_dᵀ``).

    Discretisation: exact zero-order hold, with the newest wrench estimate
    held over the period that just ended (no one-period delay); stable for
    every period since the filter itself is stable.

    Args:
        mass: Desired mass ``M_d``: scalar, per-axis vector or m x m matrix [kg, kg·m²].
        damping: Desired damping ``C_d`` [N·s/m, N·m·s/rad].
        stiffness: Desired stiffness ``K_d`` [N/m, N·m/rad], positive
            semi-definite: zero on an axis makes it a pure mass-damper (hand
            guiding: a constant force moves the hand at ``F / C_d``).
            ``M_d`` must be positive definite, ``C_d`` positive semi-definite,
            and ``C_d`` positive on every direction where ``K_d`` is zero (or
            a push would accelerate the hand for ever).
        dim: Number of task axes m.
    """

    def __init__(self, mass: ArrayLike, damping: ArrayLike, stiffness: ArrayLike, dim: int):
        self._m = int(dim)
        self._mass = as_gain_matrix(mass, dim, "mass")
        self._damping = as_gain_matrix(damping, dim, "damping", positive=False)
        self._stiffness = as_gain_matrix(stiffness, dim, "stiffness", positive=False)
        # (relative to its largest: a zero row reads as a rounding's 1e-16, not 0)
        both = np.linalg.eigvalsh(self._damping + self._stiffness)
        if float(both.min()) <= 1e-12 * float(np.abs(both).max()):
            raise ParameterError(
                "damping", damping, "positive on the axes where the stiffness is zero"
            )
        minv = np.linalg.inv(self._mass)
        self._mass_inv = minv
        lin = np.zeros((2 * dim, 2 * dim))
        lin[:dim, dim:] = np.eye(dim)
        lin[dim:, :dim] = -minv @ self._stiffness
        lin[dim:, dim:] = -minv @ self._damping
        inp = np.zeros((2 * dim, dim))
        inp[dim:] = minv
        self._lin, self._inp = lin, inp
        self._dt: float | None = None
        self.params: AdmittanceParams | None = None  # for a period (set_period)
        self.record = AdmittanceRecord(
            np.zeros(3 * dim), np.zeros(3 * dim), np.zeros(1, np.int64), np.ones(1)
        )
        self._band = np.zeros(dim)

    @property
    def mass(self) -> np.ndarray:
        """``M_d`` (m x m)."""
        return self._mass.copy()

    @property
    def damping(self) -> np.ndarray:
        """``C_d`` (m x m)."""
        return self._damping.copy()

    @property
    def stiffness(self) -> np.ndarray:
        """``K_d`` (m x m)."""
        return self._stiffness.copy()

    @property
    def mobility_weight(self) -> np.ndarray:
        r"""Per axis, how much farther a force moves the hand than on the least mobile axis.

        ``w_a = z_max / z_a ≥ 1``, ``1 / z_a = ((C + K T)⁻¹)_aa`` with ``T`` =
        :data:`MOBILITY_TIME` (``C_aa + K_aa T`` for diagonal gains): the inverse of
        about how far a steady force along the axis moves the hand along it within
        ``T`` (``F T / C`` where there is no stiffness, about ``F / K`` where it
        dominates). Near a singularity the force estimate is damped more on the
        axes that move most (:class:`~sensorless_admittance.dynamics.DynamicsParams`).
        Fixed by the gains given: the damping's contact-stability factor is not in it.
        """
        z = 1.0 / np.diag(np.linalg.inv(self._damping + MOBILITY_TIME * self._stiffness))
        return readonly(z.max() / z)

    @property
    def damping_scale(self) -> float:
        """The factor on ``C_d`` in use (1: the damping as given; see :meth:`set_damping_scale`)."""
        return float(2.0 ** (int(self.record.level[0]) / LEVELS_PER_OCTAVE))

    def set_damping_scale(self, scale: float) -> float:
        """Use ``scale · C_d`` as the damping from the next step on; return the factor used.

        The factor is rounded to the nearest of a geometric ladder
        ``2^(j/8)`` (j ≥ 0, so never below 1), each with its exact ZOH step
        computed once: switching costs nothing. The state ``(e, ė)`` is
        continuous across a switch; ``ë`` is not.

        Raises:
            ParameterError: ``scale`` is below 1, or above the ladder's top
                (:meth:`set_period`'s ``top``).
        """
        if not np.isfinite(scale) or scale < 1.0:
            raise ParameterError("scale", scale, "finite and >= 1")
        level = level_of(float(scale))
        if self.params is not None and level >= self.params.ladder.shape[0]:
            top = 2.0 ** ((self.params.ladder.shape[0] - 1) / LEVELS_PER_OCTAVE)
            raise ParameterError("scale", scale, f"at most {top:g} (the ladder's top)")
        self.record.level[0] = level
        return self.damping_scale

    def step_matrix(self, level: int, dt: float) -> np.ndarray:
        """The matrix mapping ``[e, ė, F]`` to ``[e⁺, ė⁺, ë⁺]`` at damping level ``level``."""
        m = self._m
        lin = self._lin
        if level:
            lin = lin.copy()
            lin[m:, m:] *= 2.0 ** (level / LEVELS_PER_OCTAVE)
        phi, gamma = zoh(lin, self._inp, dt)
        # one matrix maps [e, ė, F] to [e⁺, ė⁺, ë⁺] with ë⁺ = M⁻¹(F − C ė⁺ − K e⁺)
        acc_of_state = lin[m:]  # [−M⁻¹K, −M⁻¹C]
        step = np.zeros((3 * m, 3 * m))
        step[: 2 * m, : 2 * m] = phi
        step[: 2 * m, 2 * m :] = gamma
        step[2 * m :, : 2 * m] = acc_of_state @ phi
        step[2 * m :, 2 * m :] = acc_of_state @ gamma + self._mass_inv
        return step

    def set_period(self, dt: float, top: float = 1.0, deadband: np.ndarray | None = None) -> None:
        """The parameter record for period ``dt``: damping levels up to ``top`` times ``C_d``.

        Args:
            dt: Control period [s].
            top: The largest damping factor the ladder has a step for.
            deadband: Per task axis [N, N·m], or ``None``.
        """
        self.params = self.params_for(dt, top, deadband)
        self._dt = positive_real(dt, "dt")

    def params_for(
        self, dt: float, top: float = 1.0, deadband: np.ndarray | None = None
    ) -> AdmittanceParams:
        """The parameter record :meth:`set_period` makes, without making it the filter's."""
        dt = positive_real(dt, "dt")
        levels = max(level_of(float(top)), int(self.record.level[0])) + 1
        m = self._m
        ladder = np.array([self.step_matrix(level, dt) for level in range(levels)])
        axis = np.arange(3 * m) % m
        per_axis = not np.any(ladder[:, axis[:, None] != axis[None, :]])
        band = np.zeros(m) if deadband is None else np.asarray(deadband, float)
        flags = np.array([per_axis, deadband is not None], np.int64)
        return AdmittanceParams(readonly(ladder), readonly(band), readonly(flags))

    @property
    def state(self) -> AdmittanceState:
        """``(e, ė, ë)`` after the last step (read-only copies)."""
        x, m = readonly(self.record.x.copy()), self._m
        return AdmittanceState(x[:m], x[m : 2 * m], x[2 * m :])

    @property
    def displacement(self) -> np.ndarray:
        """``e = x_c − x_d`` [m, rad]."""
        return self.state.displacement

    @property
    def velocity(self) -> np.ndarray:
        """``ė`` [m/s, rad/s]."""
        return self.state.velocity

    @property
    def acceleration(self) -> np.ndarray:
        """``ë`` at the last step [m/s², rad/s²]."""
        return self.state.acceleration

    def static_displacement(self, wrench: ArrayLike) -> np.ndarray:
        """Rest displacement ``K_d⁻¹ F`` for a constant wrench [m, rad].

        Raises:
            ParameterError: ``K_d`` is singular (hand-guiding axes have no rest).
        """
        if float(np.linalg.eigvalsh(self._stiffness).min()) <= 0.0:
            raise ParameterError(
                "stiffness", self._stiffness.tolist(), "positive definite for a rest displacement"
            )
        return np.linalg.solve(self._stiffness, as_vector(wrench, self._m, "wrench"))

    def reset(self) -> None:
        """Zero displacement and velocity: the commanded pose equals the reference."""
        self.record.x[:] = 0.0

    def step(self, wrench: ArrayLike, dt: float) -> AdmittanceState:
        """Advance one period under the wrench estimate; return ``(e, ė, ë)``.

        Args:
            wrench: ``F̂_c`` in task-axis order (m,) [N, N·m].
            dt: Period [s].
        """
        if dt != self._dt or self.params is None:
            self.set_period(dt)
        assert self.params is not None
        admittance_step(self.params, self.record, as_vector(wrench, self._m, "wrench"))
        return self.state
