r"""Identification from joint positions and applied torques only.

The arm's torque is the model's rigid-body torque plus what the model lacks:

.. math:: \tau = \mathrm{RNEA}_{model}(q, \dot q, \ddot q) + Y_p(q, \dot q, \ddot q)\,\pi_p
          + \tau_f(\dot q;\,\theta_f)

(plus ``I_j q̈_j`` per joint with ``armature=True``: the rotor inertia a
geared arm's URDF lacks) with ``π_p`` the payload's ten inertial parameters in
its parent joint's frame (mass, first moment ``m c``, rotational inertia about the joint origin, as
Pinocchio orders them; ``Y_p`` the matching columns of
``computeJointTorqueRegressor``) and ``θ_f`` the friction parameters. All ten are
needed even for a point mass: about the joint, a mass ``m`` at ``c`` has the
inertia ``m [c]ₓᵀ[c]ₓ``, and leaving it out biased the centre of mass by 16 mm.
``q̇`` and ``q̈`` come from the encoder readings by zero-phase low-pass filtering
(a Butterworth filter run forwards and backwards, ``scipy.signal.filtfilt``) and
central differences; the torques go through the same filter, so both sides keep
the same phase. A torque held from one sample to the next (a command) is first
taken at the sample as the mean of the two commands around it: the accelerations
the central differences give there are the ones those two caused. Viscous +
Coulomb friction is linear in its parameters: one least-squares solve. The
sigmoid model (Gaz et al. 2019) is not: a bounded nonlinear least-squares fit
(``scipy.optimize.least_squares``) starting from the linear one. With the
bodies, a convex program keeps them physical (``links``). The last ``holdout``
share of the samples is kept out of the fit and used to validate it.

scipy is imported by the functions that use it, not with this module: importing
``scipy.signal`` takes about 1.5 s, and ``import sensorless_admittance`` loads
this module whether or not anything is identified.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import positive_real
from ..exceptions import InvalidArgumentError, LogFileError, ParameterError
from ..friction import Friction, SigmoidFriction, ViscousCoulomb, friction_from_dict
from ..robot import RobotModel, find_frame

__all__ = ["IdentificationResult", "IdentifiedPayload", "ValidationReport", "identify"]

_FRICTION_MODELS = ("sigmoid", "viscous_coulomb")
_PAYLOAD_NAMES = [
    f"payload_{s}" for s in ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
]


def _payload_joint(robot: RobotModel, frame: str) -> tuple[int, pin.SE3]:
    model = robot.model
    f = model.frames[find_frame(model, frame)]
    if f.parentJoint == 0:
        raise ParameterError(
            "payload_frame", frame, "a frame on a moving body (this one is on the fixed base)"
        )
    return int(f.parentJoint), pin.SE3(f.placement)


def _payload_columns(
    robot: RobotModel, q: np.ndarray, v: np.ndarray, a: np.ndarray, joint: int
) -> np.ndarray:
    """``Y_p`` for the ten inertial parameters in ``joint``'s frame: (k, n, 10)."""
    model = robot.model
    data = model.createData()
    cols = slice(10 * (joint - 1), 10 * joint)
    out = np.empty((q.shape[0], robot.nv, 10))
    for i in range(q.shape[0]):
        out[i] = pin.computeJointTorqueRegressor(model, data, q[i], v[i], a[i])[:, cols]
    return out


def _friction_columns(v: np.ndarray, velocity_scale: float) -> np.ndarray:
    """Per joint ``[q̇, tanh(q̇ / v_s), 1]``, on that joint's rows only: (k, n, 3 n)."""
    k, n = v.shape
    out = np.zeros((k, n, 3 * n))
    idx = np.arange(n)
    out[:, idx, 3 * idx] = v
    out[:, idx, 3 * idx + 1] = np.tanh(v / velocity_scale)
    out[:, idx, 3 * idx + 2] = 1.0
    return out


def _regressor(
    robot: RobotModel,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    payload_frame: str | None,
    velocity_scale: float = 0.01,
) -> np.ndarray:
    """The linear identification regressor (payload and viscous-Coulomb friction), rows stacked."""
    parts = [_friction_columns(v, velocity_scale)]
    frame = robot.ee_frame if payload_frame is None else payload_frame
    joint, _ = _payload_joint(robot, frame)
    parts.insert(0, _payload_columns(robot, q, v, a, joint))
    Y = np.concatenate(parts, axis=2)
    return Y.reshape(-1, Y.shape[2])


PRIOR_SHARE = 0.2
"""The bodies' prior standard deviation, as a share of each URDF value (``links=True``)."""

PRIOR_OFFSET = 0.02
"""[m] And the centre-of-mass offset whose effect on the first moment and the
inertia is added to it."""

PAYLOAD_PRIOR = 10.0
"""How much wider the prior of the body carrying a fitted payload is (``links=True``):
the data fix what they see of the two, this the rest (without it a payload on a body
whose parameters the data see only in part came out at 14 kg where there was none)."""


def _prior_std(params: np.ndarray) -> np.ndarray:
    """Prior standard deviations of the bodies' ten parameters (njoints x 10)."""
    mass = np.abs(params[:, :1])
    com = np.linalg.norm(params[:, 1:4], axis=1, keepdims=True) / np.maximum(mass, 1e-9)
    d = PRIOR_OFFSET
    floor = np.hstack((
        np.full_like(mass, 0.01),  # [kg]
        np.repeat(mass * d + 1e-3, 3, axis=1),  # [kg·m]
        np.repeat(mass * d * (2.0 * com + d) + 1e-4, 6, axis=1),  # [kg·m²]
    ))  # fmt: skip
    return PRIOR_SHARE * np.abs(params) + floor


