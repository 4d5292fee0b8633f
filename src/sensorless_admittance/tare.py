r"""Tare and the model hand-over: what of the force estimate the admittance is not given.

:meth:`~sensorless_admittance.AdmittanceController.tare` takes the residual's
short-time mean (about 50 ms) as the estimate's zero, a joint torque; a model
change (``set_payload``) moves the estimate by what the new model explains, and
that change reaches the admittance faded in over ``handover`` seconds. The
admittance is given

.. math:: \tau = \hat\tau_{ext} - o, \qquad F = \hat F - J^{+T} o, \qquad
          o = \tau_{tare} - \Delta\tau\,\frac{t_{left}}{T_{handover}}

A weight that appears while the hand is free to move vertically (hand
guiding: no stiffness along gravity) would be followed down at ``F / C_d``
for ever: :func:`watch_weight` takes a steady downward force (its 20 ms
mean below ``−level`` along gravity, its horizontal part under a quarter of
it, changing by less than a quarter for ``steady`` seconds) as a payload's
weight and tares it, so the arm holds it where it is.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._jit import kernel, layout, take


class TareParams(NamedTuple):
    """Attributes: ``s = [mean gain, hand-over time, dt, the mean's window]`` (4,)."""

    s: np.ndarray


class TareState(NamedTuple):
    """The residual's mean, the tare, the hand-over in progress, and scratch.

    Attributes:
        torque_mean: The residual's short-time mean (n,) [N·m].
        tare: The zero taken (n,) [N·m]; ``has_tare`` (1,) (int) says whether there is one.
        handover: The estimate change of a model change, fading in (n,) [N·m].
        handover_left: Time left of the fade (1,) [s].
        offset: Scratch (n,).
        torque: The tared torque (n,) [N·m].
        age: How long the mean has run since it was set (1,) [s].
    """

    torque_mean: np.ndarray
    tare: np.ndarray
    has_tare: np.ndarray
    handover: np.ndarray
    handover_left: np.ndarray
    offset: np.ndarray
    torque: np.ndarray
    age: np.ndarray


@layout
def tare_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int
) -> tuple[TareParams, TareState, int, int]:
    """The records in the step's buffers."""
    s, ob = take(B, ob, 4)
    torque_mean, ob = take(B, ob, n)
    tare, ob = take(B, ob, n)
    has_tare, oi = take(ints, oi, 1)
    handover, ob = take(B, ob, n)
    handover_left, ob = take(B, ob, 1)
    offset, ob = take(B, ob, n)
    torque, ob = take(B, ob, n)
    age, ob = take(B, ob, 1)
    state = TareState(torque_mean, tare, has_tare, handover, handover_left, offset, torque, age)
    return TareParams(s), state, ob, oi


class WeightParams(NamedTuple):
    """The weight watch's settings.

    Attributes: ``s = [mean gain, level [N], share, steady [s], dt [s]]`` (5,);
    ``down``, the world's downward unit vector on each translational task axis, 0
    on the others (m,); ``linear``, 1 on the translational axes (m,); ``on`` (1,) (int).
    """

    s: np.ndarray
    down: np.ndarray
    linear: np.ndarray
    on: np.ndarray


class WeightState(NamedTuple):
    """The weight watch's state.

    Attributes: ``mean``, the tared wrench's 20 ms mean (m,); ``torque``, the residual's
    (n,); ``scalars = [steady time, the downward force it began at]`` (2,); ``held``
    (1,) (int): 1 once a weight was tared; ``step``, what the tare took off the wrench
    then (m,).
    """

    mean: np.ndarray
    torque: np.ndarray
    scalars: np.ndarray
    held: np.ndarray
    step: np.ndarray


