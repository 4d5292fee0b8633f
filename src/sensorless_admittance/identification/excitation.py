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

import gc
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_vector, positive_real, readonly
from ..dynamics import RobotDynamics
from ..exceptions import ExcitationAborted, InvalidArgumentError, LogFileError, ParameterError
from ..hardware.interface import Drives, Reading, RobotInterface
from ..robot import RobotModel
from ..simulation.plant import Encoder, Plant
from .fit import _normalised_condition, _regressor

__all__ = [
    "ExcitationRecord",
    "ExcitationTrajectory",
    "excitation_trajectory",
    "record_excitation",
    "run_excitation",
]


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


def _checked_trajectory(model: RobotModel, trajectory: ExcitationTrajectory, dt: float) -> None:
    """Refuse a trajectory that leaves the model's position or velocity limits."""
    t = np.arange(int(round(trajectory.duration / dt)) + 1) * dt
    q, v, _ = trajectory.sample(t)
    names = model.joint_names_by_coordinate
    lower, upper, vlim = model.lower_limits, model.upper_limits, model.velocity_limits
    out = np.flatnonzero(np.any((q < lower) | (q > upper), axis=0))
    if out.size:
        raise ParameterError(
            "trajectory", f"positions beyond the limits of {', '.join(names[j] for j in out)}",
            "one within the model's limits (excitation_trajectory makes one)",
        )  # fmt: skip
    fast = np.flatnonzero(np.any(np.abs(v) > np.where(vlim > 0, vlim, np.inf), axis=0))
    if fast.size:
        raise ParameterError(
            "trajectory", f"velocities beyond the limits of {', '.join(names[j] for j in fast)}",
            "one within the model's velocity limits (excitation_trajectory makes one)",
        )  # fmt: skip


def _on_grid(t: np.ndarray, q: np.ndarray, tau: np.ndarray, dt: float) -> ExcitationRecord:
    """The samples on the nominal period's grid: positions interpolated, torques held.

    A missed period (a robot's clock that skips) leaves a gap; the torque sent before
    it was applied over it. Where every period is nominal this is the record as taken.
    """
    grid = np.arange(int(math.floor(t[-1] / dt + 1e-6)) + 1) * dt
    if grid.size == t.size and np.allclose(grid, t, rtol=0.0, atol=1e-6 * dt):
        return ExcitationRecord(grid, q, tau)
    qg = np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])
    held = np.clip(np.searchsorted(t, grid + 1e-6 * dt, side="right") - 1, 0, t.size - 1)
    return ExcitationRecord(grid, qg, tau[held])


