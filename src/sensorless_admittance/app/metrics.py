"""The numbers of a run: a step-response summary, a contact summary, and their tables.

Both summaries are frozen dataclasses computed from a
:class:`~sensorless_admittance.SimulationLog`; both print through
:func:`format_table` (one row per run) or :func:`format_column` (one run).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from ..simulation import SimulationLog
from ..status import Status
from .scenarios import Scenario


def _rms(values: np.ndarray) -> float:
    """Root mean square (``nan`` for no samples)."""
    return float(np.sqrt(np.mean(values**2))) if values.size else float("nan")


def _effort_ratio(tau: np.ndarray, effort: np.ndarray) -> float:
    """Largest ``|τ_j| / effort_j`` over the joints with a positive limit (``nan``: none)."""
    limited = effort > 0
    if not limited.any():
        return float("nan")
    return float((np.abs(tau[:, limited]) / effort[limited]).max())


def format_column(rows: Sequence[tuple[str, str]]) -> str:
    """Two aligned text columns: label, value."""
    width = max(len(label) for label, _ in rows)
    return "\n".join(f"{label:<{width}}  {value}" for label, value in rows)


@dataclass(frozen=True)
class StepMetrics:
    """How a run responded to a step in the contact force at ``t_step``.

    Attributes:
        rms_force_error: RMS over axes and time of ``F̂ − F`` in the window
            after the step [N].
        steady_force_error: ``|F̂ − F| / |F|`` averaged over the last 10 % of
            the run [-].
        settling_time: Time after the step until ``|F̂ − F|`` stays within
            2 % of ``|F|`` [s] (``nan`` if it never does).
        peak_torque: Largest ``|u|`` over joints after the step [N·m].
        peak_torque_change: Largest ``|u − u(t_step⁻)|`` after the step [N·m].
        rms_velocity_error: RMS of ``x̂2 − q̇`` over the whole run [rad/s].
        steady_displacement_error: ``|(x_c − x_d) − K_d⁻¹F| / |K_d⁻¹F|`` at the end [-].
        steady_tracking_error: ``max |p − p_c|`` over the last 10 % [m].
        peak_tracking_error: ``max |p − p_c|`` after the step [m] (linear axes).
        step_time: Median wall-clock time of one controller step [s].
    """

    rms_force_error: float
    steady_force_error: float
    settling_time: float
    peak_torque: float
    peak_torque_change: float
    rms_velocity_error: float
    steady_displacement_error: float
    steady_tracking_error: float
    peak_tracking_error: float
    step_time: float


def step_metrics(
    log: SimulationLog, t_step: float, stiffness: ArrayLike, window: float = 0.1
) -> StepMetrics:
    """Compute :class:`StepMetrics` for a run with a force step at ``t_step``.

    Args:
        log: The run.
        t_step: Time of the force step [s].
        stiffness: ``K_d`` of the run (m x m), for the expected displacement.
        window: Length of the transient window after the step [s].
    """
    f_true, f_est = log.wrench_task, log.wrench_est
    err = np.linalg.norm(f_est - f_true, axis=1)
    after = log.mask(t_step)
    trans = log.mask(t_step, t_step + window)
    n_tail = max(1, len(log.t) // 10)
    f_final = f_true[-1]
    scale = float(np.linalg.norm(f_final)) or 1.0
    outside = np.nonzero(after & (err > 0.02 * scale))[0]
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == len(log.t) - 1:
        settling = float("nan")
    else:
        settling = float(log.t[outside[-1] + 1] - t_step)
    pre = np.nonzero(log.t < t_step)[0]
    tau_pre = log.tau[pre[-1]] if pre.size else log.tau[0]
    expected = np.linalg.solve(np.asarray(stiffness, float), f_final)
    disp_err = np.linalg.norm(log.displacement[-1] - expected) / (np.linalg.norm(expected) or 1.0)
    lin = log.task.rows[log.task.linear]
    track = np.abs(log.position[-n_tail:, lin] - log.commanded_position[-n_tail:, lin]).max()
    peak_track = np.linalg.norm(
        log.position[after][:, lin] - log.commanded_position[after][:, lin], axis=1
    ).max()
    return StepMetrics(
        rms_force_error=_rms(f_est[trans] - f_true[trans]),
        steady_force_error=float(np.mean(err[-n_tail:]) / scale),
        settling_time=settling,
        peak_torque=float(np.abs(log.tau[after]).max()),
        peak_torque_change=float(np.abs(log.tau[after] - tau_pre).max()),
        rms_velocity_error=_rms(log.v_est - log.v),
        steady_displacement_error=float(disp_err),
        steady_tracking_error=float(track),
        peak_tracking_error=float(peak_track),
        step_time=float(np.median(log.step_time[1:])),
    )


_COLUMNS = {
    "rms_force_error": ("RMS F err 0.1s [N]", 1.0, "{:.3f}"),
    "steady_force_error": ("ss F err [%]", 100.0, "{:.4f}"),
    "settling_time": ("settle 2% [ms]", 1000.0, "{:.1f}"),
    "peak_torque": ("peak |u| [Nm]", 1.0, "{:.3f}"),
    "peak_torque_change": ("peak |du| [Nm]", 1.0, "{:.3f}"),
    "rms_velocity_error": ("RMS v err [rad/s]", 1.0, "{:.4f}"),
    "steady_displacement_error": ("disp vs F/K [%]", 100.0, "{:.4f}"),
    "steady_tracking_error": ("ss |p-pc| [mm]", 1000.0, "{:.1e}"),
    "peak_tracking_error": ("peak |p-pc| [mm]", 1000.0, "{:.3f}"),
    "step_time": ("step [us]", 1e6, "{:.1f}"),
}


def format_table(rows: Sequence[tuple[str, StepMetrics]]) -> str:
    """A fixed-width text table with one row per named run."""
    names = [f.name for f in fields(StepMetrics)]
    header = ["observer"] + [_COLUMNS[n][0] for n in names]
    body = [
        [label] + [_COLUMNS[n][2].format(getattr(m, n) * _COLUMNS[n][1]) for n in names]
        for label, m in rows
    ]
    widths = [max(len(r[i]) for r in [header, *body]) for i in range(len(header))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in [header, *body]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


@dataclass(frozen=True)
class ContactSummary:
    """How a run of the contact demo went: the numbers it prints.

    Attributes:
        force_error_free: RMS ``|F̂ − F|`` in free motion [N].
        force_error_contact: RMS ``|F̂ − F|`` at rest on the table [N].
        force_error_push: RMS ``|F̂ − F|`` during the push [N].
        contact_force: True normal force at rest on the table [N].
        displacement: ``p_c − p_d`` along the normal at rest [m].
        expected_displacement: ``F / K_d`` along the normal at rest [m].
        push_displacement: ``p_c − p_d`` along the push at its plateau [m].
        expected_push_displacement: ``F_push / K_d`` [m].
        admitted_push_displacement: What the admittance itself makes of the true push
            at the plateau, ``M ë + s(t) C ė + K e = F(t)`` with the damping factor
            ``s(t)`` the run used [m]: where the contact-stability mechanism raised
            the damping, the plateau falls short of ``F/K`` by design.
        push_damping_scale: The largest damping factor during the push [-].
        orientation_error: Largest angle between actual and reference orientation over
            the controlled rotation axes [rad] (``nan`` when none is controlled).
        peak_torque: Largest ``|u|`` [N·m].
        effort_ratio: Largest ``|u_j| / effort limit_j`` over time and the joints that
            have a limit [-] (``nan`` when none has).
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
    admitted_push_displacement: float
    push_damping_scale: float
    orientation_error: float
    peak_torque: float
    effort_ratio: float
    limit_margin: float
    step_time: float

    def table(self) -> str:
        """Plain-text table."""

        def rel(a: float, b: float) -> str:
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
        ]
        if self.push_damping_scale > 1.0 + 1e-9:
            a_p = self.admitted_push_displacement
            rows.append((
                f"  the admittance's own response (damping raised x{self.push_damping_scale:.2f})",
                f"{a_p * 1e3:.3f} mm ({rel(e_p, a_p)})",
            ))  # fmt: skip
        if not np.isnan(self.orientation_error):
            rows.append(("orientation error (max)", f"{self.orientation_error * 1e3:.3f} mrad"))
        rows += [
            ("peak |torque|", f"{self.peak_torque:.2f} N·m"),
            (
                "  largest fraction of a joint's effort limit",
                "n/a (no effort limits)"
                if np.isnan(self.effort_ratio)
                else f"{100 * self.effort_ratio:.1f} %",
            ),
            ("closest approach to a joint position limit", f"{self.limit_margin:.3f} rad"),
            ("compute time per control step (median)", f"{self.step_time * 1e6:.1f} us"),
        ]
        return format_column(rows)


