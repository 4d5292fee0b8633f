"""Matplotlib figures of simulation logs.

Optional: ``pip install "sensorless-admittance[plots]"``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from ..exceptions import OptionalDependencyError
from ..simulation import SimulationLog
from ..status import Status


def _plt() -> ModuleType:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise OptionalDependencyError("matplotlib", "plots") from None
    return plt


_UNITS = {"x": "N", "y": "N", "z": "N", "rx": "N·m", "ry": "N·m", "rz": "N·m"}


def wrench_label(axis: str) -> str:
    """What a task wrench component is, in words and unit: ``force along x [N]``."""
    if axis.startswith("r"):
        return f"moment about {axis[1:]} [N·m]"
    return f"force along {axis} [N]"


_POS_UNITS = {"x": "m", "y": "m", "z": "m"}


Phases = Mapping[str, tuple[float, float]]
"""Named time intervals ``(t0, t1)`` [s] of a scenario, shaded on the plots."""


def _finish(
    fig: Any,
    axs: Any,
    title: str,
    legend_size: int = 8,
    ncol: int = 1,
    phases: Phases | None = None,
) -> None:
    """Grid, plain tick labels (no offset), phases shaded, legend, time label, title."""
    from matplotlib.ticker import ScalarFormatter

    for ax in axs[:, 0]:
        ax.grid(alpha=0.3)
        if isinstance(ax.yaxis.get_major_formatter(), ScalarFormatter):
            ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    if phases:
        for i, (name, (t0, t1)) in enumerate(phases.items()):
            for ax in axs[:, 0]:
                ax.axvspan(t0, t1, color="0.5", alpha=0.08 if i % 2 else 0.0, lw=0)
            axs[0, 0].text(
                (t0 + t1) / 2, 1.02, name, transform=axs[0, 0].get_xaxis_transform(),
                ha="center", va="bottom", fontsize=6, color="0.35",
            )  # fmt: skip
    axs[0, 0].legend(loc="best", fontsize=legend_size, ncol=ncol)
    axs[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)


def _joint_names(log: SimulationLog) -> list[str]:
    names = str(log.info.get("joint_names", "")).split(",")
    n = log.tau.shape[1]
    return names if len(names) == n and all(names) else [f"joint {j + 1}" for j in range(n)]


def _effort_limits(log: SimulationLog) -> np.ndarray | None:
    text = str(log.info.get("effort_limits", ""))
    try:
        values = np.array([float(x) for x in text.split(",")])
    except ValueError:
        return None
    return values if values.shape == (log.tau.shape[1],) else None


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def plot_forces(
    logs: Mapping[str, SimulationLog], path: str | Path, phases: Phases | None = None
) -> Path:
    """True vs estimated task wrench per axis, one line per run, and the estimate's error.

    A robot's log has no true wrench: its ``wrench`` is what the robot itself
    estimates, if anything (``info["wrench"]``), drawn as such, with no error.
    """
    plt = _plt()
    first = next(iter(logs.values()))
    m = len(first.axes)
    source = str(first.info.get("wrench", "true"))
    linear = [i for i, a in enumerate(first.axes) if not a.startswith("r")]
    angular = [i for i, a in enumerate(first.axes) if a.startswith("r")]
    named = ((linear, "force-estimate error [N]"), (angular, "moment-estimate error [N·m]"))
    kinds = [(rows, name) for rows, name in named if rows and source == "true"]
    rows = m + len(kinds)
    fig, axs = plt.subplots(rows, 1, figsize=(8, 2.2 * rows), sharex=True, squeeze=False)
    for i, ax_name in enumerate(first.axes):
        ax = axs[i, 0]
        ax.plot(first.t, first.wrench_task[:, i], "k--", lw=2, label=source)
        for label, log in logs.items():
            ax.plot(log.t, log.wrench_est[:, i], lw=1.2, label=label)
        ax.set_ylabel(wrench_label(ax_name), fontsize=8)
    for k, (cols, name) in enumerate(kinds):  # |estimate − true|, forces and moments apart
        ax = axs[m + k, 0]
        for label, log in logs.items():
            error = log.wrench_est[:, cols] - log.wrench_task[:, cols]
            ax.plot(log.t, np.linalg.norm(error, axis=1), lw=1.0, label=label)
        ax.set_ylabel(name, fontsize=8)
    title = (
        "Contact force: true vs estimated, and the error"
        if source == "true"
        else f"Contact force: estimated, and the {source}"
    )
    _finish(fig, axs, title, phases=phases)
    return _save(fig, Path(path))


def plot_positions(
    logs: Mapping[str, SimulationLog], path: str | Path, phases: Phases | None = None
) -> Path:
    """End-effector position vs commanded and reference, linear task axes."""
    plt = _plt()
    first = next(iter(logs.values()))
    lin = [(i, a) for i, a in enumerate(("x", "y", "z")) if a in first.axes]
    fig, axs = plt.subplots(len(lin), 1, figsize=(8, 2.4 * len(lin)), sharex=True, squeeze=False)
    for row, (i, a) in enumerate(lin):
        ax = axs[row, 0]
        ax.plot(first.t, first.reference_position[:, i], "k:", label="reference p_d")
        for label, log in logs.items():
            line = ax.plot(log.t, log.position[:, i], lw=1.2, label=f"p ({label})")[0]
            ax.plot(
                log.t,
                log.commanded_position[:, i],
                "--",
                color=line.get_color(),
                lw=0.9,
                label=f"p_c ({label})",
            )
        ax.set_ylabel(f"{a} [m]")
    _finish(fig, axs, "End-effector position: actual (solid) and commanded (dashed)", 7, 2, phases)
    return _save(fig, Path(path))


def plot_torques(
    logs: Mapping[str, SimulationLog], path: str | Path, phases: Phases | None = None
) -> Path:
    """Joint torques per joint, one line per run, with the effort limits when known."""
    plt = _plt()
    first = next(iter(logs.values()))
    n = first.tau.shape[1]
    names, effort = _joint_names(first), _effort_limits(first)
    fig, axs = plt.subplots(n, 1, figsize=(8, max(3.0, 1.6 * n)), sharex=True, squeeze=False)
    for j in range(n):
        ax = axs[j, 0]
        for label, log in logs.items():
            ax.plot(log.t, log.tau[:, j], lw=1.0, label=label)
        if effort is not None and effort[j] > 0:
            peak = max(float(np.abs(log.tau[:, j]).max()) for log in logs.values())
            if peak > 0.5 * effort[j]:  # draw the limit where it is within sight
                for sign in (1, -1):
                    ax.axhline(sign * effort[j], color="r", lw=0.8, ls=":", label=None)
            ax.text(1.0, 1.0, f"limit ±{effort[j]:g}", transform=ax.transAxes, ha="right",
                    va="top", fontsize=6, color="r")  # fmt: skip
        ax.set_ylabel(f"{names[j]}\n[N·m]", fontsize=7)
    _finish(fig, axs, "Control torques", phases=phases)
    return _save(fig, Path(path))


def plot_status(log: SimulationLog, path: str | Path, phases: Phases | None = None) -> Path:
    """The controller's safety flags on a time line, one row per flag."""
    plt = _plt()
    flags = [f for f in Status if f.name]
    fig, axs = plt.subplots(1, 1, figsize=(8, 0.35 * len(flags) + 1.2), squeeze=False)
    ax = axs[0, 0]
    for row, flag in enumerate(flags):
        on = log.flagged(flag)
        ax.fill_between(log.t, row + 0.1, row + 0.9, where=on, step="post", color="C3", lw=0)
    ax.set_yticks(np.arange(len(flags)) + 0.5)
    ax.set_yticklabels([str(f.name).lower().replace("_", " ") for f in flags], fontsize=7)
    ax.set_ylim(0, len(flags))
    ax.plot([], [], color="C3", lw=6, label="flag set")
    counts = log.status_counts()
    title = "Safety flags" + (": none set" if not counts else "")
    _finish(fig, axs, title, phases=phases)
    return _save(fig, Path(path))


def plot_velocity_error(logs: Mapping[str, SimulationLog], path: str | Path) -> Path:
    """Norm of the joint-velocity estimate error, one line per run."""
    plt = _plt()
    fig, axs = plt.subplots(1, 1, figsize=(8, 3), squeeze=False)
    ax = axs[0, 0]
    for label, log in logs.items():
        ax.semilogy(log.t, np.linalg.norm(log.v_est - log.v, axis=1) + 1e-12, lw=1.0, label=label)
    ax.set_ylabel("joint-velocity estimate\nerror (norm) [rad/s]", fontsize=8)
    _finish(fig, axs, "Velocity estimate error")
    return _save(fig, Path(path))
