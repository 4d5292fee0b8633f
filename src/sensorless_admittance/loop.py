"""The control loop: one for simulation and hardware (:func:`run`).

Each period it reads the robot (:class:`~sensorless_admittance.hardware.RobotInterface`),
steps the controller with the measured period, takes off what the robot's
drives add (a Franka's gravity) and sends the torque; then, while the robot
applies it, it logs the step and runs the checks and callbacks. On a fault,
an exception or Ctrl-C it stops the robot before it returns or raises.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ._validation import positive_real
from .controller import AdmittanceController
from .exceptions import InvalidArgumentError, ModelMismatchError, SimulationInterrupted
from .hardware.interface import Drives, RobotInterface
from .simulation.divergence import DivergenceMonitor
from .simulation.log import SimulationLog
from .status import FAULT as _FAULT

__all__ = ["STOP_TIME", "ReferenceFn", "StepCallback", "run"]

STOP_TIME = 2.0
"""The longest a controlled stop is kept going before the robot is stopped anyway [s]."""

ReferenceFn = Callable[[float], dict[str, Any]]
"""``reference(t)`` returns keyword arguments of ``AdmittanceController.set_reference``."""

StepCallback = Callable[[float, np.ndarray, np.ndarray, AdmittanceController], None]
"""``callback(t, q, wrench, controller)``, called after every control step (the true
``q`` and environment wrench in simulation; the measured ``q`` and the robot's own
wrench estimate, or NaN, on a real robot)."""


def run(
    controller: AdmittanceController,
    robot: RobotInterface,
    duration: float,
    *,
    reference: ReferenceFn | None = None,
    progress: Callable[[float], None] | None = None,
    callback: StepCallback | None = None,
    divergence: DivergenceMonitor | None = None,
    info: dict[str, Any] | None = None,
) -> SimulationLog:
    """Drive ``robot`` with ``controller`` for ``duration`` seconds of the robot's time.

    The controller is reset with the first reading (zero velocity estimate).
    Every reading after is a step with the period the robot's time stamps
    measure (:meth:`AdmittanceController.step`'s ``dt``). The torque sent is
    the controller's less what the drives add (:meth:`RobotInterface.added
    <sensorless_admittance.hardware.RobotInterface.added>`), so the joints
    receive the controller's torque, the one its observer is told.

    On a fault (:attr:`Status.FAULT <sensorless_admittance.Status.FAULT>`) the
    controller commands its controlled stop; once that has brought the arm to
    rest (:attr:`AdmittanceController.stopped`: as observed while the samples
    are trusted, as modelled after), or after :data:`STOP_TIME`, the robot is
    stopped (a Franka's brakes take over) and the run ends, past its
    ``duration`` if need be. A torque that holds a configuration on no
    feedback holds it for a moment only (gravity pulls an arm away from most
    of them), so the stop ends as soon as the arm is at rest. Whatever ends the run (its end, a
    fault, an exception, Ctrl-C), ``robot.stop()`` has been called when this
    returns or raises.

    Python's garbage collector is off while the loop runs (a collection first, and
    the collector as it was after): a full collection in a long-lived process takes
    tens to hundreds of milliseconds (0.7 s for 3 million objects), missed periods at
    1 kHz, which the controller takes for a stalled loop (a FAULT) and a Franka aborts
    on. The step allocates nothing that needs it (reference counting frees the rest).

    Args:
        controller: The controller (its model is the robot's).
        robot: The robot (:class:`~sensorless_admittance.hardware.RobotInterface`).
        duration: How long [s] (the robot's time).
        reference: Optional ``reference(t) -> dict`` of
            :meth:`AdmittanceController.set_reference` arguments, called before
            every step; default: hold the pose of the first reading.
        progress: Optional callback with the fraction done, about 100 times.
        callback: Optional ``callback(t, q, wrench, controller)`` after every step.
        divergence: Bounds beyond which the run stops with a
            :class:`~sensorless_admittance.exceptions.DivergenceError`
            (:class:`~sensorless_admittance.simulation.DivergenceMonitor`).
        info: Extra entries of the log's ``info``.

    Returns:
        The log, one row per step (the truth where the robot is simulated; the
        measured positions, the reported velocities and the robot's own wrench
        estimate, NaN where none, on a real one).

    Raises:
        DivergenceError: The run diverged; its ``log`` holds the run so far.
        SimulationInterrupted: Ctrl-C, with the run so far.
    """
    if not isinstance(controller, AdmittanceController):
        raise InvalidArgumentError("controller", "an AdmittanceController", controller)
    if not isinstance(robot, RobotInterface):
        raise InvalidArgumentError("robot", "a RobotInterface", robot)
    duration = positive_real(duration, "duration")
    model = controller.robot
    nominal = robot.dt
    if abs(nominal - controller.dt) > 1e-9 * nominal:
        raise ModelMismatchError(
            f"the controller runs at {controller.dt:g} s and the robot at {nominal:g} s: "
            "build the controller with the robot's period"
        )
    # rows for periods down to half the nominal one, and a controlled stop at the end; the
    # log is cut to the steps taken
    capacity = int(math.ceil(2.0 * (duration + STOP_TIME) / nominal)) + 2
    meta = {"observer": type(controller.observer).__name__, "dt": nominal, **(info or {})}
    log = SimulationLog.for_robot(capacity, model, meta)
    every = max(1, int(round(duration / nominal)) // 100)
    nan6 = np.full(6, np.nan)
    nan_v = np.full(model.nv, np.nan)
    watch = None if divergence is None else divergence.watch(controller)
    clock = time.perf_counter
    set_reference, step_record, record_step = (
        controller.set_reference, controller.step_record, log.record_step,
    )  # fmt: skip
    read, write, added, truth_of = robot.read, robot.write, robot.added, robot.truth
    reported = False  # whether a real robot reported a wrench estimate of its own
    end = duration - 0.5 * nominal  # the last step is the first at or past it
    bare = robot.drives is Drives.NOTHING
    k, t, last, truth, fault_at = 0, 0.0, 0.0, None, None
    collecting = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        reading = robot.start()
        start = last = reading.time
        while True:
            t = reading.time - start
            if reference is not None and k:
                set_reference(**reference(t))
            t0 = clock()
            if k:
                controller.step(reading.q, reading.time - last)
            else:
                controller.reset(reading.q)
                if reference is not None:
                    set_reference(**reference(t))
            elapsed = clock() - t0
            last = reading.time
            rec = step_record()
            if int(rec.status) & _FAULT:  # the controlled stop, to its end, past the run's
                fault_at = t if fault_at is None else fault_at
                done = controller.stopped or t - fault_at >= STOP_TIME or k + 1 == capacity
            else:
                done = t >= end or k + 1 == capacity
            if not done:  # the torque first, the bookkeeping while the robot applies it
                write(rec.tau if bare else rec.tau - added(reading))  # (a view: valid in the call)
            truth = truth_of()
            if truth is None:  # a real robot: what it measures, and the model's hand pose
                q, v = reading.q, nan_v if reading.v is None else reading.v
                wrench = nan6 if reading.wrench is None else reading.wrench
                reported = reported or reading.wrench is not None
                position, rotation = rec.position, rec.rotation
            else:
                q, v, position, rotation, wrench = truth
            record_step(k, t, q, v, reading.q, position, rotation, wrench, rec, elapsed)
            if watch is not None:
                try:
                    watch.check(t, q, v if truth is not None else rec.velocity, position,
                                rotation, rec)  # fmt: skip
                except Exception as exc:
                    exc.log = log.head(k + 1)  # type: ignore[attr-defined]
                    raise
            if callback is not None:
                callback(t, q, log.wrench[k], controller)
            if progress is not None and k % every == 0:
                progress(min(t / duration, 1.0))
            k += 1
            if done:
                break
            reading = read()
    except KeyboardInterrupt:
        robot.stop()
        raise SimulationInterrupted(t, log.head(k)) from None  # rows < k are whole
    except BaseException as exc:
        robot.stop()
        if getattr(exc, "log", None) is None:
            try:
                exc.log = log.head(k)  # type: ignore[attr-defined]
            except AttributeError:  # an exception type that takes no attributes
                pass
        raise
    finally:
        if collecting:
            gc.enable()
    robot.stop()
    if progress is not None:
        progress(1.0)
    if k and truth is None:  # what the log's wrench is (plots say it)
        log.info["wrench"] = "robot's own estimate" if reported else "unknown"
    return log.head(k)
