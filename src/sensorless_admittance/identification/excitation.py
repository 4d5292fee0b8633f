r"""Excitation trajectories and their recording: the data identification needs.

An excitation trajectory is a finite Fourier series per joint (Swevers, Ganseman,
Tükel, De Schutter and Van Brussel, IEEE T-RA 1997),

.. math:: q_j(t) = q_{0,j} + w(t) \sum_{l=1}^{L} \frac{a_{jl}}{l \omega_f} \sin(l \omega_f t)
          - \frac{b_{jl}}{l \omega_f} \cos(l \omega_f t) + c_j

with ``c_j`` making it start at ``q_0``, and a smooth window ``w`` that makes it start
and end at rest. Among seeded random coefficient sets scaled into the joint
position and velocity limits, the one whose identification regressor is best
conditioned wins.

:func:`record_excitation` follows one on a simulated arm (a joint-space
computed-torque tracker on the controller's model, velocities by differences of
the encoder readings) and returns what a real arm's log would hold: time, the
encoder's joint positions and the applied torques.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_vector, positive_real, readonly
from ..dynamics import RobotDynamics
from ..exceptions import LogFileError, ParameterError
from ..robot import RobotModel
from ..simulation.plant import Encoder, Plant
from .fit import _normalised_condition, _regressor

__all__ = ["ExcitationRecord", "ExcitationTrajectory", "excitation_trajectory", "record_excitation"]


def _smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quintic ``s = x³ (10 − 15 x + 6 x²)`` on [0, 1] (1 beyond), with ``s'`` and ``s''``.

    ``s``, ``s'`` and ``s''`` are 0 at 0; ``s'`` and ``s''`` are 0 at 1.
    """
    x = np.clip(x, 0.0, 1.0)
    s = x**3 * (10.0 - 15.0 * x + 6.0 * x * x)
    ds = 30.0 * x**2 * (1.0 - x) ** 2
    dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return s, ds, dds


def _window(t: np.ndarray, duration: float, ramp: float) -> tuple[np.ndarray, ...]:
    """``w, ẇ, ẅ``: a smooth 0 → 1 over ``ramp``, 1, then 1 → 0 at ``duration``."""
    s1, d1, dd1 = _smoothstep(t / ramp)
    s2, d2, dd2 = _smoothstep((duration - t) / ramp)
    d1, dd1 = d1 / ramp, dd1 / ramp**2
    d2, dd2 = -d2 / ramp, dd2 / ramp**2  # d/dt of (duration − t) is −1
    return s1 * s2, d1 * s2 + s1 * d2, dd1 * s2 + 2 * d1 * d2 + s1 * dd2