def run_excitation(
    robot: RobotInterface,
    model: RobotModel,
    trajectory: ExcitationTrajectory,
    *,
    stiffness: float = 400.0,
    damping: float = 40.0,
    inertia_floor: float = 0.05,
    approach_speed: float = 0.2,
    tracking_limit: float = 0.1,
    torque_rate_limit: float | None = 1000.0,
) -> ExcitationRecord:
    r"""Follow ``trajectory`` on a robot through its interface and record it for identification.

    The robot is any :class:`~sensorless_admittance.hardware.RobotInterface`: a
    :class:`~sensorless_admittance.simulation.SimulatedRobot` on the library's
    plant or on MuJoCo, a :class:`~sensorless_admittance.hardware.Franka`. From
    where the arm is, a quintic in joint space takes it to the trajectory's
    start at rest (each joint at most ``approach_speed``); the trajectory then
    starts and ends at rest (its window). The tracker is a joint-space computed
    torque on ``model``,

    .. math:: \tau = M (\ddot q_d + K_p e + K_d \dot e) + F (K_p e + K_d \dot e)
              + C \dot q + G, \qquad e = q_d - q

    with the velocity from filtered differences of the positions read, and
    ``F = inertia_floor · I``: a model without the rotor inertia and friction of
    a geared arm's light wrist joints (which it has not been identified for yet)
    would otherwise give them too little stiffness to follow. Torques are held
    within the model's effort limits and the rate limit.

    The run stops the robot, brakes it to rest on its measured velocity where
    the readings allow (0.5 s at most) and raises :class:`ExcitationAborted`
    with the samples so far when a joint falls more than ``tracking_limit``
    behind, leaves its position or velocity limits, a reading is not finite, a
    period lasts more than three nominal ones, or the robot itself fails.

    Returns:
        The excitation's samples from its start (the approach is not kept), on
        the robot's nominal period: positions as read, the torque the joints
        received over each period (what the drives add included). A missed period
        is filled with positions interpolated and the torque held, as the robot
        held it.

    Raises:
        ParameterError: A trajectory beyond the model's limits, or bad gains.
        LimitError: The arm starts beyond its position limits.
        ExcitationAborted: The run was stopped (see above).
    """
    if not isinstance(robot, RobotInterface):
        raise InvalidArgumentError("robot", "a RobotInterface", robot)
    if not isinstance(model, RobotModel):
        raise InvalidArgumentError("model", "a RobotModel", model)
    if not isinstance(trajectory, ExcitationTrajectory):
        raise InvalidArgumentError("trajectory", "an ExcitationTrajectory", trajectory)
    n = model.nv
    if trajectory.q0.shape != (n,):
        raise ParameterError("trajectory", trajectory.q0.shape, f"one for {n} joints")
    kp, kd = positive_real(stiffness, "stiffness"), positive_real(damping, "damping")
    floor = positive_real(inertia_floor, "inertia_floor", allow_zero=True)
    speed = positive_real(approach_speed, "approach_speed")
    limit = positive_real(tracking_limit, "tracking_limit")
    dt = robot.dt
    change = np.inf if torque_rate_limit is None else (
        positive_real(torque_rate_limit, "torque_rate_limit") * dt
    )  # fmt: skip
    _checked_trajectory(model, trajectory, dt)
    dyn = RobotDynamics(model)
    collecting = gc.isenabled()  # off during the loop, as in sa.run (a collection is a stall)
    gc.collect()
    gc.disable()
    try:
        return _excite(robot, model, trajectory, dyn, kp, kd, floor, speed, limit, change)
    finally:
        if collecting:
            gc.enable()


