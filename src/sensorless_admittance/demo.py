"""The contact demo: free motion, contact with a table, a side push, release.

Shared by ``examples/panda_admittance.py`` and the ``sensorless-admittance
simulate`` command, for any robot. Phases, as fractions of the duration
(6 s by default):

======================  ==========  =============================================
phase                   share       what happens
======================  ==========  =============================================
hold                    0 – 8 %     stand still at the start pose
free motion             8 – 25 %    move 5 cm sideways and 5 cm down, no contact
approach                25 – 38 %   move down through the table surface (4 cm
                                    below), stopping 1 cm under it
contact                 38 – 50 %   rest on the table: ``p_c − p_d = K_d⁻¹ F``
push                    50 – 70 %   a scripted push from the side
contact again           70 – 78 %   rest on the table
release                 78 – 92 %   move back up 6 cm, leaving the table
hold                    92 – 100 %  stand still in free space
======================  ==========  =============================================

The controller sees joint positions only; the true contact force is known to
the simulator and logged for comparison.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .controller import AdmittanceController
from .environments import ScriptedPush, SpringDamperPlane
from .exceptions import OptionalDependencyError, ParameterError, ViewerError
from .simulator import SimulationLog, Simulator

PHASES = {
    "hold": (0.0, 0.08),
    "free motion": (0.08, 0.25),
    "approach": (0.25, 0.38),
    "contact": (0.38, 0.50),
    "push": (0.50, 0.70),
    "contact again": (0.70, 0.78),
    "release": (0.78, 0.92),
    "hold free": (0.92, 1.0),
}


def _min_jerk(s: float) -> tuple[float, float, float]:
    """Position, velocity and acceleration of the 0→1 minimum-jerk profile at ``s``."""
    s = min(max(s, 0.0), 1.0)
    return (
        10 * s**3 - 15 * s**4 + 6 * s**5,
        30 * s**2 - 60 * s**3 + 30 * s**4,
        60 * s - 180 * s**2 + 120 * s**3,
    )


@dataclass
class Waypoints:
    """A piecewise minimum-jerk path through positions, holding between segments.

    Attributes:
        segments: ``(t0, t1, start, end)`` per move [s, s, m, m].
        start: Position before the first move [m].
    """

    start: np.ndarray
    segments: list[tuple[float, float, np.ndarray, np.ndarray]] = field(default_factory=list)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at ``t``."""
        pos, vel, acc = self.start, np.zeros(3), np.zeros(3)
        for t0, t1, a, b in self.segments:
            if t < t0:
                break
            s, ds, dds = _min_jerk((t - t0) / (t1 - t0))
            T = t1 - t0
            if t <= t1:
                return a + (b - a) * s, (b - a) * ds / T, (b - a) * dds / T**2
            pos = b
        return pos.copy(), vel, acc


@dataclass
class ContactDemo:
    """Everything the demo needs, built by :func:`contact_demo`.

    Attributes:
        simulator: Simulator with the table and the push.
        q0: Start configuration.
        duration: Run length [s].
        path: Reference path of the end effector.
        table: The table plane.
        push: The side push.
        normal_axis: Task index of the table normal (for the summary).
        push_axis: Task index of the push direction, or ``None``.
    """

    simulator: Simulator
    q0: np.ndarray
    duration: float
    path: Waypoints
    table: SpringDamperPlane
    push: ScriptedPush | None
    normal_axis: int
    push_axis: int | None

    @property
    def controller(self) -> AdmittanceController:
        """The controller under test."""
        return self.simulator.controller

    def phase(self, name: str) -> tuple[float, float]:
        """Start and end time of a phase [s]."""
        a, b = PHASES[name]
        return a * self.duration, b * self.duration

    def reference(self, t: float) -> dict:
        """Keyword arguments of ``set_reference`` at time ``t``."""
        pos, vel, acc = self.path(t)
        rows = self.controller.robot.task_rows
        v6, a6 = np.zeros(6), np.zeros(6)
        v6[:3], a6[:3] = vel, acc
        return {"position": pos, "velocity": v6[rows], "acceleration": a6[rows]}

    def run(
        self, callback: Callable | None = None, progress: Callable | None = None
    ) -> SimulationLog:
        """Run the demo."""
        return self.simulator.run(
            self.duration, self.q0, reference=self.reference, callback=callback, progress=progress
        )