@dataclass(frozen=True)
class ExcitationTrajectory:
    """A windowed finite Fourier series per joint: call it for ``(q, v, a)`` at ``t``.

    Attributes:
        q0: Where it starts and ends, at rest (n,).
        a: Sine coefficients (n, L).
        b: Cosine coefficients (n, L).
        frequency: Base frequency ``ω_f / 2π`` [Hz].
        duration: Length [s].
        ramp: Length of the window's ramps at either end [s].
        condition_number: Condition number of the identification regressor
            sampled along it (the figure it was chosen for).
    """

    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    frequency: float
    duration: float
    ramp: float
    condition_number: float = field(default=float("nan"))

    def fourier(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The series without the window, ``(f, ḟ, f̈)`` at times ``t`` (k,) → (k, n)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = 2 * math.pi * self.frequency
        harmonics = np.arange(1, self.a.shape[1] + 1)
        phase = np.outer(t, harmonics * w)  # (k, L)
        s, c = np.sin(phase), np.cos(phase)
        lw = harmonics * w
        f = s @ (self.a / lw).T - c @ (self.b / lw).T + (self.b / lw).sum(axis=1)
        fd = c @ self.a.T + s @ self.b.T
        fdd = -(s * lw) @ self.a.T + (c * lw) @ self.b.T
        return f, fd, fdd

    def sample(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, v, a)`` at times ``t`` (k,): arrays (k, n)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        f, fd, fdd = self.fourier(t)
        w, wd, wdd = (x[:, None] for x in _window(np.clip(t, 0.0, self.duration),
                                                   self.duration, self.ramp))  # fmt: skip
        q = self.q0 + w * f
        v = wd * f + w * fd
        a = wdd * f + 2 * wd * fd + w * fdd
        return q, v, a

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, v, a)`` at time ``t`` [s] (each (n,))."""
        q, v, a = self.sample(np.array([t]))
        return q[0], v[0], a[0]


def excitation_trajectory(
    robot: RobotModel,
    duration: float,
    seed: int = 0,
    *,
    q0: ArrayLike | None = None,
    harmonics: int = 5,
    frequency: float = 0.1,
    position_fraction: float = 0.7,
    velocity_fraction: float = 0.5,
    ramp: float = 1.0,
    candidates: int = 24,
    payload_frame: str | None = None,
) -> ExcitationTrajectory:
    """A trajectory that excites every joint for identification.

    Args:
        robot: The robot (its position and velocity limits).
        duration: Length [s] (the window's ramps included).
        seed: Seed of the random coefficients: the same seed, the same trajectory.
        q0: Start and end configuration; default the middle of each joint's range.
        harmonics: Number of harmonics ``L`` of the series.
        frequency: Base frequency [Hz] (periods of 1 / frequency).
        position_fraction: Largest share of the room between ``q0`` and each
            limit (less a 0.05 rad margin) the trajectory uses.
        velocity_fraction: Largest share of each joint's velocity limit it uses
            (1 rad/s where the URDF gives none).
        ramp: Length of the window's ramps [s].
        candidates: Coefficient sets tried; the best-conditioned wins.
        payload_frame: Frame of a payload to identify (its columns enter the
            regressor conditioned); default the end-effector frame.

    Raises:
        ParameterError: Invalid durations, fractions or counts.
    """
    duration = positive_real(duration, "duration")
    ramp = positive_real(ramp, "ramp")
    if duration < 2 * ramp + 1.0 / frequency:
        raise ParameterError(
            "duration", duration, f"at least 2 ramps + one period ({2 * ramp + 1 / frequency:g} s)"
        )
    if isinstance(harmonics, bool) or not isinstance(harmonics, int) or harmonics < 1:
        raise ParameterError("harmonics", harmonics, "a whole number >= 1")
    if isinstance(candidates, bool) or not isinstance(candidates, int) or candidates < 1:
        raise ParameterError("candidates", candidates, "a whole number >= 1")
    for name, value in (("position_fraction", position_fraction),
                        ("velocity_fraction", velocity_fraction)):  # fmt: skip
        if not 0.0 < float(value) <= 1.0:
            raise ParameterError(name, value, "in (0, 1]")
    n = robot.nv
    lower, upper = robot.lower_limits + 0.05, robot.upper_limits - 0.05
    finite = np.isfinite(lower) & np.isfinite(upper)
    if q0 is None:
        start = np.where(finite, 0.5 * (lower + upper), 0.0)
    else:
        start = as_vector(q0, n, "q0")
        if np.any(finite & ((start < lower) | (start > upper))):
            raise ParameterError("q0", q0, "within the joint limits less 0.05 rad")
    room = np.where(finite, np.minimum(start - lower, upper - start), math.pi)
    room = position_fraction * np.minimum(room, math.pi)
    vlim = robot.velocity_limits
    vmax = velocity_fraction * np.where(np.isfinite(vlim) & (vlim > 0), vlim, 1.0)
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, duration, int(duration * 1000) + 1)  # the limits, checked at 1 kHz
    grid = t[:: max(1, t.size // 400)]  # the regressor is conditioned on fewer samples

    best: ExcitationTrajectory | None = None
    for _ in range(candidates):
        a = rng.uniform(-1.0, 1.0, (n, harmonics))
        b = rng.uniform(-1.0, 1.0, (n, harmonics))
        traj = ExcitationTrajectory(readonly(start.copy()), a, b, frequency, duration, ramp)
        q, v, _acc = traj.sample(t)
        # scale each joint into its position room and velocity limit
        dq = np.abs(q - start).max(axis=0)
        vv = np.abs(v).max(axis=0)
        scale = np.minimum(room / np.maximum(dq, 1e-12), vmax / np.maximum(vv, 1e-12))
        traj = ExcitationTrajectory(
            readonly(start.copy()), readonly(a * scale[:, None]), readonly(b * scale[:, None]),
            frequency, duration, ramp,
        )  # fmt: skip
        qg, vg, ag = traj.sample(grid)
        cond = _normalised_condition(_regressor(robot, qg, vg, ag, payload_frame))
        if best is None or cond < best.condition_number:
            best = ExcitationTrajectory(traj.q0, traj.a, traj.b, frequency, duration, ramp, cond)
    assert best is not None
    return best


@dataclass(frozen=True)
class ExcitationRecord:
    """What an excitation run leaves: time, measured joint positions, applied torques.

    Attributes:
        t: Sample times (k,) [s], at the control rate.
        q: Joint positions as the encoders read them (k, n) [rad].
        tau: Torques applied over each period from ``t`` (k, n) [N·m].
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray

    def __post_init__(self) -> None:
        t, q, tau = (np.asarray(x, dtype=float) for x in (self.t, self.q, self.tau))
        if t.ndim != 1 or q.ndim != 2 or q.shape != tau.shape or q.shape[0] != t.size:
            raise ParameterError(
                "record", (t.shape, q.shape, tau.shape), "t (k,), q and tau (k, n)"
            )
        if t.size < 3 or not np.all(np.diff(t) > 0) or not np.all(np.isfinite(q)):
            raise ParameterError("record", t.size, "finite samples at increasing times")

    def save(self, path: str | Path) -> Path:
        """Write the record as ``.npz`` (``t``, ``q``, ``tau``)."""
        path = Path(path)
        np.savez_compressed(path, t=self.t, q=self.q, tau=self.tau)
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> ExcitationRecord:
        """Read a record written by :meth:`save` (or any ``.npz`` with ``t``, ``q``, ``tau``).

        Raises:
            LogFileError: Missing, unreadable or inconsistent file.
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                return cls(data["t"], data["q"], data["tau"])
        except FileNotFoundError as exc:
            raise LogFileError(str(path), "no such file") from exc
        except KeyError as exc:
            raise LogFileError(str(path), f"it has no {exc} array (needs t, q, tau)") from exc
        except ParameterError as exc:
            raise LogFileError(str(path), str(exc)) from exc
        except (OSError, ValueError) as exc:
            raise LogFileError(str(path), f"not a readable .npz file ({exc})") from exc


def record_excitation(
    plant: RobotModel,
    model: RobotModel,
    trajectory: ExcitationTrajectory,
    *,
    dt: float = 1e-3,
    encoder: Encoder | None = None,
    stiffness: float = 400.0,
    damping: float = 40.0,
    substeps: int = 10,
) -> ExcitationRecord:
    """Follow ``trajectory`` on a simulated arm and record what a real log would hold.

    The tracker is a joint-space computed torque on ``model`` (what the
    controller knows), ``τ = M (q̈_d + K_p e + K_d ė) + C q̇ + G``, with the joint
    velocity from backward differences of the encoder readings. ``plant`` is the
    simulated arm (it may carry friction and a payload ``model`` lacks).

    Args:
        plant: The simulated arm.
        model: The model the tracker uses.
        trajectory: The excitation.
        dt: Control period [s].
        encoder: The joint-position sensor (default: exact).
        stiffness: ``K_p`` [1/s²].
        damping: ``K_d`` [1/s].
        substeps: RK4 steps per control period.
    """
    dt = positive_real(dt, "dt")
    if plant.nv != model.nv:
        raise ParameterError("plant", plant, f"a model with nv={model.nv}")
    enc = encoder if encoder is not None else Encoder()
    sim = Plant(plant)
    dyn = RobotDynamics(model)
    steps = int(round(trajectory.duration / dt)) + 1
    t = np.arange(steps) * dt
    qd, vd, ad = trajectory.sample(t)
    q, v = qd[0].copy(), np.zeros(model.nv)
    n = model.nv
    q_log, tau_log = np.empty((steps, n)), np.empty((steps, n))
    q_prev = enc.measure(q)
    v_est = np.zeros(n)
    h = dt / substeps
    for k in range(steps):
        q_meas = enc.measure(q)
        if k:  # backward difference, lightly filtered (the encoder quantises it)
            v_est += 0.3 * ((q_meas - q_prev) / dt - v_est)
        q_prev = q_meas
        st = dyn.compute(q_meas, v_est.copy())  # the state keeps (and freezes) its inputs
        acc = ad[k] + stiffness * (qd[k] - q_meas) + damping * (vd[k] - v_est)
        tau = st.nle + st.M @ acc
        q_log[k], tau_log[k] = q_meas, tau
        q, v = sim.integrate(t[k], q, v, tau, h, substeps)
    return ExcitationRecord(t, q_log, tau_log)