def _excite(robot: RobotInterface, model: RobotModel, trajectory: ExcitationTrajectory,
            dyn: RobotDynamics, kp: float, kd: float, floor: float, speed: float, limit: float,
            change: float) -> ExcitationRecord:  # fmt: skip
    """:func:`run_excitation`'s loop, its arguments checked."""
    n, dt = model.nv, robot.dt
    effort = model.effort_limits
    lower, upper = model.lower_limits, model.upper_limits
    vlim = np.where(model.velocity_limits > 0, model.velocity_limits, np.inf)
    bare = robot.drives is Drives.NOTHING
    capacity = 2 * int(math.ceil(trajectory.duration / dt)) + 4  # periods down to half
    t_log, q_log, tau_log = np.empty(capacity), np.empty((capacity, n)), np.empty((capacity, n))
    k = 0  # samples recorded
    tau = np.zeros(n)
    v_est = np.zeros(n)
    s = -math.inf  # the excitation's time

    def law(out: np.ndarray, q: np.ndarray, q_d: Any, v_d: Any, a_d: Any, first: bool) -> None:
        """The tracker's torque into ``out``, in the limits (the rate limit after the first)."""
        st = dyn.compute(q, v_est.copy())  # the state keeps (and freezes) its inputs
        fb = kp * (q_d - q) + kd * (v_d - v_est)
        target = st.nle + st.M @ (a_d + fb) + floor * fb
        if first:
            out[:] = target
        else:
            out += np.clip(target - out, -change, change)
        np.clip(out, -effort, effort, out=out)

    def record() -> ExcitationRecord | None:
        return None if k < 3 else _on_grid(t_log[:k], q_log[:k], tau_log[:k], dt)

    def abort(reason: str, reading: Reading | None) -> ExcitationAborted:
        # brake to rest where the arm is, on what it measures (not on a reading that cannot
        # be trusted): the tracker's law with that pose held
        if reading is not None:
            try:
                q_prev, last, brake = reading.q, reading.time, tau.copy()
                hold = reading.q.copy()
                for i in range(int(0.5 / dt)):
                    if i > 10 and np.abs(v_est).max() < 0.02:
                        break
                    law(brake, q_prev, hold, 0.0, 0.0, False)
                    robot.write(brake if bare else brake - robot.added(reading))
                    reading = robot.read()
                    if not np.all(np.isfinite(reading.q)):
                        break
                    h = max(reading.time - last, dt)
                    v_est[:] += 0.3 * ((reading.q - q_prev) / h - v_est)
                    q_prev, last = reading.q, reading.time
            except Exception:  # the stop below is what matters now
                pass
        try:
            robot.stop()
        except Exception as exc:  # said, not lost: the abort's reason comes first
            reason = f"{reason} (and stopping the robot failed: {exc})"
        return ExcitationAborted(reason, s, record())

    try:
        reading = robot.start()
    except BaseException:
        robot.stop()
        raise
    try:
        q_start = model.check_within_limits(reading.q, name="the arm's joint positions")
    except BaseException:
        robot.stop()
        raise
    delta = trajectory.q0 - q_start
    approach = 1.875 * float(np.abs(delta).max()) / speed  # the quintic's peak: 1.875 Δ / T
    # whole periods: the excitation's samples fall on the robot's clock's grid
    approach = 0.0 if approach < 10 * dt else math.ceil(approach / dt) * dt
    t0 = last = reading.time
    q_prev = reading.q.copy()
    first = True
    try:
        while True:
            q = reading.q
            if not np.all(np.isfinite(q)):
                raise abort("a joint position read is not finite", None)
            period = reading.time - last
            if not first:
                if period > 3.5 * dt or period <= 0.0:
                    raise abort(f"a period of {1e3 * period:.1f} ms (nominal "
                                f"{1e3 * dt:g} ms)", reading)  # fmt: skip
                v_est += 0.3 * ((q - q_prev) / period - v_est)
            q_prev[:], last = q, reading.time
            t = reading.time - t0
            s = t - approach
            on = round(s / dt) * dt  # (a clock far from 0 leaves s a rounding off the grid)
            if abs(s - on) < 1e-6 * dt:
                s = on
            if s < 0.0:  # the approach: a quintic from where the arm was
                x, xd, xdd = (float(z[0]) for z in _smoothstep(np.array([t / approach])))
                q_d = q_start + x * delta
                v_d, a_d = (xd / approach) * delta, (xdd / approach**2) * delta
            elif s > trajectory.duration + 0.5 * dt:
                break
            else:
                q_d, v_d, a_d = trajectory(min(s, trajectory.duration))
            names = model.joint_names_by_coordinate
            err = q_d - q
            worst = int(np.argmax(np.abs(err)))
            if abs(err[worst]) > limit:
                raise abort(f"{names[worst]} is {abs(err[worst]):.3f} rad off the trajectory "
                            f"(tracking_limit {limit:g})", reading)  # fmt: skip
            out = np.flatnonzero((q < lower) | (q > upper))
            if out.size:
                raise abort(f"{names[out[0]]} at {q[out[0]]:+.4f} is beyond its limits", reading)
            fast = np.flatnonzero(np.abs(v_est) > vlim)
            if fast.size:
                raise abort(f"{names[fast[0]]} at {v_est[fast[0]]:+.3f} rad/s is past its "
                            "velocity limit", reading)  # fmt: skip
            law(tau, q, q_d, v_d, a_d, first)
            first = False
            robot.write(tau if bare else tau - robot.added(reading))
            if s >= 0.0:
                if k == capacity:
                    raise abort("the robot's periods are shorter than half its nominal one",
                                reading)  # fmt: skip
                t_log[k], q_log[k], tau_log[k] = s, q, tau
                k += 1
            reading = robot.read()
    except ExcitationAborted:
        raise
    except BaseException as exc:
        robot.stop()
        if isinstance(exc, Exception):
            raise ExcitationAborted(f"the robot failed: {exc}", s, record()) from exc
        raise
    robot.stop()
    rec = record()
    if rec is None:
        raise ExcitationAborted("the robot gave no samples of the excitation", s, None)
    return rec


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

    :func:`run_excitation` on a :class:`~sensorless_admittance.simulation.SimulatedRobot`
    of ``plant`` started at the trajectory's start (no rate limit). ``plant`` is the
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
    from ..simulation.simulated_robot import SimulatedRobot  # (it imports the plant's module)

    dt = positive_real(dt, "dt")
    if plant.nv != model.nv:
        raise ParameterError("plant", plant, f"a model with nv={model.nv}")
    sim = SimulatedRobot(Plant(plant), dt, trajectory.q0, substeps=substeps, encoder=encoder)
    return run_excitation(sim, model, trajectory, stiffness=stiffness, damping=damping,
                          torque_rate_limit=None)  # fmt: skip