def contact_summary(scenario: Scenario, log: SimulationLog) -> ContactSummary:
    """The contact demo's summary numbers from its log."""
    err = np.linalg.norm(log.wrench_est - log.wrench_task, axis=1)
    robot = scenario.robot
    stiff = np.diag(scenario.controller.admittance.stiffness)

    def rms(mask: np.ndarray) -> float:
        return _rms(err[mask])

    free = log.mask(*scenario.phase("free motion")) | log.mask(*scenario.phase("hold free"))
    free &= np.linalg.norm(log.wrench[:, :3], axis=1) == 0.0
    c0, c1 = scenario.phase("contact")
    rest = log.mask(c0 + 0.6 * (c1 - c0), c1)  # the last 40 % of the contact phase
    p0, p1 = scenario.phase("push")
    plateau = log.mask(p0 + 0.3 * (p1 - p0), p1 - 0.3 * (p1 - p0))
    n_ax, s_ax = scenario.directions["normal"], scenario.directions.get("push")
    disp = log.displacement
    f_task = log.wrench_task
    if rest.any():
        f_rest = float(np.mean(f_task[rest, n_ax]))
        e_rest = float(np.mean(disp[rest, n_ax]))
    else:
        f_rest = e_rest = float("nan")
    admitted, scale = float("nan"), 1.0
    if s_ax is not None and plateau.any():
        e_push = float(np.mean(disp[plateau, s_ax]))
        f_push = float(np.mean(f_task[plateau, s_ax]))
        adm = scenario.controller.admittance
        response = _admitted(log.t, f_task[:, s_ax], log.damping_scale, adm.mass[s_ax, s_ax],
                             adm.damping[s_ax, s_ax], stiff[s_ax])  # fmt: skip
        admitted = float(np.mean(response[plateau]))
        scale = float(np.max(log.damping_scale[log.mask(p0, p1)]))
    else:
        e_push = f_push = float("nan")
    rotations = [a for a in robot.axes if a.startswith("r")]
    return ContactSummary(
        force_error_free=rms(free),
        force_error_contact=rms(rest),
        force_error_push=rms(log.mask(p0, p1)),
        contact_force=f_rest,
        displacement=e_rest,
        expected_displacement=f_rest / stiff[n_ax],
        push_displacement=e_push,
        expected_push_displacement=f_push / stiff[s_ax] if s_ax is not None else float("nan"),
        admitted_push_displacement=admitted,
        push_damping_scale=scale,
        orientation_error=_orientation_error(log, rotations) if rotations else float("nan"),
        peak_torque=float(np.abs(log.tau).max()),
        effort_ratio=_effort_ratio(log.tau, robot.effort_limits),
        limit_margin=float(
            np.minimum(log.q - robot.lower_limits, robot.upper_limits - log.q).min()
        ),
        step_time=float(np.median(log.step_time[1:])),
    )


