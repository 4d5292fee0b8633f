r"""Tare and the model hand-over: what of the force estimate the admittance is not given.

:meth:`~sensorless_admittance.AdmittanceController.tare` takes the residual's
short-time mean (about 50 ms) as the estimate's zero, a joint torque; a model
change (``set_payload``) moves the estimate by what the new model explains, and
that change reaches the admittance faded in over ``handover`` seconds. The
admittance is given

.. math:: \tau = \hat\tau_{ext} - o, \qquad F = \hat F - J^{+T} o, \qquad
          o = \tau_{tare} - \Delta\tau\,\frac{t_{left}}{T_{handover}}
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._jit import kernel, layout, take


class TareParams(NamedTuple):
    """Attributes: ``s = [mean gain, hand-over time, dt]`` (3,)."""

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
    """

    torque_mean: np.ndarray
    tare: np.ndarray
    has_tare: np.ndarray
    handover: np.ndarray
    handover_left: np.ndarray
    offset: np.ndarray
    torque: np.ndarray


@layout
def tare_views(
    B: np.ndarray, ints: np.ndarray, ob: int, oi: int, n: int
) -> tuple[TareParams, TareState, int, int]:
    """The records in the step's buffers."""
    s, ob = take(B, ob, 3)
    torque_mean, ob = take(B, ob, n)
    tare, ob = take(B, ob, n)
    has_tare, oi = take(ints, oi, 1)
    handover, ob = take(B, ob, n)
    handover_left, ob = take(B, ob, 1)
    offset, ob = take(B, ob, n)
    torque, ob = take(B, ob, n)
    state = TareState(torque_mean, tare, has_tare, handover, handover_left, offset, torque)
    return TareParams(s), state, ob, oi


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
