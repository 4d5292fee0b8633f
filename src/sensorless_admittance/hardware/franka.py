"""A Franka Research 3 or Panda through libfranka's Python bindings (``pylibfranka``).

Torque control with libfranka's active control (``start_torque_control``,
``readOnce``/``writeOnce``): one state in, one torque out, every millisecond.
The robot's drives add gravity (libfranka's torques are "without gravity and
friction"): :meth:`Franka.added` is libfranka's own gravity model at the
state, which the loop takes off the controller's torque.
"""

from __future__ import annotations

import importlib
import logging
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..detection import FRANKA_JOINT_THRESHOLDS, CollisionThresholds
from ..exceptions import (
    ModelMismatchError,
    OptionalDependencyError,
    ParameterError,
    RobotCommunicationError,
    RobotError,
    RobotReflexError,
    SensorlessAdmittanceWarning,
)
from ..robot import RobotModel
from .interface import Drives, Reading, Truth

__all__ = ["Franka", "RealtimeWarning", "realtime_kernel"]

_log = logging.getLogger(__name__)

_EARTH = [0.0, 0.0, -9.81]
_UPPER_MAX = 1000.0  # what the robot's collision levels are capped at where ours are infinite


class RealtimeWarning(SensorlessAdmittanceWarning):
    """The loop runs without a real-time kernel: its periods will wander, some will be missed."""


def realtime_kernel() -> bool:
    """Whether this machine runs a real-time (PREEMPT_RT) kernel."""
    try:
        return Path("/sys/kernel/realtime").read_text().strip() == "1"
    except OSError:
        return False


def _pylibfranka() -> Any:
    try:
        return importlib.import_module("pylibfranka")
    except ImportError:
        raise OptionalDependencyError("pylibfranka", "franka") from None