def contact_demo(
    controller: AdmittanceController,
    q0: np.ndarray,
    *,
    duration: float = 6.0,
    table_stiffness: float = 5000.0,
    table_damping: float = 50.0,
    push_force: float = 10.0,
    **sim_kwargs,
) -> ContactDemo:
    """Build the contact demo for any robot and controller.

    The table normal is world +z when ``z`` is a task axis, else the first
    linear task axis; the push acts along the next linear task axis.

    Args:
        controller: The controller (its robot defines the task axes).
        q0: Start configuration.
        duration: Run length [s].
        table_stiffness: Contact stiffness of the table [N/m].
        table_damping: Contact damping of the table [N·s/m].
        push_force: Peak side push [N].
        **sim_kwargs: Passed to :class:`Simulator` (noise, plant_dt, ...).
    """
    robot = controller.robot
    lin = [a for a in robot.axes if a in ("x", "y", "z")]
    if not lin:
        raise ParameterError(
            "axes", robot.axes, "including at least one linear axis for the contact demo"
        )
    normal_name = "z" if "z" in lin else lin[0]
    side_names = [a for a in ("y", "x", "z") if a in lin and a != normal_name]
    unit = {a: np.eye(3)[i] for i, a in enumerate(("x", "y", "z"))}
    normal = unit[normal_name]
    side = unit[side_names[0]] if side_names else None

    p0 = robot.compute(q0, np.zeros(robot.nv)).position
    f = {name: (a * duration, b * duration) for name, (a, b) in PHASES.items()}
    p_free = p0 - 0.05 * normal + (0.05 * side if side is not None else 0.0)
    surface = p_free - 0.04 * normal
    p_contact = surface - 0.01 * normal
    p_up = p_contact + 0.06 * normal
    path = Waypoints(
        p0.copy(),
        [
            (*f["free motion"], p0, p_free),
            (*f["approach"], p_free, p_contact),
            (*f["release"], p_contact, p_up),
        ],
    )
    table = SpringDamperPlane(surface, normal, table_stiffness, table_damping)
    push = None
    env = table
    if side is not None:
        t0, t1 = f["push"]
        ramp = 0.15 * (t1 - t0)
        push = ScriptedPush.trapezoid(push_force * side, t0, ramp, (t1 - t0) - 2 * ramp, ramp)
        env = table + push
    sim = Simulator(controller, env, **sim_kwargs)
    axes = list(robot.axes)
    return ContactDemo(
        sim,
        np.array(q0, float),
        float(duration),
        path,
        table,
        push,
        axes.index(normal_name),
        axes.index(side_names[0]) if side_names else None,
    )


