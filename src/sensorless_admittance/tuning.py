"""Observer gains from what the user knows: the encoder, the period, the force bandwidth.

With an exact model, what is left of a force estimate's error is the encoder's: its
quantisation (``Δ²/12`` for a step ``Δ``) and its noise, differentiated twice by the
observer. A faster estimate passes more of it. :func:`tune_observer` takes the speed
a user needs, as the 10–90 % rise time of the estimate after a step in the external
force (or as the bandwidth of the first-order lag with that rise time,
``0.35 / rise_time``), and returns the gains of observer ``name`` that meet it, with
the noise the encoder then leaves. Each observer is tuned by its one bandwidth (the
momentum observer by its gain, its velocity cut-off at the default 10 K); what else
it has (the ESMO's η and ε, the Kalman observer's disturbance model) is given and kept.

Both are computed on one joint of the observer as it runs (its own kernels, at the
period): the per-joint filter sees ``q̈ = a + d`` with ``a`` the model's acceleration,
so a step in ``d`` (``M⁻¹`` times a step in the torque) and white noise on ``q`` are
all that is needed, whatever the arm. The torque noise is ``M`` times the per-joint
noise; the force noise ``(Jᵀ)⁺`` times that.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._validation import positive_real
from .exceptions import InvalidArgumentError, ParameterError, ParameterWarning
from .observers.base import Observer
from .observers.registry import OBSERVERS, make_observer
from .robot import RobotModel

TWENTY_BITS = 2.0 * math.pi / 2**20
"""One count of a 20-bit encoder [rad]."""

#: The step in the per-joint disturbance the rise time is measured on [rad/s²] (the
#: ESMO's response depends on it; a 10 N push at a Panda's hand is 2-10 rad/s²).
STEP = 5.0

#: The slowest an estimate is tuned to rise [s].
MAX_RISE_TIME = 1.0

#: The fastest the observers are tuned: ``bandwidth · dt`` at most this (beyond 0.3,
#: the range the accuracy tests cover, the observers warn when they are set up).
MAX_OMEGA_DT = 1.0


@dataclass(frozen=True)
class ObserverTuning:
    """Gains for an observer, and what they give.

    Attributes:
        name: The observer's name in the registry.
        params: Its constructor's arguments (``make_observer(name, robot, **params)``).
        rise_time: 10–90 % rise time of the estimate after a step in the force [s].
        noise: Standard deviation of the per-joint disturbance estimate ``d̂`` the
            encoder leaves [rad/s²] (``τ̂_ext``'s is ``M`` times it).
        dt: The period it is tuned for [s].
    """

    name: str
    params: dict[str, Any]
    rise_time: float
    noise: float
    dt: float
    robot: RobotModel = field(repr=False, compare=False)

    @property
    def force_bandwidth(self) -> float:
        """``0.35 / rise_time`` [Hz]: the first-order lag's bandwidth with that rise time."""
        return 0.35 / self.rise_time

    def make(self) -> Observer:
        """A new observer with these gains, on the robot it was tuned for."""
        return make_observer(self.name, self.robot, **self.params)


def rise_time_of(d: np.ndarray, h: float, level: float) -> float:
    """The 10–90 % rise time of ``d`` towards ``level`` (interpolated between samples)."""

    def crossing(share: float) -> float:
        k = int(np.argmax(d >= share * level))
        if d[k] < share * level:
            return math.inf
        if k == 0:
            return 0.0
        return (k - 1 + (share * level - d[k - 1]) / (d[k] - d[k - 1])) * h

    start = crossing(0.1)
    return math.inf if math.isinf(start) else crossing(0.9) - start


def _step_response(observer: Observer, h: float) -> np.ndarray:
    """``d̂`` after a step of :data:`STEP` in ``d``, over samples enough for it to settle."""
    samples = max(int(20.0 / (observer.bandwidth * h)), 200)
    while samples < 2000 / (observer.bandwidth * h) + 4000:
        t = np.arange(1, samples + 1) * h
        d = observer.disturbance_response(0.5 * STEP * t**2, h)
        tail = d[-samples // 4 :]
        if np.ptp(tail) < 1e-3 * STEP and tail[-1] > 0.9 * STEP:  # settled
            return d
        samples *= 2
    raise ParameterError("observer", type(observer).__name__, "an observer whose estimate settles")


def observer_response(
    observer: Observer,
    *,
    dt: float = 1e-3,
    encoder_resolution: float = TWENTY_BITS,
    encoder_noise: float = 0.0,
) -> tuple[float, float]:
    """What an observer as built gives on one joint: its rise time and its noise.

    Args:
        observer: Any observer (its own state is untouched).
        dt: The period [s].
        encoder_resolution: The encoder's step [rad] (see :func:`tune_observer`).
        encoder_noise: The encoder's noise besides, standard deviation [rad].

    Returns:
        The 10–90 % rise time of ``d̂`` after a step in ``d`` [s], and the standard
        deviation of ``d̂`` the encoder leaves [rad/s²].
    """
    if not isinstance(observer, Observer):
        raise InvalidArgumentError("observer", "an Observer", observer)
    h = positive_real(dt, "dt")
    res = positive_real(encoder_resolution, "encoder_resolution", allow_zero=True)
    noise_var = res**2 / 12.0 + positive_real(encoder_noise, "encoder_noise", allow_zero=True) ** 2
    return _rise_and_noise(observer, h, noise_var)


def _rise_and_noise(observer: Observer, h: float, noise_var: float) -> tuple[float, float]:
    step = _step_response(observer, h)
    rise, samples = rise_time_of(step, h, STEP), step.size
    if observer.linear_in_q:  # the impulse response's energy times the variance
        impulse = np.zeros(samples)
        impulse[0] = 1.0
        noise = math.sqrt(noise_var * float(np.sum(observer.disturbance_response(impulse, h) ** 2)))
    else:  # (the ESMO's switching): simulated
        draws = np.random.default_rng(0).standard_normal(max(10 * samples, 20_000))
        draws *= math.sqrt(noise_var)
        noise = float(np.std(observer.disturbance_response(draws, h)[samples:]))
    return rise, noise


def _rise_only(name: str, robot: RobotModel, params: dict[str, Any], h: float) -> float:
    """The rise time, or infinity where the estimate does not settle (too fast for ``h``)."""
    try:
        return rise_time_of(_step_response(_built(name, robot, params), h), h, STEP)
    except ParameterError:
        return math.inf


def _built(name: str, robot: RobotModel, params: dict[str, Any]) -> Observer:
    with warnings.catch_warnings():  # bandwidth x dt past 0.3: tuned all the same
        warnings.simplefilter("ignore", ParameterWarning)
        return make_observer(name, robot, **params)


def _params(name: str, w: float, fixed: dict[str, Any]) -> dict[str, Any]:
    """The observer's gains for one bandwidth-like number ``w``, and ``fixed``.

    The momentum observer's ``w`` is its gain, its velocity cut-off kept at its default
    10 K: narrower ones pass less noise but lag (review: K = 117 with a 234 rad/s
    cut-off rang for 0.3 s on the paper's arm, k1 = k2 = 200).
    """
    return {("gain" if name == "momentum" else "omega"): w, **fixed}


def tune_observer(
    robot: RobotModel,
    name: str,
    *,
    dt: float = 1e-3,
    encoder_resolution: float = TWENTY_BITS,
    encoder_noise: float = 0.0,
    force_bandwidth: float | None = None,
    rise_time: float | None = None,
    **fixed: Any,
) -> ObserverTuning:
    """The gains of observer ``name`` for a force bandwidth, and the encoder noise left.

    Args:
        robot: The robot model (the observer is built on it).
        name: An observer of :func:`~sensorless_admittance.available_observers`.
        dt: The control period [s].
        encoder_resolution: The encoder's step ``Δ`` [rad] (its quantisation is a noise
            of variance ``Δ²/12``); 0 for none.
        encoder_noise: Standard deviation of the encoder's noise besides [rad] (a noise
            uniform within ``±b`` has ``b/√3``).
        force_bandwidth: The bandwidth wanted [Hz], as a rise time ``0.35 / f``.
        rise_time: Or the 10–90 % rise time itself [s] (give one of the two), at most
            :data:`MAX_RISE_TIME`.
        **fixed: The observer's other constructor arguments, kept as given (the ESMO's
            ``eta``, ``eps``; the Kalman observer's ``disturbance``).

    Returns:
        The tuning: ``params`` for :func:`~sensorless_admittance.make_observer`, the
        rise time reached (within 1 % of the one asked) and the noise left.

    Raises:
        ParameterError: An unknown observer, no noise at all (every bandwidth is
            free), neither or both of ``force_bandwidth`` and ``rise_time``, a rise
            time slower than :data:`MAX_RISE_TIME`, faster than the observer reaches
            with a settled estimate at ``bandwidth · dt ≤ 1``, or one it cannot meet
            within 1 % (the ESMO's switching rings where its bandwidth is low); in
            ``fixed``, the argument it is tuned by or one the observer does not take.
    """
    if not isinstance(robot, RobotModel):
        raise InvalidArgumentError("robot", "a RobotModel", robot)
    if not isinstance(name, str) or name not in OBSERVERS:
        raise ParameterError("observer", name, f"one of {list(OBSERVERS)}")
    h = positive_real(dt, "dt")
    res = positive_real(encoder_resolution, "encoder_resolution", allow_zero=True)
    sigma = positive_real(encoder_noise, "encoder_noise", allow_zero=True)
    noise_var = res**2 / 12.0 + sigma**2
    if noise_var == 0.0:
        raise ParameterError(
            "encoder_resolution", res, "a step or a noise above 0: without either, any "
            "bandwidth is free of noise and nothing chooses the gains",
        )  # fmt: skip
    tuned = "gain" if name == "momentum" else "omega"
    if tuned in fixed:
        raise ParameterError(tuned, fixed[tuned], f"not given: it is what {name} is tuned by")
    try:
        _built(name, robot, _params(name, 100.0, fixed))
    except TypeError as exc:  # an argument the observer does not take
        raise ParameterError("fixed", sorted(fixed), f"arguments {name} takes ({exc})") from None
    if (force_bandwidth is None) == (rise_time is None):
        raise ParameterError(
            "force_bandwidth", force_bandwidth, "one of force_bandwidth [Hz] or rise_time [s]"
        )
    target = (
        0.35 / positive_real(force_bandwidth, "force_bandwidth")
        if force_bandwidth is not None
        else positive_real(rise_time, "rise_time")
    )
    if target > MAX_RISE_TIME:
        raise ParameterError(
            "rise_time", target, f"at most {MAX_RISE_TIME:g} s (a force bandwidth of "
            f"{0.35 / MAX_RISE_TIME:g} Hz or more): a slower estimate is no force estimate",
        )  # fmt: skip
    top = MAX_OMEGA_DT / h

    def rise_at(w: float) -> float:
        return _rise_only(name, robot, _params(name, w, fixed), h)

    fast = rise_at(top)
    if math.isinf(fast):  # the fastest whose estimate settles at h: halve, then bisect
        bad, good = top, top / 2.0
        while math.isinf(rise_at(good)):
            bad, good = good, good / 2.0
            if good < 1e-3 / h:
                raise ParameterError("observer", name, f"an observer that settles at dt={h:g} s")
        for _ in range(12):
            mid = math.sqrt(bad * good)
            bad, good = (mid, good) if math.isinf(rise_at(mid)) else (bad, mid)
        top, fast = good, rise_at(good)
    if fast > target:
        raise ParameterError(
            "rise_time", target, f"at least {fast:.4g} s: {name} reaches no faster at "
            f"dt={h:g} s (bandwidth x dt <= {top * h:.3g})",
        )  # fmt: skip
    lo, hi = min(0.1 / target, top), top  # (at 0.1 / rise time every one is slower)
    for _ in range(60):  # bisection on log ω: the rise time falls as ω grows
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if rise_at(mid) > target else (lo, mid)
        if hi / lo < 1.0 + 1e-4:
            break
    params = _params(name, hi, fixed)
    rise, noise = _rise_and_noise(_built(name, robot, params), h, noise_var)
    if abs(rise / target - 1.0) > 0.01:  # (no settled estimate there: too slow for it)
        raise ParameterError(
            "rise_time", target, f"one {name} reaches: at {rise:.4g} s its estimate no "
            "longer settles (a switching observer's limit cycle, or a bandwidth too low)",
        )  # fmt: skip
    return ObserverTuning(name, params, rise, noise, h, robot)