class Franka:
    """A Franka arm behind the robot interface (:class:`RobotInterface`).

    Connect with :meth:`start` (or ``with Franka(...) as robot``, which stops
    the robot on the way out whatever happens), then drive it with
    :func:`sensorless_admittance.run`. Before the motion starts it sets the
    robot's collision behaviour from the library's thresholds (the robot's
    own reflex acts above them), its load, and checks ``model`` against the
    robot's own: a model of another arm is refused.

    Args:
        host: The robot's address (its control unit; ``127.0.0.1`` for a
            simulated one).
        model: The :class:`RobotModel` the controller uses: the arm's URDF
            with its hand (7 joints).
        thresholds: Contact and collision levels: the robot's collision
            behaviour gets the contact level as its lower and the collision
            level as its upper threshold (joint torques and hand wrench).
        load: Optional payload the robot compensates itself: ``(mass [kg],
            centre of mass in the flange frame (3,) [m], inertia about it
            (3 x 3) [kg·m²])``; give the controller's model the same
            (:meth:`RobotModel.with_payload`).
        realtime: ``True`` enforces libfranka's real-time scheduling (a
            PREEMPT_RT kernel), ``False`` ignores it (with a
            :class:`RealtimeWarning`); default: enforce where the kernel is
            real-time.
        model_tolerance: Largest difference between the model's gravity
            torques and the robot's at the start [N·m] (per joint) before the
            model is refused.

    Raises:
        OptionalDependencyError: ``pylibfranka`` is not installed (the
            ``franka`` extra).
        ModelMismatchError: ``model`` does not have seven joints.
    """

    dt = 1e-3
    drives = Drives.GRAVITY

    def __init__(
        self,
        host: str,
        model: RobotModel,
        *,
        thresholds: CollisionThresholds = CollisionThresholds(),  # noqa: B008 - frozen
        load: tuple[float, ArrayLike, ArrayLike] | None = None,
        realtime: bool | None = None,
        model_tolerance: float = 2.0,
    ):
        self._franka = _pylibfranka()
        if not isinstance(host, str) or not host:
            raise ParameterError("host", host, "the robot's address")
        if not isinstance(model, RobotModel):
            raise ParameterError("model", model, "a RobotModel")
        if model.nv != 7 or model.nq != 7:
            raise ModelMismatchError(
                f"a Franka has 7 joints and the model {model.nv}: give the URDF of the arm "
                "(FR3 or Panda) with its hand, fingers locked"
            )
        if not isinstance(thresholds, CollisionThresholds):
            raise ParameterError("thresholds", thresholds, "a CollisionThresholds")
        self.host, self.model, self.thresholds = host, model, thresholds
        self._load = None if load is None else self._checked_load(load)
        self.realtime = realtime_kernel() if realtime is None else bool(realtime)
        self.model_tolerance = float(model_tolerance)
        self._robot: Any = None
        self._control: Any = None
        self._model: Any = None
        self._g = np.zeros(7)
        self._data = model.model.createData()

    # ---------------------------------------------------------- the interface
    def start(self) -> Reading:
        """Connect, configure, check the model, start torque control; the first reading.

        Raises:
            RobotError: The robot is not reachable, refuses a setting, or is in an
                error state (see the message for what to do).
            ModelMismatchError: ``model`` is not the robot's arm.
        """
        franka = self._franka
        if not self.realtime:
            warnings.warn(
                "libfranka runs without real-time scheduling (no PREEMPT_RT kernel): periods "
                "will wander and some will be missed; the controller measures them, but a "
                "real arm should be run from a real-time kernel",
                RealtimeWarning,
                stacklevel=2,
            )
        config = franka.RealtimeConfig.kEnforce if self.realtime else franka.RealtimeConfig.kIgnore
        try:
            with _translated(franka, "connecting"):
                self._robot = robot = franka.Robot(self.host, config)
                self._configure(robot)
                self._model = robot.load_model()
                state = robot.read_once()
            self._check_model(state)
            with _translated(franka, "starting torque control"):
                self._control = robot.start_torque_control()
                state, _ = self._control.readOnce()
        except BaseException:
            self.stop()
            raise
        return self._reading(state)

    def read(self) -> Reading:
        """The next state (blocks until the robot sends it).

        Raises:
            RobotReflexError: The robot stopped on a reflex of its own.
            RobotCommunicationError: Commands were missed or the network failed.
        """
        with _translated(self._franka, "reading the state"):
            state, _ = self._control.readOnce()
        return self._reading(state)

    def write(self, tau: np.ndarray) -> None:
        """Send a joint torque [N·m] without gravity (the drives add it)."""
        with _translated(self._franka, "sending the torque"):
            self._control.writeOnce(self._franka.Torques(tau.tolist()))

    def added(self, reading: Reading) -> np.ndarray:
        """What the drives add: libfranka's gravity torque at the state read (its load too)."""
        state = reading.raw
        if not any(state.O_ddP_O):  # a simulated robot that reports no gravity vector
            state.O_ddP_O = _EARTH
        self._g[:] = self._model.gravity(state)
        return self._g

    def stop(self) -> None:
        """End the motion (a last command marked finished, libfranka's stop) and disconnect.

        The robot's brakes close once it is idle; :meth:`start` connects
        anew. Safe to call at any time, more than once; errors on the way out
        are logged, not raised.
        """
        control, robot = self._control, self._robot
        self._control = self._robot = None  # the connection closes with the last reference
        if control is not None:
            try:
                last = self._franka.Torques([0.0] * 7)
                last.motion_finished = True
                control.writeOnce(last)
            except Exception as exc:  # the robot may be in a reflex: stop() still runs
                _log.info("finishing the torque motion: %s", exc)
        if robot is not None:
            try:
                robot.stop()
            except Exception as exc:
                _log.info("stopping the robot: %s", exc)

    def truth(self) -> Truth | None:
        """``None``: a real robot (the loop logs what it measures)."""
        return None

    # ------------------------------------------------------------------ more
    @property
    def connected(self) -> bool:
        """Whether a connection to the robot is open (from :meth:`start` to :meth:`stop`)."""
        return self._robot is not None

    def recover(self) -> None:
        """Clear a reflex or error (libfranka's automatic error recovery), after a look.

        Call it only once the cause is understood and the arm is clear: the
        robot then accepts motions again.

        Raises:
            RobotError: Recovery is not possible now (the user stop is pressed, ...).
        """
        if self._robot is None:
            with _translated(self._franka, "connecting"):
                self._robot = self._franka.Robot(self.host, self._franka.RealtimeConfig.kIgnore)
        with _translated(self._franka, "recovering from the error"):
            self._robot.automatic_error_recovery()

    def __enter__(self) -> Franka:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def _reading(self, state: Any) -> Reading:
        return Reading(
            state.time.to_sec(),
            np.array(state.q),
            np.array(state.dq),
            np.array(state.tau_J),
            np.array(state.O_F_ext_hat_K),
            state,
        )

    def _configure(self, robot: Any) -> None:
        th = self.thresholds  # a level left None: Franka's own
        joint = np.array(th.joint_contact or FRANKA_JOINT_THRESHOLDS, float)
        force_level = 20.0 if th.force_contact is None else th.force_contact
        torque_level = 25.0 if th.torque_contact is None else th.torque_contact
        force = np.array([force_level] * 3 + [torque_level] * 3, float)
        factor = th.collision_factor
        robot.set_collision_behavior(
            joint.tolist(),
            np.minimum(joint * factor, _UPPER_MAX).tolist(),
            force.tolist(),
            np.minimum(force * factor, _UPPER_MAX).tolist(),
        )
        if self._load is not None:
            mass, com, inertia = self._load
            robot.set_load(mass, com.tolist(), inertia.ravel(order="F").tolist())

    def _check_model(self, state: Any) -> None:
        """Refuse a model whose gravity torques differ from the robot's at its pose."""
        import pinocchio as pin

        q = np.array(state.q)
        theirs = np.array(self.added(Reading(0.0, q, raw=state)))
        ours = pin.computeGeneralizedGravity(self.model.model, self._data, q)
        worst = float(np.abs(theirs - ours).max())
        if not worst <= self.model_tolerance:
            raise ModelMismatchError(
                f"the model's gravity torques differ from the robot's by up to {worst:.2f} N·m "
                f"at its pose (tolerance {self.model_tolerance:g}): the model is not this arm, "
                f"or lacks its hand or its load (robot: {np.round(theirs, 2).tolist()}, "
                f"model: {np.round(ours, 2).tolist()})"
            )

    @staticmethod
    def _checked_load(load: tuple[float, ArrayLike, ArrayLike]) -> tuple[float, Any, Any]:
        mass, com, inertia = load
        com_, inertia_ = np.asarray(com, float), np.asarray(inertia, float)
        if not (mass > 0 and com_.shape == (3,) and inertia_.shape == (3, 3)):
            raise ParameterError("load", load, "(mass > 0, com (3,), inertia (3 x 3))")
        return float(mass), com_, inertia_


@contextmanager
def _translated(franka: Any, doing: str) -> Iterator[None]:
    """Raise the library's error for a libfranka one: what happened and what to do."""
    try:
        yield
    except RobotError:
        raise
    except Exception as exc:
        text = str(exc)
        if isinstance(exc, franka.NetworkException):
            raise RobotCommunicationError(
                f"network error while {doing}: {text}; check the cable and the "
                "address, that the robot's brakes are open and FCI is activated in Desk"
            ) from exc
        if isinstance(exc, franka.ControlException) and "reflex" in text.lower():
            raise RobotReflexError(
                f"the robot stopped on a reflex while {doing}: {text}; find the cause "
                "(a collision, a limit), clear the arm, then call recover()"
            ) from exc
        if isinstance(exc, franka.ControlException) and "communication" in text.lower():
            raise RobotCommunicationError(
                f"commands were missed while {doing}: {text}; run the loop on a "
                "real-time kernel with nothing else heavy, then call recover()"
            ) from exc
        refused = (franka.ControlException, franka.CommandException,
                   franka.InvalidOperationException, franka.RealtimeException)  # fmt: skip
        if isinstance(exc, refused):
            raise RobotError(f"the robot refused while {doing}: {text}") from exc
        raise
