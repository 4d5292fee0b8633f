"""What happened in a control step: a set of flags, one integer per step.

The controller reports, after every ``reset`` and ``step``, which of its
safety mechanisms acted (:attr:`AdmittanceController.status`); the simulator
logs it (``SimulationLog.status``). Flags combine: ``status & Status.FAULT``.
"""

from __future__ import annotations

import enum


class Status(enum.IntFlag):
    """Flags of one control step (``Status(0)``: nothing to report)."""

    TORQUE_SATURATED = 1
    """The torque was clipped to the joint torque limits."""
    RATE_LIMITED = 2
    """The torque change was limited to ``torque_rate_limit · dt``."""
    SAMPLE_REJECTED = 4
    """The measured positions were implausible (not finite, a jump, beyond a limit, frozen);
    the observer predicted through them."""
    NEAR_SINGULAR = 8
    """``σ_min(J)`` is below the robot's ``singularity_threshold``."""
    JOINT_LIMIT = 16
    """A joint was slowed or stopped near its position limit."""
    REFERENCE_SATURATED = 32
    """The reference was held back: shaped (velocity or acceleration limit) or out of reach."""
    FAULT = 64
    """The controller is in a fault state: it commands a controlled stop until ``reset``
    (gravity, modelled friction and joint damping on the last trusted state)."""
    CONTACT = 128
    """The external-force estimate is past a contact threshold (flagged only)."""
    COLLISION = 256
    """A collision threshold was crossed: the task stopped where the hand was caught (the
    hand stays compliant), until ``resume()``."""
    DAMPING_RAISED = 512
    """The contact-stability mechanism has raised the admittance damping
    (:class:`~sensorless_admittance.ContactStability`)."""
    PERIOD = 1024
    """The measured period was not in ``(0, 3 dt]`` (a stalled loop, a missed deadline, a
    clock that went back): a fault."""

    SAMPLE_FROZEN = 2048
    """The sample was the last one again on every joint while the arm was predicted to move
    (a frozen encoder): rejected (with ``SAMPLE_REJECTED``)."""

    TAKEOVER = 4096
    """An arm taken over moving (``reset(q0)`` on a moving arm, or ``reset(q0, v0)``): its
    motion measured (gravity held), then brought to rest, before the task starts."""

    WEIGHT_HELD = 8192
    """A steady downward force appeared while the hand was free to move along gravity
    (hand guiding): taken as a payload's weight and tared, so the arm holds it where it
    is, until ``untare``, ``tare``, ``set_payload`` or ``reset``."""

    LIMIT_CYCLE = 16384
    """A limit cycle: the force estimate went on oscillating with the admittance damping
    at its contact-stability maximum (:class:`~sensorless_admittance.ContactStability`'s
    ``limit_swings``), or a joint swung back and forth faster than a hand moves it
    (:func:`~sensorless_admittance.supervision.swinging`, always on): friction the model
    lacks, a contact too stiff, an unstable loop. A fault."""

    OVERSPEED = 32768
    """A joint's velocity estimate stayed past 110 % of its velocity limit for
    ``max_rejections`` periods (the joint guard holds 90 %): the arm is not under
    control; a fault."""

    def names(self) -> list[str]:
        """Names of the flags that are set."""
        return [flag.name.lower() for flag in Status if flag & self and flag.name]

    def __str__(self) -> str:
        """The flags set, ``"NEAR_SINGULAR|JOINT_LIMIT"``, or ``"OK"``: what a user reads."""
        return "|".join(flag.name for flag in Status if flag & self and flag.name) or "OK"


OK = Status(0)
"""No flag set."""

# the flags as plain integers, for the kernels
TORQUE_SATURATED = int(Status.TORQUE_SATURATED)
RATE_LIMITED = int(Status.RATE_LIMITED)
SAMPLE_REJECTED = int(Status.SAMPLE_REJECTED)
NEAR_SINGULAR = int(Status.NEAR_SINGULAR)
JOINT_LIMIT = int(Status.JOINT_LIMIT)
REFERENCE_SATURATED = int(Status.REFERENCE_SATURATED)
FAULT = int(Status.FAULT)
CONTACT = int(Status.CONTACT)
COLLISION = int(Status.COLLISION)
DAMPING_RAISED = int(Status.DAMPING_RAISED)
PERIOD = int(Status.PERIOD)
SAMPLE_FROZEN = int(Status.SAMPLE_FROZEN)
TAKEOVER = int(Status.TAKEOVER)
WEIGHT_HELD = int(Status.WEIGHT_HELD)
LIMIT_CYCLE = int(Status.LIMIT_CYCLE)
OVERSPEED = int(Status.OVERSPEED)
