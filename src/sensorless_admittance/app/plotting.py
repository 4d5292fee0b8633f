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


def _plt() -> ModuleType:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise OptionalDependencyError("matplotlib", "plots") from None
    return plt


_UNITS = {"x": "N", "y": "N", "z": "N", "rx": "N·m", "ry": "N·m", "rz": "N·m"}
_POS_UNITS = {"x": "m", "y": "m", "z": "m"}


def _finish(fig: Any, axs: Any, title: str, legend_size: int = 8, ncol: int = 1) -> None:
    """Grid on every axis, legend on the first, time label on the last, title."""
    for ax in axs[:, 0]:
        ax.grid(alpha=0.3)
    axs[0, 0].legend(loc="best", fontsize=legend_size, ncol=ncol)
    axs[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def plot_forces(logs: Mapping[str, SimulationLog], path: str | Path) -> Path:
    """True vs estimated task wrench per axis, one line per run."""
    plt = _plt()
    first = next(iter(logs.values()))
    m = len(first.axes)
    fig, axs = plt.subplots(m, 1, figsize=(8, 2.2 * m), sharex=True, squeeze=False)
    for i, ax_name in enumerate(first.axes):
        ax = axs[i, 0]
        ax.plot(first.t, first.wrench_task[:, i], "k--", lw=2, label="true")
        for label, log in logs.items():
            ax.plot(log.t, log.wrench_est[:, i], lw=1.2, label=label)
        ax.set_ylabel(f"F_{ax_name} [{_UNITS[ax_name]}]")
    _finish(fig, axs, "Contact force: true vs estimated")
    return _save(fig, Path(path))


def plot_positions(logs: Mapping[str, SimulationLog], path: str | Path) -> Path:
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
    _finish(fig, axs, "End-effector position: actual (solid) and commanded (dashed)", 7, 2)
    return _save(fig, Path(path))


def plot_torques(logs: Mapping[str, SimulationLog], path: str | Path) -> Path:
    """Joint torques per joint, one line per run."""
    plt = _plt()
    first = next(iter(logs.values()))
    n = first.tau.shape[1]
    fig, axs = plt.subplots(n, 1, figsize=(8, max(3.0, 1.6 * n)), sharex=True, squeeze=False)
    for j in range(n):
        for label, log in logs.items():
            axs[j, 0].plot(log.t, log.tau[:, j], lw=1.0, label=label)
        axs[j, 0].set_ylabel(f"u{j + 1} [N·m]")
    _finish(fig, axs, "Control torques")
    return _save(fig, Path(path))


def plot_velocity_error(logs: Mapping[str, SimulationLog], path: str | Path) -> Path:
    """Norm of the joint-velocity estimate error, one line per run."""
    plt = _plt()
    fig, axs = plt.subplots(1, 1, figsize=(8, 3), squeeze=False)
    ax = axs[0, 0]
    for label, log in logs.items():
        ax.semilogy(log.t, np.linalg.norm(log.v_est - log.v, axis=1) + 1e-12, lw=1.0, label=label)
    ax.set_ylabel("|x̂2 − q̇| [rad/s]")
    _finish(fig, axs, "Velocity estimate error")
    return _save(fig, Path(path))
