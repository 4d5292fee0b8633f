"""Exceptions and warnings raised by the library.

Every error the library raises derives from :class:`SensorlessAdmittanceError`
and carries the offending values as attributes, so callers can catch one base
class or inspect what went wrong. :class:`SimulationInterrupted` (Ctrl-C during
a run) does not: it is a ``KeyboardInterrupt`` only, so that ``except
Exception:`` does not swallow it.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "AmbiguousFrameError",
    "DivergenceError",
    "ExcitationAborted",
    "FrameNotFoundError",
    "InvalidArgumentError",
    "InvalidAxisError",
    "LimitError",
    "LogFileError",
    "ModelLoadError",
    "ModelMismatchError",
    "NonFiniteError",
    "NotAtRestError",
    "NotResetError",
    "OptionalDependencyError",
    "OwnershipError",
    "ParameterError",
    "ParameterWarning",
    "RobotCommunicationError",
    "RobotError",
    "RobotReflexError",
    "SensorlessAdmittanceError",
    "SensorlessAdmittanceWarning",
    "ShapeError",
    "SimulationInterrupted",
    "SingularityWarning",
    "UnsupportedJointError",
    "ViewerError",
]


class SensorlessAdmittanceError(Exception):
    """Base class of every error raised by :mod:`sensorless_admittance`."""


class ModelLoadError(SensorlessAdmittanceError):
    """A robot description could not be found or parsed.

    Attributes:
        path: The file or robot name that failed to load.
    """

    def __init__(self, message: str, path: str):
        super().__init__(message)
        self.path = path


class FrameNotFoundError(SensorlessAdmittanceError, KeyError):
    """A frame or joint name is not in the model.

    Attributes:
        name: The requested name.
        valid: The names that would have been accepted.
    """

    def __init__(self, kind: str, name: str, valid: Sequence[str]):
        self.name = name
        self.valid = list(dict.fromkeys(valid))  # (a joint and a body may share a name)
        super().__init__(f'{kind} "{name}" not in model; {kind}s are: {self.valid}')

    def __str__(self) -> str:  # KeyError would repr() the message
        return str(self.args[0])


class AmbiguousFrameError(SensorlessAdmittanceError, KeyError):
    """Several frames have the requested name and nothing says which is meant.

    Attributes:
        name: The requested name.
        candidates: ``(type, joint)`` of each frame of that name: its type
            as ``frame_type=`` names it (``"body"``, ``"joint"``, ...) and the
            joint it moves with.
    """

    def __init__(self, name: str, candidates: Sequence[tuple[str, str]]):
        self.name = name
        self.candidates = list(candidates)
        listed = ", ".join(f'"{kind}" (on joint {joint})' for kind, joint in candidates)
        super().__init__(
            f'{len(candidates)} frames are named "{name}": {listed}; choose one with '
            "frame_type= (--frame-type on the command line)"
        )

    def __str__(self) -> str:
        return str(self.args[0])


class InvalidAxisError(SensorlessAdmittanceError, ValueError):
    """A task-axis name is unknown or repeated.

    Attributes:
        axes: The axes that were requested.
        valid: The axis names that exist.
    """

    def __init__(self, message: str, axes: Sequence[str], valid: Sequence[str]):
        super().__init__(message)
        self.axes = tuple(axes)
        self.valid = tuple(valid)


class UnsupportedJointError(SensorlessAdmittanceError):
    """The model has a joint whose configuration is not a plain coordinate.

    Attributes:
        joints: Names of the offending joints.
    """

    def __init__(self, message: str, joints: Sequence[str]):
        super().__init__(message)
        self.joints = list(joints)


class ShapeError(SensorlessAdmittanceError, ValueError):
    """An array argument has the wrong shape.

    Attributes:
        name: Argument name.
        expected: Expected shape.
        got: Shape received.
    """

    def __init__(self, name: str, expected: tuple[int, ...], got: tuple[int, ...]):
        self.name = name
        self.expected = expected
        self.got = got
        super().__init__(f"{name} must have shape {expected}, got {got}")


class NonFiniteError(SensorlessAdmittanceError, ValueError):
    """An array argument contains NaN or infinity.

    Attributes:
        name: Argument name.
    """

    def __init__(self, name: str):
        self.name = name
        super().__init__(f"{name} contains NaN or infinite values")


class ParameterError(SensorlessAdmittanceError, ValueError):
    """A gain, period or other parameter is out of its valid range.

    Attributes:
        name: Parameter name.
        value: The rejected value.
    """

    def __init__(self, name: str, value: object, requirement: str):
        self.name = name
        self.value = value
        super().__init__(f"{name} must be {requirement}, got {value!r}")


class OptionalDependencyError(SensorlessAdmittanceError, ImportError):
    """An optional dependency (viewer, plotting) is not installed."""

    def __init__(self, package: str, extra: str):
        self.package = package
        self.extra = extra
        super().__init__(
            f"{package} is required for this feature; install it with "
            f'pip install "sensorless-admittance[{extra}]"'
        )


class ViewerError(SensorlessAdmittanceError):
    """The meshcat viewer could not be started or reached."""


class InvalidArgumentError(SensorlessAdmittanceError, TypeError):
    """An argument has the wrong type (e.g. an observer where a robot model is expected).

    Attributes:
        name: Argument name.
        expected: The type that would have been accepted.
        got: The type received.
    """

    def __init__(self, name: str, expected: str, got: object):
        self.name = name
        self.expected = expected
        self.got = type(got).__name__
        super().__init__(f"{name} must be {expected}, got {self.got}")


class ModelMismatchError(SensorlessAdmittanceError, ValueError):
    """Two parts that must share one :class:`~sensorless_admittance.RobotModel` do not."""


class OwnershipError(SensorlessAdmittanceError, ValueError):
    """A stateful part (an observer) was given to a second owner (controller)."""


class NotResetError(SensorlessAdmittanceError, RuntimeError):
    """A stateful part was used before ``reset(q0)``.

    Attributes:
        part: What was not reset (``"observer"``, ``"controller"``).
    """

    def __init__(self, part: str):
        self.part = part
        super().__init__(f"{part} not reset: call reset(q0) first")


class NotAtRestError(SensorlessAdmittanceError, RuntimeError):
    """An operation that needs the arm at rest (a tare) was asked while it moves.

    Attributes:
        speed: The largest joint speed estimate [rad/s].
        bound: The speed below which the arm counts as at rest [rad/s].
    """

    def __init__(self, speed: float, bound: float):
        self.speed = speed
        self.bound = bound
        super().__init__(
            f"the arm is moving (joint speed {speed:.3g} rad/s > {bound:g}): tare at rest"
        )


class LimitError(SensorlessAdmittanceError, ValueError):
    """A joint's limit is missing where the library needs it, or a position is beyond one.

    Attributes:
        kind: ``"effort"``, ``"velocity"`` or ``"position"``.
        joints: The joints concerned (names).
    """

    def __init__(self, message: str, kind: str, joints: Sequence[str]):
        self.kind = kind
        self.joints = tuple(joints)
        super().__init__(message)


class DivergenceError(SensorlessAdmittanceError, FloatingPointError):
    """A closed loop diverged.

    Attributes:
        time: Simulated time at which divergence was detected [s].
        quantity: What diverged (e.g. ``"joint state"``).
        log: The run up to that time (a ``SimulationLog``), when a simulator raised it.
    """

    def __init__(self, message: str, time: float, quantity: str):
        self.time = time
        self.quantity = quantity
        self.log: object | None = None
        super().__init__(message)


class LogFileError(SensorlessAdmittanceError, ValueError):
    """A simulation log file is missing, corrupted, truncated or inconsistent.

    Attributes:
        path: The file.
        problem: What is wrong with it.
    """

    def __init__(self, path: str, problem: str):
        self.path = path
        self.problem = problem
        super().__init__(f"log file {path}: {problem}")


class RobotError(SensorlessAdmittanceError, RuntimeError):
    """A robot behind an interface refused, failed or stopped (its message says what to do)."""


class RobotReflexError(RobotError):
    """The robot stopped on a reflex of its own (collision, limit): clear it, then recover."""


class RobotCommunicationError(RobotError):
    """The link to the robot failed: the network, or commands that came too late."""


class ExcitationAborted(SensorlessAdmittanceError, RuntimeError):
    """An identification run stopped the robot before its end.

    Attributes:
        reason: What stopped it (a tracking error, a limit, a bad reading, ...).
        time: The excitation's time when it stopped [s] (negative: during the approach).
        record: The samples of the excitation up to then (an ``ExcitationRecord``),
            or ``None`` if it had not begun.
    """

    def __init__(self, reason: str, time: float, record: object | None):
        self.reason = reason
        self.time = time
        self.record = record
        super().__init__(f"the excitation stopped the robot at t = {time:.3f} s: {reason}")


class SimulationInterrupted(KeyboardInterrupt):
    """A simulation was interrupted (Ctrl-C): a ``KeyboardInterrupt``, with the run so far.

    Not a :class:`SensorlessAdmittanceError`: that is an ``Exception``, and an
    ``except Exception:`` (or ``except SensorlessAdmittanceError:``) would then
    swallow the user's Ctrl-C. Catch it by name, or as ``KeyboardInterrupt``.

    Attributes:
        time: Simulated time reached [s].
        log: The run up to then (a ``SimulationLog``).
    """

    def __init__(self, time: float, log: object):
        self.time = time
        self.log = log
        super().__init__(f"simulation interrupted at t = {time:.3f} s")


class SensorlessAdmittanceWarning(UserWarning):
    """Non-fatal issues noticed by the library."""


class ParameterWarning(SensorlessAdmittanceWarning):
    """A parameter is outside the range where the library's guarantees were shown."""


class SingularityWarning(SensorlessAdmittanceWarning):
    """The task Jacobian is near-singular (see ``RobotModel.singularity_threshold``)."""