@dataclass(frozen=True)
class DemoSummary:
    """The numbers the demo prints.

    Attributes:
        force_error_free: RMS ``|F̂ − F|`` in free motion [N].
        force_error_contact: RMS ``|F̂ − F|`` at rest on the table [N].
        force_error_push: RMS ``|F̂ − F|`` during the push [N].
        contact_force: True normal force at rest on the table [N].
        displacement: ``p_c − p_d`` along the normal at rest [m].
        expected_displacement: ``F / K_d`` along the normal at rest [m].
        push_displacement: ``p_c − p_d`` along the push at its plateau [m].
        expected_push_displacement: ``F_push / K_d`` [m].
        orientation_error: Largest angle between actual and reference orientation [rad].
        peak_torque: Largest ``|u|`` [N·m].
        effort_ratio: Largest ``|u_j| / effort limit_j`` over joints and time [-].
        limit_margin: Smallest distance of any joint to its position limits [rad].
        step_time: Median controller step [s].
    """

    force_error_free: float
    force_error_contact: float
    force_error_push: float
    contact_force: float
    displacement: float
    expected_displacement: float
    push_displacement: float
    expected_push_displacement: float
    orientation_error: float
    peak_torque: float
    effort_ratio: float
    limit_margin: float
    step_time: float

    def table(self) -> str:
        """Plain-text table."""

        def rel(a, b):
            return f"{100 * (a - b) / b:+.2f} %" if abs(b) > 0 else "n/a"

        e_n, x_n = self.displacement, self.expected_displacement
        e_p, x_p = self.push_displacement, self.expected_push_displacement

        rows = [
            ("force-estimate error, free motion (RMS)", f"{self.force_error_free:.3f} N"),
            ("force-estimate error, resting in contact (RMS)", f"{self.force_error_contact:.3f} N"),
            ("force-estimate error, during the push (RMS)", f"{self.force_error_push:.3f} N"),
            ("contact force at rest (true)", f"{self.contact_force:.3f} N"),
            ("displacement p_c - p_d along the normal", f"{self.displacement * 1e3:.3f} mm"),
            (
                "  F/K expected",
                f"{x_n * 1e3:.3f} mm ({rel(e_n, x_n)})",
            ),
            ("displacement along the push (plateau)", f"{self.push_displacement * 1e3:.3f} mm"),
            (
                "  F/K expected",
                f"{x_p * 1e3:.3f} mm ({rel(e_p, x_p)})",
            ),
            ("orientation error (max)", f"{self.orientation_error * 1e3:.3f} mrad"),
            ("peak |torque|", f"{self.peak_torque:.2f} N·m"),
            ("  largest fraction of a joint's effort limit", f"{100 * self.effort_ratio:.1f} %"),
            ("closest approach to a joint position limit", f"{self.limit_margin:.3f} rad"),
            ("compute time per control step (median)", f"{self.step_time * 1e6:.1f} us"),
        ]
        width = max(len(r[0]) for r in rows)
        return "\n".join(f"{a:<{width}}  {b}" for a, b in rows)


def _window(log: SimulationLog, t0: float, t1: float) -> np.ndarray:
    return (log.t >= t0) & (log.t < t1)


def summarize(demo: ContactDemo, log: SimulationLog) -> DemoSummary:
    """Compute the demo's summary numbers from its log."""
    err = np.linalg.norm(log.wrench_est - log.wrench_task, axis=1)
    robot = demo.controller.robot
    stiff = np.diag(demo.controller.admittance.stiffness)

    def rms(mask):
        return float(np.sqrt(np.mean(err[mask] ** 2))) if mask.any() else float("nan")

    free = _window(log, *demo.phase("free motion")) | _window(log, *demo.phase("hold free"))
    free &= np.linalg.norm(log.wrench[:, :3], axis=1) == 0.0
    c0, c1 = demo.phase("contact")
    rest = _window(log, c0 + 0.6 * (c1 - c0), c1)  # the last 40 % of the contact phase
    p0, p1 = demo.phase("push")
    plateau = _window(log, p0 + 0.3 * (p1 - p0), p1 - 0.3 * (p1 - p0))
    n_ax, s_ax = demo.normal_axis, demo.push_axis
    disp = log.displacement
    f_task = log.wrench_task
    if rest.any():
        f_rest = float(np.mean(f_task[rest, n_ax]))
        e_rest = float(np.mean(disp[rest, n_ax]))
    else:
        f_rest = e_rest = float("nan")
    if s_ax is not None and plateau.any():
        e_push = float(np.mean(disp[plateau, s_ax]))
        f_push = float(np.mean(f_task[plateau, s_ax]))
    else:
        e_push = f_push = float("nan")
    return DemoSummary(
        force_error_free=rms(free),
        force_error_contact=rms(rest),
        force_error_push=rms(_window(log, p0, p1)),
        contact_force=f_rest,
        displacement=e_rest,
        expected_displacement=f_rest / stiff[n_ax],
        push_displacement=e_push,
        expected_push_displacement=f_push / stiff[s_ax] if s_ax is not None else float("nan"),
        orientation_error=float(log.orientation_error().max()),
        peak_torque=float(np.abs(log.tau).max()),
        effort_ratio=float((np.abs(log.tau) / robot.effort_limits).max()),
        limit_margin=float(
            np.minimum(log.q - robot.lower_limits, robot.upper_limits - log.q).min()
        ),
        step_time=float(np.median(log.step_time[1:])),
    )