def _admitted(t: np.ndarray, force: np.ndarray, scale: np.ndarray, mass: float,
              damping: float, stiffness: float) -> np.ndarray:  # fmt: skip
    """``e(t)`` of ``M ë + s(t) C ė + K e = F(t)`` from rest (semi-implicit Euler, log's steps)."""
    e = np.zeros_like(t)
    x, v = 0.0, 0.0
    for k in range(1, t.size):
        h = t[k] - t[k - 1]
        v += h * (force[k - 1] - scale[k - 1] * damping * v - stiffness * x) / mass
        x += h * v
        e[k] = x
    return e


def _orientation_error(log: SimulationLog, rotations: list[str]) -> float:
    """Largest rotation error about the controlled axes (world axes, as the task's) [rad]."""
    if len(rotations) == 3:
        return float(log.orientation_error().max())
    rel = np.einsum("nij,nkj->nik", log.rotation, log.reference_rotation)  # R Rrefᵀ (world)
    axis = np.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0],
                     rel[:, 1, 0] - rel[:, 0, 1]], axis=1)  # fmt: skip
    sin = np.linalg.norm(axis, axis=1) / 2.0
    angle = np.arctan2(sin, (np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0)
    unit = axis / np.maximum(2.0 * sin, 1e-300)[:, None]
    rows = ["rx", "ry", "rz"]
    about = unit[:, [rows.index(a) for a in rotations]] * angle[:, None]
    return float(np.linalg.norm(about, axis=1).max())


def contact_verdict(scenario: Scenario, log: SimulationLog) -> str | None:
    """Why a contact demo did not do what it is for, in one line, or ``None`` if it did.

    The hand must rest on the table (the reference goes 10 mm into it: at least
    a fifth of the ``K_d · 10 mm`` it then presses with), and the run must not
    have spent most of its steps at a joint limit or near a singularity.
    """
    stiff = np.diag(scenario.controller.admittance.stiffness)
    n_ax = scenario.directions["normal"]
    c0, c1 = scenario.phase("contact")
    rest = log.mask(c0 + 0.6 * (c1 - c0), c1)
    pressed = float(np.mean(np.abs(log.wrench_task[rest, n_ax]))) if rest.any() else 0.0
    expected = 0.01 * stiff[n_ax]
    problems = []
    if pressed < 0.2 * expected:
        problems.append(
            f"the hand never reached the table ({pressed:.2f} N at rest in contact, "
            f"about {expected:.1f} N expected)"
        )
    for flag, what in ((Status.JOINT_LIMIT, "at a joint limit"),
                       (Status.NEAR_SINGULAR, "near a singularity")):  # fmt: skip
        share = float(np.mean(log.flagged(flag)))
        if share > 0.5:
            problems.append(f"{100 * share:.0f} % of the steps {what}")
    if not problems:
        return None
    return (
        "the run did not do what the contact demo is for: "
        + "; ".join(problems)
        + ". Try a start configuration clear of the joint limits and singularities (--q0), "
        "with the table within reach below the hand"
    )
