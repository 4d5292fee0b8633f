"""The record of a closed-loop run: one row per control step, saved as ``.npz``."""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import LogFileError
from ..status import Status
from ..task import TaskSpace

if TYPE_CHECKING:
    from ..controller import AdmittanceController, StepRecord
    from ..robot import RobotModel
    from .plant import EndEffectorMotion

__all__ = ["SimulationLog"]


def _array(*shape: str, dtype: type = float) -> Any:
    """A log array field; ``shape`` names the per-sample dimensions."""
    return field(metadata={"shape": shape, "dtype": dtype})


@dataclass
class SimulationLog:
    """Arrays recorded at every control step (N samples).

    The array fields below are the one list of what a log holds: allocation,
    windows, saving and loading all derive from it.

    Attributes:
        t: Time (N,) [s].
        q: True joint positions (N, nq) (a robot's: the measured ones).
        q_measured: Positions the controller saw (N, nq).
        v: True joint velocities (N, nv) (a robot's: its measured ones, or NaN).
        v_est: Observer velocity estimate (N, nv).
        wrench: True environment wrench, 6D world axes at the end effector (N, 6);
            a robot's log has the robot's own estimate there, or NaN
            (``info["wrench"]`` says which).
        wrench_est: Estimated task wrench in axis order (N, m).
        tau: Torque computed at the step, applied over the next period (N, nv).
        position, rotation: Actual end-effector pose (N, 3), (N, 3, 3).
        commanded_position, commanded_rotation: ``x_c`` (N, 3), (N, 3, 3).
        reference_position, reference_rotation: ``x_d`` (N, 3), (N, 3, 3).
        displacement: Admittance displacement ``e = x_c − x_d`` (N, m).
        damping_scale: Factor on the admittance damping in use (N,): above 1
            where the contact-stability mechanism raised it.
        step_time: Wall-clock time of each controller step (N,) [s].
        status: The controller's :class:`~sensorless_admittance.Status` flags (N,).
        axes: Task axes.
        info: Free-form metadata (observer name, gains, ...).
    """

    t: np.ndarray = _array()
    q: np.ndarray = _array("nq")
    q_measured: np.ndarray = _array("nq")
    v: np.ndarray = _array("nv")
    v_est: np.ndarray = _array("nv")
    wrench: np.ndarray = _array("6")
    wrench_est: np.ndarray = _array("m")
    tau: np.ndarray = _array("nv")
    position: np.ndarray = _array("3")
    rotation: np.ndarray = _array("3", "3")
    commanded_position: np.ndarray = _array("3")
    commanded_rotation: np.ndarray = _array("3", "3")
    reference_position: np.ndarray = _array("3")
    reference_rotation: np.ndarray = _array("3", "3")
    displacement: np.ndarray = _array("m")
    damping_scale: np.ndarray = _array()
    step_time: np.ndarray = _array()
    status: np.ndarray = _array(dtype=int)
    axes: tuple[str, ...] = ()
    info: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def array_fields(cls) -> tuple[str, ...]:
        """Names of the per-sample array fields, in declaration order."""
        return tuple(f.name for f in fields(cls) if "shape" in f.metadata)

    @classmethod
    def allocate(
        cls, n: int, nq: int, nv: int, axes: tuple[str, ...], info: dict[str, Any] | None = None
    ) -> SimulationLog:
        """A log of ``n`` zero samples for a robot with ``nq``, ``nv`` and task ``axes``."""
        dims = {"nq": nq, "nv": nv, "m": len(axes), "3": 3, "6": 6}
        arrays = {
            f.name: np.zeros((n, *(dims[d] for d in f.metadata["shape"])), f.metadata["dtype"])
            for f in fields(cls)
            if "shape" in f.metadata
        }
        return cls(**arrays, axes=tuple(axes), info=dict(info or {}))

    @classmethod
    def for_robot(
        cls, n: int, robot: RobotModel, info: dict[str, Any] | None = None
    ) -> SimulationLog:
        """:meth:`allocate` for ``robot``, its joint names and effort limits in ``info``."""
        meta = {
            "robot": repr(robot),
            "joint_names": ",".join(robot.joint_names),
            "effort_limits": ",".join(f"{x:g}" for x in robot.effort_limits),
            **(info or {}),
        }
        return cls.allocate(n, robot.nq, robot.nv, robot.axes, meta)

    def record(
        self,
        k: int,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        q_measured: np.ndarray,
        motion: EndEffectorMotion,
        wrench: np.ndarray,
        controller: AdmittanceController,
        step_time: float,
    ) -> None:
        """Fill sample ``k`` from the plant's true state and the controller's last step."""
        self.record_step(k, t, q, v, q_measured, motion.position, motion.rotation, wrench,
                         controller.step_record(), step_time)  # fmt: skip

    def record_step(
        self,
        k: int,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        q_measured: np.ndarray,
        position: np.ndarray,
        rotation: np.ndarray,
        wrench: np.ndarray,
        rec: StepRecord,
        step_time: float,
    ) -> None:
        """:meth:`record` from a hand pose and the step's record (``step_record()``).

        (For a loop that also hands the record to a divergence check.)
        """
        self.t[k] = t
        self.q[k] = q
        self.q_measured[k] = q_measured
        self.v[k] = v
        self.v_est[k] = rec.velocity
        self.wrench[k] = wrench
        self.wrench_est[k] = rec.wrench
        self.tau[k] = rec.tau
        self.position[k] = position
        self.rotation[k] = rotation
        self.commanded_position[k] = rec.commanded_position
        self.commanded_rotation[k] = rec.commanded_rotation
        self.reference_position[k] = rec.reference_position
        self.reference_rotation[k] = rec.reference_rotation
        self.displacement[k] = rec.displacement
        self.damping_scale[k] = rec.damping_scale
        self.step_time[k] = step_time
        self.status[k] = rec.status

    # ---------------------------------------------------------------- views
    @property
    def task(self) -> TaskSpace:
        """The task space of the run."""
        return TaskSpace(self.axes)

    @property
    def task_rows(self) -> np.ndarray:
        """Rows of the 6D quantities that form the task."""
        return self.task.rows

    def flagged(self, flag: Status) -> np.ndarray:
        """Boolean mask of the steps where ``flag`` is set."""
        return (self.status & int(flag)) != 0

    def status_counts(self) -> dict[str, int]:
        """How many steps had each flag set (flags never set are left out)."""
        counts = {flag.name.lower(): int(self.flagged(flag).sum()) for flag in Status if flag.name}
        return {name: n for name, n in counts.items() if n}

    @property
    def wrench_task(self) -> np.ndarray:
        """True wrench in task-axis order (N, m)."""
        return self.task.select(self.wrench)

    def orientation_error(self, target: str = "reference") -> np.ndarray:
        """Angle between the actual and the reference (or commanded) orientation (N,) [rad]."""
        other = self.reference_rotation if target == "reference" else self.commanded_rotation
        rel = np.einsum("nij,nkj->nik", self.rotation, other)
        cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        return np.arccos(cos)

    def mask(self, t0: float = 0.0, t1: float = float("inf")) -> np.ndarray:
        """Boolean mask of the samples with ``t0 <= t < t1``."""
        return (self.t >= t0) & (self.t < t1)

    def window(self, t0: float = 0.0, t1: float = float("inf")) -> SimulationLog:
        """The samples with ``t0 <= t < t1`` as a new log (arrays copied)."""
        return self._select(self.mask(t0, t1))

    def head(self, n: int) -> SimulationLog:
        """The first ``n`` samples as a new log (arrays copied): a run cut short."""
        return self._select(slice(0, n))

    def _select(self, keep: np.ndarray | slice) -> SimulationLog:
        arrays = {name: getattr(self, name)[keep].copy() for name in self.array_fields()}
        return SimulationLog(**arrays, axes=self.axes, info=dict(self.info))

    # ---------------------------------------------------------------- files
    def problems(self) -> list[str]:
        """What is inconsistent in the log (array lengths and shapes); empty when nothing."""
        n = len(self.t)
        found = []
        dims: dict[str, int] = {"3": 3, "6": 6, "m": len(self.axes)}
        for f in fields(self):
            if "shape" not in f.metadata:
                continue
            arr = np.asarray(getattr(self, f.name))
            if arr.ndim != 1 + len(f.metadata["shape"]) or arr.shape[0] != n:
                found.append(f"{f.name} has shape {arr.shape}, expected {n} samples")
                continue
            for d, size in zip(f.metadata["shape"], arr.shape[1:], strict=True):
                if dims.setdefault(d, size) != size:
                    found.append(f"{f.name} has shape {arr.shape}: {d} should be {dims[d]}")
        return found

    def save(self, path: str | Path) -> Path:
        """Write the log to a ``.npz`` file; return its path.

        Raises:
            LogFileError: The log is inconsistent (see :meth:`problems`).
        """
        path = Path(path)
        found = self.problems()
        if found:
            raise LogFileError(
                str(path), "not written, the log is inconsistent: " + "; ".join(found)
            )
        arrays = {name: getattr(self, name) for name in self.array_fields()}
        arrays["axes"] = np.array(self.axes)
        arrays["info_keys"] = np.array(list(self.info.keys()), dtype=str)
        arrays["info_values"] = np.array([str(v) for v in self.info.values()], dtype=str)
        np.savez_compressed(path, **arrays)
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> SimulationLog:
        """Read a log written by :meth:`save` (``info`` values come back as strings).

        Raises:
            LogFileError: The file is missing, not a log, truncated, or inconsistent.
        """
        path = Path(path)
        if not path.is_file():
            raise LogFileError(str(path), "no such file")
        try:
            with np.load(path, allow_pickle=False) as z:
                needed = [*cls.array_fields(), "axes", "info_keys", "info_values"]
                missing = [name for name in needed if name not in z.files]
                if missing:
                    raise LogFileError(str(path), f"not a complete log: missing {missing}")
                kwargs = {name: z[name] for name in cls.array_fields()}
                axes = tuple(str(a) for a in z["axes"])
                keys, values = z["info_keys"], z["info_values"]
        except LogFileError:
            raise
        except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
            raise LogFileError(
                str(path), f"not a log written by SimulationLog.save, or truncated ({exc})"
            ) from exc
        if len(keys) != len(values):
            raise LogFileError(str(path), "info keys and values differ in number")
        log = cls(
            **kwargs, axes=axes, info=dict(zip(map(str, keys), map(str, values), strict=True))
        )
        found = log.problems()
        if found:
            raise LogFileError(str(path), "inconsistent: " + "; ".join(found))
        return log
