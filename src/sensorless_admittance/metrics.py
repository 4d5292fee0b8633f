"""Performance numbers of a simulation log, and a plain-text table of them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from .simulator import SimulationLog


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
    log: SimulationLog, t_step: float, stiffness: np.ndarray, window: float = 0.1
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
    after = log.t >= t_step
    trans = after & (log.t < t_step + window)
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
    rows = log.task_rows
    lin = rows[rows < 3]
    track = np.abs(log.position[-n_tail:, lin] - log.commanded_position[-n_tail:, lin]).max()
    peak_track = np.linalg.norm(
        log.position[after][:, lin] - log.commanded_position[after][:, lin], axis=1
    ).max()
    return StepMetrics(
        rms_force_error=float(np.sqrt(np.mean((f_est[trans] - f_true[trans]) ** 2))),
        steady_force_error=float(np.mean(err[-n_tail:]) / scale),
        settling_time=settling,
        peak_torque=float(np.abs(log.tau[after]).max()),
        peak_torque_change=float(np.abs(log.tau[after] - tau_pre).max()),
        rms_velocity_error=float(np.sqrt(np.mean((log.v_est - log.v) ** 2))),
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