def _logistic(x: np.ndarray) -> np.ndarray:
    """``1 / (1 + exp(−x))`` without overflow for large ``|x|``."""
    return 0.5 * (1.0 + np.tanh(0.5 * x))


_PSEUDO = np.array([pin.PseudoInertia.FromDynamicParameters(e).toMatrix().ravel()
                    for e in np.eye(10)]).T  # fmt: skip
"""The pseudo-inertia ``[[½ tr(I) 𝟙 − I, m c], [m cᵀ, m]]`` (row-major, 16) as a linear map
of a body's ten parameters (``I`` about the frame's origin)."""


_ADMM_ITERATIONS = 50000  # (0.75 s took 16 000 on the Panda's; 2.2 s for all)


def _physical_fit(
    H: np.ndarray, g: np.ndarray, bodies: np.ndarray, lower: np.ndarray, tol: float = 1e-6
) -> np.ndarray:
    r"""``argmin ½ xᵀ H x − gᵀ x`` over physical bodies and ``x ≥ lower``.

    The first ``10 b`` entries of ``x`` are changes to ``bodies`` (b x 10). A body is
    physical exactly when its pseudo-inertia is positive definite (Wensing, Kim and
    Slotine 2017): each is held at or above a millionth of its URDF's trace (a
    linear matrix inequality), so the problem is convex and its minimum is the one.
    Solved by ADMM (Boyd et al. 2011, with their residual balancing of the penalty):
    the pseudo-inertias' and the bounded entries' copies are projected (eigenvalues
    raised to the floor, values clipped), the rest is one factorised linear solve.
    The answer is the projected copy's: physical, whatever the tolerance.
    """
    from scipy import linalg  # here, not at the top (see the module's doc)

    nb, n = bodies.shape[0], H.shape[0]
    boxed = np.flatnonzero(np.isfinite(lower))
    G = np.zeros((16 * nb + boxed.size, n))
    for i in range(nb):
        G[16 * i : 16 * i + 16, 10 * i : 10 * i + 10] = _PSEUDO
    G[16 * nb + np.arange(boxed.size), boxed] = 1.0
    J0 = (bodies @ _PSEUDO.T).reshape(nb, 4, 4)
    floor = 1e-6 * np.maximum(np.trace(J0, axis1=1, axis2=2), 1e-3)

    def project(v: np.ndarray) -> np.ndarray:
        out = np.empty_like(v)
        M = J0 + v[: 16 * nb].reshape(nb, 4, 4)
        w, V = np.linalg.eigh(0.5 * (M + M.transpose(0, 2, 1)))
        P = (V * np.maximum(w, floor[:, None])[:, None, :]) @ V.transpose(0, 2, 1)
        out[: 16 * nb] = (P - J0).ravel()
        out[16 * nb :] = np.maximum(v[16 * nb :], lower[boxed])
        return out

    GtG = G.T @ G
    x = linalg.lstsq(H, g)[0]  # (H may be singular: what neither data nor prior see)
    z = project(G @ x)
    u = np.zeros_like(z)
    rho = float(np.trace(H) / np.trace(GtG))
    factor = linalg.cho_factor(H + rho * GtG)
    primal = dual = math.inf
    for it in range(_ADMM_ITERATIONS):
        x = linalg.cho_solve(factor, g + rho * (G.T @ (z - u)))
        Gx, z_before = G @ x, z
        z = project(Gx + u)
        u += Gx - z
        primal = np.linalg.norm(Gx - z) / max(np.linalg.norm(Gx), np.linalg.norm(z), 1e-300)
        dual = np.linalg.norm(G.T @ (z - z_before)) / max(np.linalg.norm(G.T @ u), 1e-300)
        if primal < tol and dual < tol:
            break
        if it % 10 == 9 and max(primal, dual) > 10.0 * min(primal, dual):
            k = 2.0 if primal > dual else 0.5
            rho, u = rho * k, u / k
            factor = linalg.cho_factor(H + rho * GtG)
    else:
        warnings.warn(
            f"the fit within physical bodies stopped after {_ADMM_ITERATIONS} iterations "
            f"short of its tolerance {tol:g} (primal {primal:.1e}, dual {dual:.1e}): its "
            "bodies are physical, its minimum approximate",
            RuntimeWarning, stacklevel=3,
        )  # fmt: skip
    out = x.copy()  # the bodies and the bounded entries from the projected copy
    for i in range(nb):
        pseudo = J0[i] + z[16 * i : 16 * i + 16].reshape(4, 4)
        out[10 * i : 10 * i + 10] = _from_pseudo(pseudo) - bodies[i]
    out[boxed] = z[16 * nb :]
    return out


def _from_pseudo(J: np.ndarray) -> np.ndarray:
    """A body's ten parameters from its pseudo-inertia (4 x 4)."""
    sigma = J[:3, :3]
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array([J[3, 3], *J[:3, 3], inertia[0, 0], inertia[0, 1], inertia[1, 1],
                     inertia[0, 2], inertia[1, 2], inertia[2, 2]])  # fmt: skip