@layout
def weight_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int, m: int
) -> tuple[WeightParams, WeightState, int, int]:
    """The weight watch's records in the step's buffers."""
    s, ob = take(B, ob, 5)
    down, ob = take(B, ob, m)
    linear, ob = take(B, ob, m)
    on, oi = take(ints, oi, 1)
    mean, ob = take(B, ob, m)
    torque, ob = take(B, ob, n)
    scalars, ob = take(B, ob, 2)
    held, oi = take(ints, oi, 1)
    step, ob = take(B, ob, m)
    state = WeightState(mean, torque, scalars, held, step)
    return WeightParams(s, down, linear, on), state, ob, oi


# what watch_weight() returns
NO_WEIGHT = 0
WEIGHT = 1  # held
NEW_WEIGHT = 2  # held from this period: ws.step is what the tare took off the wrench


@kernel
def watch_weight(wp: WeightParams, ws: WeightState, ts: TareState, torque: np.ndarray,
                 wrench: np.ndarray, J_pinv: np.ndarray) -> int:  # fmt: skip
    """Take this period's residual and tared wrench (see the module).

    ``NO_WEIGHT``, ``WEIGHT`` (held), or ``NEW_WEIGHT``: tared from this
    period on, ``wrench`` and ``ts.torque`` tared with it already.
    """
    gain = wp.s[0]
    for a in range(wrench.size):
        ws.mean[a] += gain * (wrench[a] - ws.mean[a])
    for j in range(torque.size):
        ws.torque[j] += gain * (torque[j] - ws.torque[j])
    if ws.held[0]:
        return WEIGHT
    down = 0.0
    lin2 = 0.0
    for a in range(wrench.size):
        down += ws.mean[a] * wp.down[a]
        if wp.linear[a]:
            lin2 += ws.mean[a] * ws.mean[a]
    share = wp.s[2]
    sc = ws.scalars
    if down > wp.s[1] and lin2 - down * down < (share * down) ** 2:
        if sc[0] == 0.0 or abs(down - sc[1]) > share * down:  # (again) from here
            sc[0] = wp.s[4]
            sc[1] = down
        else:
            sc[0] += wp.s[4]
        if sc[0] >= wp.s[3]:  # steady: a weight, tared (the residual's whole mean)
            n = torque.size
            for a in range(wrench.size):  # this period's wrench too: what the new zero takes
                d = 0.0
                for j in range(n):
                    d += J_pinv[j, a] * (ws.torque[j] - ts.offset[j])
                ws.step[a] = d
                wrench[a] -= d
                ws.mean[a] -= d
            for j in range(n):
                ts.tare[j] = ws.torque[j]
                ts.torque[j] = torque[j] - ws.torque[j]
            ts.has_tare[0] = 1
            ws.held[0] = 1
            return NEW_WEIGHT
    else:
        sc[0] = 0.0
    return NO_WEIGHT


@kernel
def tared(
    tp: TareParams,
    ts: TareState,
    torque: np.ndarray,
    wrench: np.ndarray,
    J_pinv: np.ndarray,
    wrench_out: np.ndarray,
) -> None:
    """The estimate less the offset: ``ts.torque`` and ``wrench_out``; the mean advances."""
    n, m = torque.size, wrench.size
    gain = tp.s[0]
    for j in range(n):
        ts.torque_mean[j] += gain * (torque[j] - ts.torque_mean[j])
    ts.age[0] += tp.s[2]
    offset = ts.has_tare[0] != 0
    off = ts.offset
    for j in range(n):
        off[j] = ts.tare[j] if offset else 0.0
    if ts.handover_left[0] > 0.0:
        ts.handover_left[0] = max(ts.handover_left[0] - tp.s[2], 0.0)
        share = ts.handover_left[0] / tp.s[1]
        for j in range(n):
            off[j] += -ts.handover[j] * share
        offset = True
    for j in range(n):
        ts.torque[j] = torque[j] - off[j] if offset else torque[j]
    for a in range(m):
        if offset:
            s = 0.0
            for j in range(n):
                s += J_pinv[j, a] * off[j]
            wrench_out[a] = wrench[a] - s
        else:
            wrench_out[a] = wrench[a]