class ProgressBar:
    """A text progress bar on stderr that appears only once a run takes a while.

    Args:
        label: Text before the bar.
        delay: Seconds before the bar first shows [s].
        stream: Where to draw (default ``sys.stderr``).
    """

    def __init__(self, label: str = "simulating", delay: float = 1.5, stream=None):
        self.label = label
        self.delay = delay
        self.stream = stream if stream is not None else sys.stderr
        self._t0 = time.monotonic()
        self._shown = False
        self._done = False
        self._next_line = 0.25
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, fraction: float) -> None:
        """Update with the fraction done (0 to 1)."""
        if self._done or (not self._shown and time.monotonic() - self._t0 < self.delay):
            return
        if not self._shown and fraction >= 1.0:
            return  # finished before it was worth showing
        self._shown = True
        if self._tty:
            n = int(30 * fraction)
            self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {100 * fraction:5.1f} %")
            if fraction >= 1.0:
                self.stream.write("\n")
        elif fraction >= self._next_line or fraction >= 1.0:  # a log file gets a few lines
            self.stream.write(f"{self.label}: {100 * fraction:.0f} %\n")
            self._next_line = (int(fraction * 4) + 1) / 4
        self._done = fraction >= 1.0
        self.stream.flush()


class RateLimiter:
    """Sleeps so that calls happen no faster than simulated time.

    Args:
        speed: Simulated seconds per wall-clock second (1 = real time).
    """

    def __init__(self, speed: float = 1.0):
        self.speed = float(speed)
        self._start: float | None = None

    def wait_until(self, t_sim: float) -> None:
        """Block until wall-clock time has caught up with ``t_sim``."""
        now = time.monotonic()
        if self._start is None:
            self._start = now - t_sim / self.speed
        delay = self._start + t_sim / self.speed - now
        if delay > 0:
            time.sleep(delay)


def write_outputs(
    demo: ContactDemo,
    log: SimulationLog,
    out: Path,
    *,
    plots: bool = True,
    replay: bool = True,
    title: str = "sensorless admittance",
    label: str | None = None,
) -> list[Path]:
    """Write the log, the plots and the replay page into ``out``; return the paths."""
    out.mkdir(parents=True, exist_ok=True)
    written = [log.save(out / "log.npz")]
    label = label or log.info.get("observer", "estimate")
    if plots:
        from . import plotting

        logs = {label: log}
        written.append(plotting.plot_forces(logs, out / "forces.png"))
        written.append(plotting.plot_positions(logs, out / "positions.png"))
        written.append(plotting.plot_torques(logs, out / "torques.png"))
        written.append(plotting.plot_velocity_error(logs, out / "velocity_error.png"))
    if replay:
        try:
            from .viewer import Viewer

            viewer = Viewer(demo.controller.robot)
        except (OptionalDependencyError, ViewerError) as exc:
            print(f"replay.html not written: {exc}", file=sys.stderr)
            return written
        with viewer:
            written.append(
                viewer.export_replay(
                    log,
                    out / "replay.html",
                    environment=demo.simulator.plant.environment,
                    title=title,
                    notes=[f"observer: {label}"],
                )
            )
    return written


def live_callback(viewer, demo: ContactDemo, fps: float = 30.0, speed: float = 1.0) -> Callable:
    """A simulator callback that shows the run in ``viewer`` at real-time pace."""
    limiter = RateLimiter(speed)
    period = 1.0 / fps
    state = {"next": 0.0}
    rows = list(demo.controller.robot.task_rows)

    def callback(t, q, wrench, controller):
        if t + 1e-12 < state["next"]:
            return
        state["next"] = t + period
        f_est = np.zeros(6)
        f_est[rows] = controller.estimate.wrench
        limiter.wait_until(t)
        viewer.display(
            q,
            force_true=wrench[:3],
            force_est=f_est[:3],
            reference=controller.reference.position,
            commanded=controller.commanded.position,
        )

    return callback