def _independent(flat: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Which columns of ``flat`` (rows, p) are independent of the ones before them (p,) (bool).

    QR of the column-normalised stacked regressor, in the columns' order: a column
    whose ``|R_ii|`` is below ``tol`` is (numerically) a combination of earlier ones.
    """
    from scipy import linalg  # here, not at the top (see the module's doc)

    norms = np.linalg.norm(flat, axis=0)
    used = norms > 1e-12 * max(float(norms.max()), 1e-300)
    out = np.zeros(flat.shape[1], dtype=bool)
    cols = np.flatnonzero(used)
    r = linalg.qr(flat[:, cols] / norms[cols], mode="r")[0]
    out[cols] = np.abs(np.diag(r)) > tol
    return out


def _sample_scores(
    rows: np.ndarray, residual: np.ndarray, sample: np.ndarray, k: int
) -> np.ndarray:
    """Each sample's score, the sum of ``rows[i] · residual[i]`` over its rows (k, p).

    ``sample`` gives each row's sample, in increasing order (rows of one sample adjacent).
    """
    out = np.zeros((k, rows.shape[1]))
    if sample.size:
        starts = np.flatnonzero(np.r_[True, sample[1:] != sample[:-1]])
        out[sample[starts]] = np.add.reduceat(rows * residual[:, None], starts, axis=0)
    return out


def _long_run_covariance(scores: np.ndarray, lag: int) -> np.ndarray:
    """The covariance of the scores' sum when neighbouring samples are correlated (p x p).

    ``Σ_l (1 − |l|/(lag + 1)) Σ_t s_t s_{t−l}ᵀ`` over ``|l| ≤ lag`` (Newey and West 1987,
    Bartlett weights), from the sums over every window of ``lag + 1`` samples.
    """
    p = scores.shape[1]
    padded = np.vstack((np.zeros((lag + 1, p)), scores, np.zeros((lag, p))))
    total = np.cumsum(padded, axis=0)
    windows = total[lag + 1 :] - total[: -(lag + 1)]
    return windows.T @ windows / (lag + 1)


def _normalised_condition(Y: np.ndarray) -> float:
    norms = np.linalg.norm(Y, axis=0)
    used = norms > 0
    return float(np.linalg.cond(Y[:, used] / norms[used]))


@dataclass(frozen=True)
class IdentifiedPayload:
    """A payload found by identification.

    Attributes:
        mass: Mass [kg].
        com: Centre of mass in ``frame`` (3,) [m].
        frame: The frame it is on.
        inertia: Rotational inertia about the centre of mass, ``frame`` axes
            (3 x 3) [kg·m²] (the least well determined part: check
            ``report.standard_errors``).
    """

    mass: float
    com: np.ndarray
    frame: str
    inertia: np.ndarray


@dataclass(frozen=True)
class ValidationReport:
    """How well the identified model predicts torques it was not fitted on.

    Attributes:
        rms_per_joint: Torque-prediction RMS error per joint on the held-out
            samples, identified model (n,) [N·m].
        rms_before: The same for the model before identification (n,) [N·m].
        standard_errors: Standard error of each fitted parameter, by name: the
            residual counted as noise correlated over 2/cutoff (Newey-West). Where
            the residual is the noise, the estimates scatter over noise draws by
            about as much. Where it is mostly a misfit the model lacks (a viscous-Coulomb
            fit of a smooth friction), that counts as noise too and they scatter less
            (0.42 of it). With the bodies, what the data do not determine keeps its
            prior's deviation (and does not scatter). A bias the residual does not
            show, such as a torque-constant scale, is not in it; on a log shorter than
            10 times 2/cutoff it is too small (``identify`` warns).
        condition_number: Condition number of the column-normalised linear
            regressor (scale-free; the regressor itself mixes units); with the bodies,
            of its base columns (what the data determine).
        samples: Samples fitted on and held out.
        times: The held-out samples' times (k,) [s], or ``None`` (a loaded result:
            the series are not written to files).
        measured: The torques they received, filtered as fitted (k, n) [N·m].
        predicted: What the identified model predicts there (k, n) [N·m].
        covariance: The fitted parameters' covariance, in ``parameters``' order (that
            of the fit without the physical constraints, the prior's share in it with
            the bodies), or ``None`` (a loaded result). With the bodies and a payload,
            the payload's body's rows are zero (its columns are the payload's); with
            the bodies and the sigmoid, the sigmoid's block is its own fit's, with no
            terms across.
    """

    rms_per_joint: np.ndarray
    rms_before: np.ndarray
    standard_errors: dict[str, float]
    condition_number: float
    samples: tuple[int, int]
    times: np.ndarray | None = None
    measured: np.ndarray | None = None
    predicted: np.ndarray | None = None
    covariance: np.ndarray | None = None


@dataclass(frozen=True)
class IdentificationResult:
    """What :func:`identify` found.

    Attributes:
        friction: The joint friction model.
        payload: The payload, or ``None`` when none was identified.
        report: Validation on held-out samples.
        parameters: Every fitted parameter, by name (a rotor inertia: what the fit
            added to the model's).
        armature: The rotor inertia per joint [kg·m²], the model's own and what the
            fit added (never below zero: with the bodies fitted the fit holds it there
            and the body takes the rest), or ``None`` when it was not fitted.
        inertial: Each joint's body's ten inertial parameters (njoints x 10, as
            ``RobotModel.inertial_parameters`` orders them): the model's and the
            fitted changes, or ``None`` when not fitted.
    """

    friction: Friction
    payload: IdentifiedPayload | None
    report: ValidationReport
    parameters: dict[str, float]
    armature: np.ndarray | None = None
    inertial: np.ndarray | None = None

    @property
    def unphysical(self) -> list[str]:
        """The bodies (their joints' names) whose parameters no physical body has.

        A mass ≤ 0, or an inertia about the centre of mass that is not positive
        definite or breaks the triangle inequalities. :func:`identify` fits within
        physical bodies, so it is empty for what it returns; a file written by an
        older version (before the fit was constrained) may list some. Empty when the
        bodies were not fitted.
        """
        if self.inertial is None:
            return []
        names = [k[len("body_") : -len("_m")] for k in self.parameters
                 if k.startswith("body_") and k.endswith("_m")]  # fmt: skip
        if len(names) != len(self.inertial):
            names = [f"joint {i + 1}" for i in range(len(self.inertial))]
        out = []
        for name, p in zip(names, self.inertial, strict=True):
            if p[0] <= 0.0:
                out.append(name)
                continue
            inertia = pin.Inertia.FromDynamicParameters(p).inertia
            eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
            if eig.min() <= 0.0 or 2.0 * eig.max() > eig.sum() * (1 + 1e-9):
                out.append(name)
        return out

    def apply(self, robot: RobotModel) -> RobotModel:
        """``robot`` with the identified friction, rotor inertia, bodies and payload.

        With the bodies fitted the payload is in its body's parameters already
        (:attr:`inertial`): it is not added again.
        """
        out = robot.with_friction(self.friction)
        if self.armature is not None:
            out = out.with_armature(self.armature)
        if self.inertial is not None:
            return out.with_inertial_parameters(self.inertial)
        p = self.payload
        if p is not None and p.mass > 0:
            sym = 0.5 * (p.inertia + p.inertia.T)
            physical = bool(np.linalg.eigvalsh(sym).min() >= 0.0)
            # a non-physical inertia (noise on a small one) is left out: the point mass stays
            out = out.with_payload(p.mass, p.com, sym if physical else None, frame=p.frame)
        return out

    @classmethod
    def load(cls, path: str | Path) -> IdentificationResult:
        """A result :meth:`to_dict` wrote as JSON (``identify``'s ``parameters.json``).

        Raises:
            LogFileError: Missing, unreadable or not such a file.
        """
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            pay, rep, rotor = data["payload"], data["report"], data.get("armature")
            payload = None if pay is None else IdentifiedPayload(
                float(pay["mass"]), np.array(pay["com"], float), str(pay["frame"]),
                np.array(pay["inertia"], float),
            )  # fmt: skip
            report = ValidationReport(
                np.array(rep["rms_per_joint"], float), np.array(rep["rms_before"], float),
                dict(rep["standard_errors"]), float(rep["condition_number"]),
                (int(rep["samples"][0]), int(rep["samples"][1])),
            )  # fmt: skip
            bodies = data.get("inertial")
            return cls(friction_from_dict(data["friction"]), payload, report,
                       dict(data.get("parameters", {})),
                       None if rotor is None else np.array(rotor, float),
                       None if bodies is None else np.array(bodies, float))  # fmt: skip
        except FileNotFoundError as exc:
            raise LogFileError(str(path), "no such file") from exc
        except (OSError, ValueError, KeyError, TypeError, IndexError, ParameterError) as exc:
            raise LogFileError(str(path), f"not an identification result ({exc!r})") from exc

    def to_dict(self) -> dict[str, Any]:
        """Parameters and report as plain data (JSON)."""
        payload = None
        if self.payload is not None:
            payload = {
                "mass": self.payload.mass,
                "com": self.payload.com.tolist(),
                "frame": self.payload.frame,
                "inertia": self.payload.inertia.tolist(),
            }
        rep = self.report
        return {
            "friction": self.friction.to_dict(),
            "payload": payload,
            "armature": None if self.armature is None else self.armature.tolist(),
            "parameters": self.parameters,
            "inertial": None if self.inertial is None else self.inertial.tolist(),
            "report": {
                "rms_per_joint": rep.rms_per_joint.tolist(),
                "rms_before": rep.rms_before.tolist(),
                "standard_errors": rep.standard_errors,
                "condition_number": rep.condition_number,
                "samples": list(rep.samples),
            },
        }


def _checked_log(
    robot: RobotModel, t: ArrayLike, q: ArrayLike, tau: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The log as float arrays, or a ParameterError naming what is wrong and what to pass."""
    n = robot.nv
    arrays = []
    for name, x, shape in (("t", t, "(k,)"), ("q", q, f"(k, {n})"), ("tau", tau, f"(k, {n})")):
        try:
            arr = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(name, x, f"an array of numbers of shape {shape}") from None
        if not np.all(np.isfinite(arr)):
            raise ParameterError(name, "non-finite samples", "finite numbers (cut the log)")
        arrays.append(arr)
    t_, q_, tau_ = arrays
    if t_.ndim != 1:
        raise ParameterError("t", f"shape {t_.shape}", "one time per sample, shape (k,)")
    if t_.size < 2 or not np.all(np.diff(t_) > 0):
        raise ParameterError("t", f"{t_.size} samples", "strictly increasing sample times")
    for name, arr in (("q", q_), ("tau", tau_)):
        if arr.shape != (t_.size, n):
            raise ParameterError(
                name, f"shape {arr.shape}", f"(len(t), nv) = ({t_.size}, {n}): one row per sample"
            )
    return t_, q_, tau_


def _derivatives(
    t: np.ndarray, q: np.ndarray, tau: np.ndarray, cutoff: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    dt = float(np.median(np.diff(t)))
    if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-9):
        raise ParameterError("t", "uneven", "evenly sampled (one sample per control period)")
    nyquist = 0.5 / dt
    if not 0 < cutoff < nyquist:
        raise ParameterError("cutoff", cutoff, f"between 0 and {nyquist:g} Hz")
    from scipy import signal  # here, not at the top (see the module's doc)

    b, a = signal.butter(4, cutoff, fs=1.0 / dt)
    qf = signal.filtfilt(b, a, q, axis=0)
    tauf = signal.filtfilt(b, a, tau, axis=0)
    v = np.gradient(qf, dt, axis=0)
    acc = np.gradient(v, dt, axis=0)
    return qf, v, acc, tauf


def identify(
    robot: RobotModel,
    t: ArrayLike,
    q: ArrayLike,
    tau: ArrayLike,
    friction: str = "sigmoid",
    payload_frame: str | None = None,
    *,
    cutoff: float = 8.0,
    velocity_scale: float = 0.01,
    holdout: float = 0.2,
    trim: float = 0.25,
    min_speed: float = 0.2,
    armature: bool = False,
    links: bool = False,
    held: bool = True,
) -> IdentificationResult:
    """Fit joint friction (and a payload) to a log of joint positions and applied torques.

    Args:
        robot: The model as known (its rigid-body torque is subtracted).
        t: Sample times (k,) [s], evenly spaced (the control period).
        q: Joint positions as measured (k, n) [rad].
        tau: Applied joint torques (k, n) [N·m].
        friction: ``"sigmoid"`` (Gaz et al.) or ``"viscous_coulomb"``.
        payload_frame: Frame carrying an unknown payload whose mass and centre
            of mass are fitted; ``None`` fits no payload.
        cutoff: Low-pass cut-off for ``q`` and ``τ`` [Hz] (keep it above the
            excitation's highest harmonic and below where encoder noise dominates).
        velocity_scale: ``v_s`` of the viscous-Coulomb model [rad/s].
        holdout: Share of the samples, at the end, kept for validation.
        trim: Time dropped at both ends (the filter's edges) [s].
        min_speed: A joint's samples where it moves slower than this are left out
            of the fit (not of the validation) [rad/s]: there dry friction may hold it
            with any torque up to its static level, which no function of the velocity
            predicts. On franky-sim's FR3 (20 s) it took the rotor inertias from
            0.79-1.06 times the truth to 0.98-1.01, and on the MuJoCo benchmark's Panda
            the gravity from 0.17 to 0.03 N·m of the plant's; on a plant whose
            friction is smooth it only costs samples. 0 keeps every sample.
        armature: Also fit a rotor inertia per joint (``τ_j += I_j q̈_j``, what a
            geared arm's URDF lacks), added to the model's own.
        links: Also fit the bodies' inertial parameters, as changes to the model's
            with the URDF as a Gaussian prior, within the parameters physical bodies
            have: the maximum a posteriori fit under each body's pseudo-inertia kept
            positive definite (mass > 0, inertia positive definite, triangle
            inequalities; Wensing, Kim and Slotine 2017), rotor inertias ≥ 0 and the
            viscous and Coulomb friction ≥ 0, a convex program (``_physical_fit``).
            Each change is weighed by the noise of a fit on the base parameters over
            its prior standard deviation, :data:`PRIOR_SHARE` of the URDF's value and
            what a centre of mass :data:`PRIOR_OFFSET` off makes. The data decide the
            combinations they determine, the prior the rest: a rotor inertia that the
            data cannot tell from its body's (joint 1's, about its axis) goes to the
            rotor, whose inertia has no prior. A payload is fitted as its body's
            parameters (that body's prior :data:`PAYLOAD_PRIOR` times wider);
            ``payload`` reports what that body has beyond the model's. With
            ``friction="sigmoid"`` the sigmoid is fitted first (bodies unconstrained),
            then the bodies within physical ones with it held.
            The standard errors are the fit's without the constraints (see
            ``ValidationReport.standard_errors``).
        held: ``tau[k]`` is the torque applied from ``t[k]`` to ``t[k + 1]`` (a command
            held for a period, as :func:`run_excitation` records it): the fit takes
            ``(tau[k − 1] + tau[k]) / 2`` as the torque at ``t[k]``. ``False`` for
            torques sampled at ``t[k]`` (a joint torque sensor's). On a 16 s log of the
            library's plant, a held torque taken as sampled half a period early left
            the bodies' gravity 0.09 N·m off (0.0007 N·m aligned).

    Raises:
        ParameterError: Inconsistent shapes, too few samples, an unknown model, a
            ``min_speed`` some joint exceeds in fewer than 10 % of the samples, a
            ``payload_frame`` on the fixed base.
        FrameNotFoundError: ``payload_frame`` is not in the model.
    """
    if not isinstance(robot, RobotModel):
        raise InvalidArgumentError("robot", "a RobotModel", robot)
    if not isinstance(friction, str) or friction not in _FRICTION_MODELS:
        raise ParameterError("friction", friction, " or ".join(repr(f) for f in _FRICTION_MODELS))
    if not isinstance(links, bool):
        raise ParameterError("links", links, "True (fit the bodies' parameters) or False")
    if not isinstance(armature, bool):
        raise ParameterError("armature", armature, "True (fit a rotor inertia per joint) or False")
    if payload_frame is not None and not isinstance(payload_frame, str):
        raise ParameterError("payload_frame", payload_frame, "a frame name or None")
    if not isinstance(held, bool):
        raise ParameterError("held", held, "True (tau[k] held from t[k] to t[k+1]) or False")
    t_, q_, tau_ = _checked_log(robot, t, q, tau)
    if held:  # the torque at t[k], as the accelerations there see it
        tau_ = np.concatenate((tau_[:1], 0.5 * (tau_[1:] + tau_[:-1])))
    n = robot.nv
    vs = positive_real(velocity_scale, "velocity_scale")
    if not 0.0 < positive_real(holdout, "holdout") < 0.9:
        raise ParameterError("holdout", holdout, "in (0, 0.9): the share kept for validation")
    trim = positive_real(trim, "trim", allow_zero=True)
    ms = positive_real(min_speed, "min_speed", allow_zero=True)
    qf, v, acc, tauf = _derivatives(t_, q_, tau_, positive_real(cutoff, "cutoff"))
    keep = (t_ >= t_[0] + trim) & (t_ <= t_[-1] - trim)
    idx = np.flatnonzero(keep)
    if idx.size < 100:
        raise ParameterError(
            "t", f"{t_.size} samples", f"a log of >= 100 samples besides its trimmed ends "
            f"(trim={trim:g} s at each): a longer log or a smaller trim",
        )  # fmt: skip
    still = [j for j in range(n) if np.abs(v[idx, j]).max() < vs]
    if still:
        names_ = robot.joint_names_by_coordinate
        raise ParameterError(
            "q", f"a log in which {', '.join(names_[j] for j in still)} never moves faster than "
            f"velocity_scale ({vs:g} rad/s)",
            "a log that moves every joint, or their friction cannot be fitted "
            "(see excitation_trajectory)",
        )  # fmt: skip
    split = idx[int((1.0 - holdout) * idx.size)]
    fit_idx, val_idx = idx[idx < split], idx[idx >= split]
    share = np.mean(np.abs(v[fit_idx]) >= ms, axis=0)
    if np.any(share < 0.1):
        names_ = robot.joint_names_by_coordinate
        worst = int(np.argmin(share))
        raise ParameterError(
            "min_speed", ms, f"a speed each joint exceeds in 10 % of the samples at least "
            f"({names_[worst]} does in {100 * share[worst]:.0f} %): a lower min_speed or a "
            "faster excitation",
        )  # fmt: skip

    model, data = robot.model, robot.model.createData()
    rigid = np.array([pin.rnea(model, data, qf[i], v[i], acc[i]) for i in idx])
    residual = {i: r for i, r in zip(idx, tauf[idx] - rigid, strict=True)}
    frame = payload_frame
    joint, placement = (0, pin.SE3.Identity()) if frame is None else _payload_joint(robot, frame)
    # the linear block besides friction: the payload's ten, every body's ten (links=True;
    # its parent body's columns are the payload's), a rotor inertia per joint
    linear = [] if frame is None else [_payload_columns(robot, qf[idx], v[idx], acc[idx], joint)]
    n_pay = 0 if frame is None else 10
    block_names = _PAYLOAD_NAMES[:n_pay]
    n_bod = 10 * (model.njoints - 1) if links else 0
    if links:
        linear.append(np.stack([pin.computeJointTorqueRegressor(model, data, qf[i], v[i], acc[i])
                                for i in idx]))  # fmt: skip
        block_names += [f"body_{model.names[i]}_{p[len('payload_'):]}"
                        for i in range(1, model.njoints) for p in _PAYLOAD_NAMES]  # fmt: skip
    if armature:
        rotor = np.zeros((idx.size, n, n))
        rotor[:, np.arange(n), np.arange(n)] = acc[idx]
        linear.append(rotor)
        block_names += [f"joint{j + 1}_armature" for j in range(n)]
    Yp_all = np.concatenate(linear, axis=2) if linear else None
    pos = {i: k for k, i in enumerate(idx)}

    def rows(sel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r = np.stack([residual[i] for i in sel])  # (k, n)
        yp = None if Yp_all is None else Yp_all[[pos[i] for i in sel]]
        return r, v[sel], (np.zeros((sel.size, n, 0)) if yp is None else yp)

    r_fit, v_fit, yp_fit = rows(fit_idx)
    n_p = yp_fit.shape[2]
    Yf = _friction_columns(v_fit, vs)
    # a joint's rows where it moves slower than min_speed are left out: dry friction may
    # hold it there with any torque up to its static level, which no model of the
    # friction in motion predicts
    moving = (np.abs(v_fit) >= ms).reshape(-1)
    Y = np.concatenate((yp_fit, Yf), axis=2).reshape(-1, n_p + 3 * n)[moving]
    y = r_fit.reshape(-1)[moving]
    weight = np.zeros(n_p + 3 * n)  # σ / prior std on the bodies' changes (MAP), else 0
    base = np.ones(n_p + 3 * n, dtype=bool)
    if links:
        # the noise from a fit on the base parameters alone, then the bodies' changes
        # weighed against their prior (the URDF's values, PRIOR_SHARE of each and what
        # a centre of mass PRIOR_OFFSET off makes)
        base = _independent(Y)
        first, *_ = np.linalg.lstsq(Y[:, base], y, rcond=None)
        sigma = math.sqrt(
            float(np.sum((y - Y[:, base] @ first) ** 2)) / max(y.size - base.sum(), 1)
        )
        weight[n_pay : n_pay + n_bod] = sigma / _prior_std(robot.inertial_parameters).ravel()
    rows_prior = np.flatnonzero(weight)
    Y_aug = np.vstack((Y, np.diag(weight)[rows_prior])) if rows_prior.size else Y
    y_aug = np.concatenate((y, np.zeros(rows_prior.size)))
    theta, *_ = np.linalg.lstsq(Y_aug, y_aug, rcond=None)
    names = list(block_names)
    names += [f"joint{j + 1}_{s}" for j in range(n) for s in ("viscous", "coulomb", "offset")]
    # covariances: the filtered residual is correlated over about 1/cutoff, so the
    # samples' scores are summed over windows of 2/cutoff (Newey-West) rather than
    # taken as independent; a prior's rows count as observations of noise σ (σ/std each)
    lag = int(math.ceil(2.0 / (cutoff * float(np.median(np.diff(t_))))))
    row_sample = np.repeat(np.arange(fit_idx.size), n)[moving]
    if lag > 0.1 * fit_idx.size:
        # (review: filtered white noise over 16 draws scattered 1.06x the errors at a lag
        # of 3 % of the samples, 1.2x at 8 %, 1.7x at 16 %, 3.6x at 100 %)
        warnings.warn(
            f"identify: {fit_idx.size} samples fitted, fewer than 10 times the residual's "
            f"correlation ({lag} samples, 2/cutoff): the standard errors are too small "
            "(1.7 times at 16 %, 3.6 times at 100 %); a longer log, or a higher cutoff",
            RuntimeWarning,
            stacklevel=2,
        )

    def sandwich(
        bread: np.ndarray, data: np.ndarray, e: np.ndarray, prior: np.ndarray
    ) -> np.ndarray:
        inv = np.linalg.pinv(bread)
        meat = _long_run_covariance(_sample_scores(data, e, row_sample, fit_idx.size), lag)
        return inv @ (meat + np.diag(prior)) @ inv

    prior_noise = (weight * sigma) ** 2 if links else np.zeros_like(weight)
    cov = sandwich(Y_aug.T @ Y_aug, Y, y - Y @ theta, prior_noise)
    cond = _normalised_condition(Y[:, base] if links else Y)  # (of what the data determine)
    fric_lin = theta[n_p:].reshape(n, 3)
    values, covariance = theta, cov
    model_f: Friction = ViscousCoulomb(
        np.maximum(fric_lin[:, 0], 0.0), np.maximum(fric_lin[:, 1], 0.0), fric_lin[:, 2],
        velocity_scale=vs,
    )  # fmt: skip
    rotor0 = np.asarray(model.armature, float) if armature else None
    n_rot = n if armature else 0

    if friction == "sigmoid":
        from scipy.optimize import least_squares  # here, not at the top (see the module's doc)

        # unknowns: the linear block's values (the prior's rows on the bodies' as in the
        # linear fit), then per joint φ1, φ2, φ3 (zero at rest by construction)
        phi1 = np.maximum(2.0 * fric_lin[:, 1], 1e-3)
        x0 = np.concatenate(
            (theta[:n_p], np.column_stack((phi1, np.full(n, 10.0), np.zeros(n))).ravel())
        )
        lower = np.concatenate((np.full(n_p, -np.inf), np.tile([0.0, 0.1, -1.0], n)))
        upper = np.concatenate((np.full(n_p, np.inf), np.tile([np.inf, 1e3, 1.0], n)))
        yp_flat = yp_fit.reshape(v_fit.size, n_p)
        w_lin = weight[:n_p][rows_prior]  # the prior's rows (bodies), as in the linear fit

        def sig(x: np.ndarray) -> tuple[np.ndarray, ...]:
            p = x[n_p:].reshape(n, 3)
            s = _logistic(p[:, 1] * (v_fit + p[:, 2]))
            s0 = _logistic(p[:, 1] * p[:, 2])
            return p, s, s0

        def res(x: np.ndarray) -> np.ndarray:
            p, s, s0 = sig(x)
            pred = (yp_flat @ x[:n_p]).reshape(-1, n) + p[:, 0] * (s - s0)
            return np.concatenate(((pred - r_fit).reshape(-1)[moving], w_lin * x[rows_prior]))

        def jac(x: np.ndarray) -> np.ndarray:
            p, s, s0 = sig(x)
            k = v_fit.shape[0]
            J = np.zeros((k, n, n_p + 3 * n))
            J[:, :, :n_p] = yp_fit
            jj = np.arange(n)
            J[:, jj, n_p + 3 * jj] = s - s0
            J[:, jj, n_p + 3 * jj + 1] = p[:, 0] * (
                s * (1 - s) * (v_fit + p[:, 2]) - s0 * (1 - s0) * p[:, 2]
            )
            J[:, jj, n_p + 3 * jj + 2] = p[:, 0] * p[:, 1] * (s * (1 - s) - s0 * (1 - s0))
            prior = np.zeros((rows_prior.size, n_p + 3 * n))
            prior[np.arange(rows_prior.size), rows_prior] = w_lin
            return np.vstack((J.reshape(-1, n_p + 3 * n)[moving], prior))

        sol = least_squares(res, np.clip(x0, lower, upper), jac=jac, bounds=(lower, upper),
                            x_scale="jac", max_nfev=200)  # fmt: skip
        values = sol.x
        p, s_v, s_0 = sig(values)
        sigmoid_torque = p[:, 0] * (s_v - s_0)  # (k, n), as the fit evaluated it
        model_f = SigmoidFriction(p[:, 0], p[:, 1], p[:, 2])
        names = list(block_names)
        names += [f"joint{j + 1}_{s}" for j in range(n) for s in ("phi1", "phi2", "phi3")]
        Jx = sol.jac
        m_data = sol.fun.size - rows_prior.size  # (the noise: not the prior's rows)
        covariance = sandwich(Jx.T @ Jx, Jx[:m_data], -sol.fun[:m_data], prior_noise)

    if links:
        # the same fit within physical bodies (the payload's in its body's, whose prior is
        # PAYLOAD_PRIOR times wider), rotor inertias ≥ 0 and viscous-Coulomb friction's
        # parts ≥ 0, or the sigmoid's torque as fitted above subtracted: a convex quadratic
        # program over the data's rows compressed to R of the QR of [Y y]
        w = weight[n_pay:n_p].copy()
        if n_pay:
            w[10 * (joint - 1) : 10 * joint] /= PAYLOAD_PRIOR
        cols = np.arange(n_pay, n_p)
        n_f = 3 * n if friction == "viscous_coulomb" else 0
        target = y if n_f else y - sigmoid_torque.reshape(-1)[moving]
        stacked = np.column_stack((Y[:, cols], Y[:, n_p : n_p + n_f], target))
        Rc: np.ndarray = np.asarray(np.linalg.qr(stacked, mode="r"))
        R, c = Rc[:-1, :-1], Rc[:-1, -1]
        w = np.concatenate((w, np.zeros(n_f)))
        H = R.T @ R + np.diag(w**2)
        lower = np.full(H.shape[0], -np.inf)
        if rotor0 is not None:
            lower[n_bod : n_bod + n] = -rotor0
        lower[n_bod + n_rot :: 3] = 0.0  # viscous
        lower[n_bod + n_rot + 1 :: 3] = 0.0  # Coulomb
        x = _physical_fit(H, R.T @ c, robot.inertial_parameters, lower)
        A = stacked[:, :-1]
        cov_x = sandwich(H, A, target - A @ x, w**2 * sigma**2)
        # x's entries in the result's order (the payload's body reported as the payload)
        at = np.concatenate((cols, np.arange(n_p, n_p + n_f)))
        if n_pay:
            body = slice(10 * (joint - 1), 10 * joint)
            at[body] = np.arange(n_pay)
        new = np.zeros_like(values)
        new[at] = x
        if n_f:
            fric_lin = x[cols.size :].reshape(n, 3)
            model_f = ViscousCoulomb(fric_lin[:, 0], fric_lin[:, 1], fric_lin[:, 2],
                                     velocity_scale=vs)  # fmt: skip
        else:  # the sigmoid's, as fitted above
            new[n_p:] = values[n_p:]
        cov_new = np.zeros_like(covariance)
        cov_new[np.ix_(at, at)] = cov_x
        if not n_f:
            cov_new[n_p:, n_p:] = covariance[n_p:, n_p:]
        values, covariance = new, cov_new
    pi_p = values[:n_p]
    params = dict(zip(names, values.tolist(), strict=True))
    variances = np.maximum(np.diag(covariance), 0.0)
    if links and n_pay:  # the payload's body is the payload's columns: the same errors
        variances[n_pay + 10 * (joint - 1) : n_pay + 10 * joint] = variances[:n_pay]
    errors = dict(zip(names, np.sqrt(variances).tolist(), strict=True))

    rotors = None
    if armature:  # the model's own and what the fit adds (never below zero)
        rotors = np.maximum(rotor0 + pi_p[n_pay + n_bod :], 0.0)
    bodies = None
    if links:  # the model's and the fitted changes, the payload's in
        bodies = robot.inertial_parameters + pi_p[n_pay : n_pay + n_bod].reshape(-1, 10)
        if n_pay:
            bodies[joint - 1] += pi_p[:n_pay]
    payload = None
    if frame is not None:
        mass = float(pi_p[0])
        if mass <= 1e-9:
            payload = IdentifiedPayload(max(mass, 0.0), np.zeros(3), frame, np.zeros((3, 3)))
        else:
            # about the centre of mass, in the payload frame's axes
            inertia = pin.Inertia.FromDynamicParameters(pi_p[:10])  # in the joint frame
            local = placement.actInv(inertia)
            payload = IdentifiedPayload(mass, local.lever.copy(), frame, local.inertia.copy())

    # validation on the held-out samples: the identified model against the one before
    r_val, v_val, yp_val = rows(val_idx)
    pred = model_f.torque(v_val)
    if n_p:
        pred = pred + (yp_val.reshape(-1, n_p) @ pi_p).reshape(-1, n)
    rms_after = np.sqrt(np.mean((r_val - pred) ** 2, axis=0))
    rms_before = np.sqrt(np.mean(r_val**2, axis=0))
    report = ValidationReport(rms_after, rms_before, errors, cond, (fit_idx.size, val_idx.size),
                              t_[val_idx], tauf[val_idx], tauf[val_idx] - r_val + pred,
                              covariance)  # fmt: skip
    if not math.isfinite(cond):
        raise ParameterError(
            "q", "a log that leaves the fit degenerate",
            "a log that moves every joint (see excitation_trajectory)",
        )  # fmt: skip
    return IdentificationResult(model_f, payload, report, params, rotors, bodies)
