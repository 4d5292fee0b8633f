"""Contact that stays stable whatever the admittance was tuned for in free space.

An admittance tuned for free space (light ``M_d``, damping near critical) can
bounce off a stiff surface or limit-cycle on it: the observer's lag and the
inner loop's eat the damping the contact needs, and the stiffer the surface
the more. Measured on MuJoCo (``benchmarks/mujoco_contact.py``): a Panda and a
UR5 at ``M_d = 2`` kg, ``K_d = 800`` N/m, critically damped, ω = 100 rad/s,
k1 = k2 = 100, driven 20 mm into a surface at 20 mm/s, lost contact for 4 to
93 ms after touching it, and the Panda limit-cycled at 6 N peak to peak on the
stiffest one; a constant triple damping removed both.

:class:`ContactStability` watches the force estimate for what comes first in
such a contact, after the stability index of Dimeas & Aspragathos (2016),
which looks at the interaction force above the band a person moves in: the
estimate is band-passed (10–60 Hz by default), and while the band-passed
force exceeds a threshold (1 N) the admittance damping grows, geometrically
and the faster the larger the excess, up to ``max_factor`` (2) times the
user's, for what the mechanism exists for: an impact (the excess came with
the hand running into the force, a touch-down) at once, within a few
milliseconds, before the rebound that would throw the hand off; an
oscillation once the band-passed force has swung past the threshold one
way, the other and back on an axis (within ``quiet`` seconds of the last
excess), on its third swing: a push, and the estimate's ring after it, swing
once or twice. A push or a release in free space is one swing: the damping
stays the user's, and a hand guided with ``K_d = 0`` moves at ``F / C_d``
from the start (before, the step of a 5 N push halved its speed for 0.5 s).
After a touch-down (the hand was running into the force when the damping
started to rise) the raised damping holds while the contact lasts (the force
estimate, over about 50 ms, above ``contact_force``), and comes back to the
user's once the hand is out of contact: letting it fall in such a contact
would start the oscillation again, and one that grows slowly hides in the
estimate's noise until it is large. After anything else (a push on an arm at
rest) it comes back after ``quiet`` seconds without excess.

What it guarantees: the damping is never below the user's; it rises whenever
the band-passed force estimate exceeds the threshold, until it no longer does
or the factor reaches ``max_factor``; it does not fall while in a contact it
touched down on; it is the user's again ``quiet + release · log2(factor)``
seconds after the contact ends, or after the excess ends otherwise. An
oscillation that goes on at ``max_factor`` (``limit_swings`` swings past the
threshold there, the first included, on the axis it is largest on, each
half-cycle within a quarter of the one before and within the band, and none
peaking below half the first: a ring after an impact dies out, noise swings at random, a limit cycle
does neither) is a limit cycle the damping does not stop: the controller
reports it (``Status.LIMIT_CYCLE``) with a fault, and its controlled stop
(friction the model lacks, Stribeck's falling at low speed, drives an arm
at rest into one: without this it went on until the joints passed their
velocity limits several times over).

What it costs: in contact after a touch-down, and for about 0.5 s after an
oscillation, the hand responds to force up to ``max_factor`` times more
slowly (it moves at most at ``F / (s C_d)``, and its time constant
``s C_d / K_d`` is ``s`` times longer); pressing on while the reference keeps
moving into a surface at ``v`` adds up to ``(s − 1) C_d v`` to the force. In
free space, pushed or not, nothing. What it no longer catches: an obstacle
that strikes a hand at rest (no touch-down) gets the damping only if the hand
then oscillates against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._jit import kernel, layout, take
from ._validation import positive_real, readonly
from .exceptions import ParameterError
from .task import TaskSpace

__all__ = ["ContactStability", "ContactStabilizer", "StabilizerParams", "StabilizerState"]


@dataclass(frozen=True)
class ContactStability:
    """Settings of the contact-stability mechanism (see the module docstring).

    Attributes:
        threshold: Envelope of the band-passed force estimate that calls for
            more damping at once, an impact [N]; on rotational axes
            ``threshold · lever`` [N·m].
        band: The band watched, ``(low, high)`` [Hz]: above what a hand
            guiding the arm does, below what the observer passes.
        rate: How fast the damping grows while the envelope exceeds the
            threshold: ``d log2(s) / dt = rate · log2(envelope / threshold)``
            [1/s].
        max_factor: The largest factor on the user's damping.
        quiet: How long the envelope must stay below the threshold (and the
            hand out of a contact it touched down on) before the damping comes
            down [s].
        release: Time the damping takes to halve on its way back to the user's [s].
        contact_force: Force estimate (its linear part's norm, over about
            50 ms) below which the hand counts as out of contact [N].
        approach_speed: Speed of the hand into the force when the damping
            starts to rise [m/s] past which it is a touch-down on a surface:
            the raised damping then holds until the contact ends. Otherwise (a
            push on an arm at rest, or moving away) it comes down after
            ``quiet`` seconds without excess, in contact or not.
        lever: Length that turns the force levels into moment levels [m].
        limit_swings: Swings past the threshold at ``max_factor``, the first
            included, each half-cycle within a quarter of the one before and
            within the band, and peaking at least half as high as the first,
            that make a limit cycle: a fault (``Status.LIMIT_CYCLE``); 0: never (the
            supervisor's count of the joints' swings raises it too, whatever this is).
    """

    threshold: float = 1.0
    band: tuple[float, float] = (10.0, 60.0)
    rate: float = 60.0
    max_factor: float = 2.0
    quiet: float = 0.3
    release: float = 0.15
    contact_force: float = 1.0
    approach_speed: float = 0.005
    lever: float = 0.1
    limit_swings: int = 6

    def __post_init__(self) -> None:
        positive_real(self.threshold, "threshold")
        positive_real(self.rate, "rate")
        positive_real(self.quiet, "quiet", allow_zero=True)
        positive_real(self.release, "release")
        positive_real(self.contact_force, "contact_force")
        positive_real(self.approach_speed, "approach_speed", allow_zero=True)
        positive_real(self.lever, "lever")
        low, high = self.band
        if not (0 < low < high) or not np.isfinite(high):
            raise ParameterError("band", self.band, "0 < low < high [Hz]")
        if not np.isfinite(self.max_factor) or self.max_factor < 1.0:
            raise ParameterError("max_factor", self.max_factor, "finite and >= 1")
        swings = self.limit_swings
        if isinstance(swings, bool) or not isinstance(swings, int) or swings < 0:
            raise ParameterError("limit_swings", swings, "a whole number >= 0 (0: never)")


class StabilizerParams(NamedTuple):
    """The mechanism per period.

    Attributes:
        s: ``[hp, lp, release, grow, top, contact², mean gain, approach, quiet, dt,
            limit swings, shortest half-cycle]`` (12,): the high-pass and low-pass
            coefficients, the octaves per period down and (times ``log2`` of the
            excess) up, ``log2(max_factor)``,
            the contact level squared, the mean's gain, the approach speed, ``quiet``
            [s], the period [s], the swings at the top that make a limit cycle (0: off),
            the shortest half-cycle of an oscillation in the band [s].
        weight: ``1 / level`` per task axis (m,).
        linear: 1 on the translational axes (m,).
        on: (1,) (int): 0 when the mechanism is off.
    """

    s: np.ndarray
    weight: np.ndarray
    linear: np.ndarray
    on: np.ndarray


class StabilizerState(NamedTuple):
    """The mechanism's state.

    Attributes: the filters' ``last``, ``high``, ``band`` and ``mean`` (m,);
    ``swing``, per axis the way it last swung past the threshold times the swings so
    far (0: none) (m,);
    ``scalars = [envelope, octaves, quiet time, time since a swing, swings at the top,
    this half-cycle's peak, the first counted one's, time since the last swing, the last
    half-cycle's length]`` (9,); ``flags = [touched down,
    primed, rising allowed, swings recorded, limit cycle]`` (5,) (int).
    """

    last: np.ndarray
    high: np.ndarray
    band: np.ndarray
    mean: np.ndarray
    swing: np.ndarray
    scalars: np.ndarray
    flags: np.ndarray


@layout
def stabilizer_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, m: int
) -> tuple[StabilizerParams, StabilizerState, int, int]:
    """The mechanism's records in the step's buffers."""
    s, ob = take(B, ob, 12)
    weight, ob = take(B, ob, m)
    linear, ob = take(B, ob, m)
    on, oi = take(ints, oi, 1)
    last, ob = take(B, ob, m)
    high, ob = take(B, ob, m)
    band, ob = take(B, ob, m)
    mean, ob = take(B, ob, m)
    swing, ob = take(B, ob, m)
    scalars, ob = take(B, ob, 9)
    flags, oi = take(ints, oi, 5)
    return (
        StabilizerParams(s, weight, linear, on),
        StabilizerState(last, high, band, mean, swing, scalars, flags),
        ob,
        oi,
    )


@kernel
def stabilize(
    sp: StabilizerParams, ss: StabilizerState, wrench: np.ndarray, hand: np.ndarray
) -> float:
    """Take this period's force estimate (and the hand's task velocity); the damping factor.

    ``ss.flags[4]`` becomes 1 (and stays, until :meth:`ContactStabilizer.reset`) on a
    limit cycle: ``limit_swings`` swings past the threshold at ``max_factor``.
    """
    m = wrench.size
    sc, p = ss.scalars, sp.s
    if not ss.flags[1]:  # no step from zero into the high-pass at the first sample
        for a in range(m):
            ss.last[a] = wrench[a]
        ss.flags[1] = 1
    hp, lp, mg = p[0], p[1], p[6]
    envelope = 0.0
    lin2 = 0.0
    for a in range(m):
        ss.high[a] *= hp
        ss.high[a] += hp * (wrench[a] - ss.last[a])
        ss.last[a] = wrench[a]
        ss.band[a] += lp * (ss.high[a] - ss.band[a])
        envelope = max(envelope, abs(ss.band[a] * sp.weight[a]))
        ss.mean[a] += mg * (wrench[a] - ss.mean[a])  # noise does not make contact
        if sp.linear[a]:
            lin2 += ss.mean[a] * ss.mean[a]
    sc[0] = envelope
    sc[7] += p[9]
    in_contact = lin2 >= p[5]
    fl = ss.flags
    if envelope > 1.0:
        begins = fl[3] == 0 or sc[3] > 0.0  # an excess begins (none the period before)
        sc[3] = 0.0
        if sc[1] == 0.0 and not fl[2]:  # not rising: does this excess call for it?
            if begins:  # a touch-down if the hand ran into the force as the excess began
                ff = 0.0
                fv = 0.0
                for a in range(m):
                    if sp.linear[a]:
                        ff += wrench[a] * wrench[a]
                        fv += wrench[a] * hand[a]
                norm = math.sqrt(ff)
                if norm > 0.0 and -fv / norm > p[7]:
                    fl[0] = 1
                    fl[2] = 1
        sc[5] = max(sc[5], envelope)  # the peak since the leading axis last swung
        lead = 0  # the axis the envelope is on
        for a in range(1, m):
            if abs(ss.band[a] * sp.weight[a]) > abs(ss.band[lead] * sp.weight[lead]):
                lead = a
        swung = False  # the leading axis swung this period
        for a in range(m):  # past the threshold one way, the other, and back: oscillating
            x = ss.band[a] * sp.weight[a]
            if abs(x) > 1.0:
                way = 1.0 if x > 0.0 else -1.0
                if ss.swing[a] * way < 0.0:  # the other way: one swing more
                    ss.swing[a] = way * (abs(ss.swing[a]) + 1.0)
                    if abs(ss.swing[a]) >= 3.0:
                        fl[2] = 1
                    if a == lead:
                        swung = True
                elif ss.swing[a] == 0.0:
                    ss.swing[a] = way
        if swung:  # one swing a period at most, on the axis the oscillation is largest on
            half = sc[7]  # the time since the last swing: this half-cycle's length
            if sc[1] >= p[4]:  # and the damping can rise no more: does it die out?
                # an oscillation swings at its own rate, noise at any: each half-cycle
                # within a quarter of the one before, and at least half the first's peak
                # (a half-cycle shorter than the band's is not the band's oscillation: 20-bit
                # encoders with 1e-5 rad of noise made the Panda's torque chatter at the rate
                # limit at rest, 6 ms half-cycles, and that faulted it in 1.6 s)
                steady = sc[8] > 0.0 and abs(half - sc[8]) <= 0.25 * sc[8] and half >= p[11]
                if sc[6] > 0.0 and sc[5] >= 0.5 * sc[6] and steady:
                    sc[4] += 1.0
                else:
                    sc[4] = 1.0  # the first at the top, or dying out, or irregular: anew
                    sc[6] = sc[5]
                if p[10] > 0.0 and sc[4] >= p[10]:
                    fl[4] = 1
            sc[8] = half
            sc[5] = sc[7] = 0.0
        fl[3] = 1  # swings recorded
        if sc[1] > 0.0 or fl[2]:
            sc[2] = 0.0
            sc[1] = min(sc[1] + p[3] * math.log2(envelope), p[4])
    elif sc[1] == 0.0:
        fl[2] = 0
        if fl[3]:  # swings that called for nothing, forgotten after `quiet`
            sc[3] += p[9]
            if sc[3] > p[8]:
                fl[3] = 0
                fl[0] = 0
                for a in range(m):
                    ss.swing[a] = 0.0
    elif sc[1] > 0.0:
        sc[3] += p[9]
        if sc[3] > p[8]:  # `quiet` without an excess: swings at the top counted afresh
            sc[4] = sc[5] = sc[6] = sc[8] = 0.0
        if not in_contact:
            ss.flags[0] = 0
        if ss.flags[0]:
            sc[2] = 0.0  # in a contact it touched down on: the damping holds
        else:
            sc[2] += p[9]
            if sc[2] > p[8]:  # back towards the user's damping
                sc[1] = max(sc[1] - p[2], 0.0)
                sc[4] = sc[5] = sc[6] = sc[8] = 0.0
                if sc[1] == 0.0:  # the episode ends
                    fl[2] = 0
                    fl[3] = 0
                    for a in range(m):
                        ss.swing[a] = 0.0
    return 2.0 ** sc[1]


class ContactStabilizer:
    """The mechanism's settings per period, and a view of its state.

    Args:
        settings: The :class:`ContactStability` settings.
        task: The task axes (translational ones get ``threshold``, rotational
            ones ``threshold · lever``).
        dt: Control period [s].
    """

    def __init__(self, settings: ContactStability, task: TaskSpace, dt: float):
        self.settings = settings
        dt = positive_real(dt, "dt")
        low, high = settings.band
        tau_low, tau_high = 1.0 / (2 * np.pi * low), 1.0 / (2 * np.pi * high)
        linear = task.rows < 3
        weight = 1.0 / np.where(linear, settings.threshold, settings.threshold * settings.lever)
        s = [
            tau_low / (tau_low + dt),  # first-order high-pass at `low`
            dt / (tau_high + dt),  # then first-order low-pass at `high`
            dt / settings.release,  # octaves per period on the way down
            settings.rate * dt,
            float(np.log2(settings.max_factor)),
            settings.contact_force**2,
            dt / (0.05 + dt),  # the estimate over about 50 ms, for the contact test
            settings.approach_speed,
            settings.quiet,
            dt,
            float(settings.limit_swings),
            0.5 / high,  # the shortest half-cycle within the band [s]
        ]
        self.params = StabilizerParams(
            readonly(np.array(s)),
            readonly(weight),
            readonly(linear.astype(float)),
            readonly(np.ones(1, np.int64)),
        )
        m = task.dim
        self.state = StabilizerState(
            np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(9),
            np.zeros(5, np.int64),
        )  # fmt: skip

    def reset(self) -> None:
        """Forget the signal and return to the user's damping."""
        st = self.state
        for arr in (st.high, st.band, st.mean, st.swing, st.scalars, st.flags):
            arr[:] = 0

    @property
    def envelope(self) -> float:
        """The band-passed force over the threshold, at the last step."""
        return float(self.state.scalars[0])

    @property
    def octaves(self) -> float:
        """``log2`` of the damping factor."""
        return float(self.state.scalars[1])

    @property
    def touched_down(self) -> bool:
        """Whether this episode began with the hand running into the force."""
        return bool(self.state.flags[0])

    @property
    def limit_cycle(self) -> bool:
        """Whether an oscillation went on at ``max_factor`` (``limit_swings`` swings)."""
        return bool(self.state.flags[4])

    @property
    def factor(self) -> float:
        """The factor on the user's damping (≥ 1)."""
        return float(2.0**self.octaves)

    def update(self, wrench: np.ndarray, hand_velocity: np.ndarray) -> float:
        """Take this period's force estimate; return the damping factor (:func:`stabilize`)."""
        w = np.asarray(wrench, float)
        return float(stabilize(self.params, self.state, w, np.asarray(hand_velocity, float)))
