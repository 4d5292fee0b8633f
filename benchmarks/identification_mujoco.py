"""Identification on MuJoCo: a Panda whose bodies, rotors and friction the URDF gets wrong.

The plant is MuJoCo's Panda built from a perturbed model: every body's mass off by
up to ±20 % and its centre of mass by up to ±2 cm, a rotor inertia of 0.05-0.2
kg·m², dry friction (MuJoCo's ``frictionloss``) of 0.3-1 N·m and damping of 0.1-0.5
N·m·s/rad per joint (seeded). Positions are quantised as by 20-bit encoders, the
logged torques carry 1 % noise. The script excites it through the robot interface
(``run_excitation``), identifies rotor inertia, viscous-Coulomb friction and the
bodies' parameters (``identify(..., armature=True, links=True)``), and prints
the proposed observer's force-estimate error (Panda presets) in three runs of 3 s,
as ``benchmarks/identification.py`` does, for the URDF model, the identified one
and the true one (the perturbed bodies, the rotor inertias, a smooth friction of
the plant's sizes):

    python benchmarks/identification_mujoco.py [--duration 30] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin
from identification import CASES, case_error, case_inputs  # (this folder's benchmark)

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios
from sensorless_admittance.simulation.mujoco_plant import MujocoPlant

TWENTY_BITS = 2 * np.pi / 2**20


def perturbed(robot: sa.RobotModel, rng: np.random.Generator) -> tuple[sa.RobotModel, dict]:
    """The plant's bodies, and its joints' rotor inertia, dry friction and damping."""
    bodies = []
    for p in robot.inertial_parameters:
        inertia = pin.Inertia.FromDynamicParameters(p)
        scale = rng.uniform(0.8, 1.2)
        lever = inertia.lever + rng.uniform(-0.02, 0.02, 3)
        moved = pin.Inertia(inertia.mass * scale, lever, inertia.inertia * scale)
        bodies.append(np.asarray(moved.toDynamicParameters()))
    n = robot.nv
    joints = {"armature": rng.uniform(0.05, 0.2, n), "frictionloss": rng.uniform(0.3, 1.0, n),
              "damping": rng.uniform(0.1, 0.5, n)}  # fmt: skip
    return robot.with_inertial_parameters(np.array(bodies)), joints


def arm(body: sa.RobotModel, joints: dict, q0: np.ndarray, environment=None, seed: int = 0):
    plant = MujocoPlant(body, environment, timestep=1e-4, **joints)
    encoder = sa.simulation.Encoder(resolution=TWENTY_BITS, seed=seed)
    return sa.simulation.SimulatedRobot(plant, 1e-3, q0, substeps=10, encoder=encoder)


def base_map(robot: sa.RobotModel, rng: np.random.Generator, states: int = 400) -> np.ndarray:
    """``P`` with ``β = P θ`` the base parameters of ``θ`` (bodies' ten each, then rotors).

    The combinations the joint torques determine, from a QR with column pivoting of
    the regressor at random states (Gautier and Khalil).
    """
    from scipy import linalg

    model, data, n = robot.model, robot.model.createData(), robot.nv
    rows = []
    for _ in range(states):
        q = rng.uniform(robot.lower_limits, robot.upper_limits)
        v, a = rng.uniform(-1.0, 1.0, n), rng.uniform(-3.0, 3.0, n)
        rows.append(np.hstack((pin.computeJointTorqueRegressor(model, data, q, v, a), np.diag(a))))
    _, R, piv = linalg.qr(np.vstack(rows), mode="economic", pivoting=True)
    r = int(np.sum(np.abs(np.diag(R)) > 1e-8 * abs(R[0, 0])))
    P = np.zeros((r, R.shape[1]))
    P[:, piv[:r]] = np.eye(r)
    P[:, piv[r:]] = linalg.solve_triangular(R[:r, :r], R[:r, r:])
    return P


def runs(model: sa.RobotModel, body: sa.RobotModel, joints: dict) -> list[float]:
    """Free-motion RMS, rest bias and push error [N] for a controller built on ``model``.

    The cases of ``benchmarks/identification.py``, on MuJoCo.
    """
    out = []
    for case in CASES:
        env, reference = case_inputs(model, case)
        robot = arm(body, joints, scenarios.PANDA_Q0, env)
        log = sa.run(scenarios.panda_controller(model), robot, 3.0, reference=reference)
        out.append(case_error(log, case))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=30.0, help="excitation [s]")
    parser.add_argument("--seed", type=int, default=0, help="seed of the perturbation")
    args = parser.parse_args(argv)
    robot = scenarios.panda_robot()
    rng = np.random.default_rng(args.seed)
    body, joints = perturbed(robot, rng)
    truth = body.with_armature(joints["armature"]).with_friction(
        sa.friction.ViscousCoulomb(joints["damping"], joints["frictionloss"], velocity_scale=0.01)
    )
    t0 = time.perf_counter()
    traj = sa.identification.excitation_trajectory(robot, args.duration, seed=0)
    rec = sa.identification.run_excitation(arm(body, joints, traj.q0), robot, traj)
    tau = rec.tau * (1.0 + 0.01 * rng.standard_normal(rec.tau.shape))  # 1 % torque noise
    t1 = time.perf_counter()
    result = sa.identification.identify(robot, rec.t, rec.q, tau, friction="viscous_coulomb",
                                        armature=True, links=True)  # fmt: skip
    t2 = time.perf_counter()
    cond = result.report.condition_number
    print(f"excitation {args.duration:g} s on MuJoCo (simulated in {t1 - t0:.1f} s), fit in "
          f"{t2 - t1:.1f} s, regressor condition number {cond:.1f}")  # fmt: skip
    print("rotor inertia [kg·m²]: true      ", np.round(joints["armature"], 3))
    print("                       identified", np.round(result.armature, 3))
    print("dry friction [N·m]:    true      ", np.round(joints["frictionloss"], 3))
    print("                       identified", np.round(result.friction.coulomb, 3))
    print("held-out torque RMS per joint [N·m]: before", np.round(result.report.rms_before, 3),
          "after", np.round(result.report.rms_per_joint, 3))  # fmt: skip
    P = base_map(robot, rng)
    beta_true = P @ np.concatenate((body.inertial_parameters.ravel(), joints["armature"]))
    beta = P @ np.concatenate((result.inertial.ravel(), result.armature))
    # their standard deviations from the fit's covariance (bodies' then rotors' entries)
    cov = result.report.covariance[: P.shape[1], : P.shape[1]]
    sigma = np.sqrt(np.diag(P @ cov @ P.T))
    err = np.abs(beta - beta_true)
    rel = err / np.abs(beta_true)
    ok = (rel <= 0.05) | (err <= 2.0 * sigma)
    worst = np.argsort(np.minimum(rel / 0.05, err / (2.0 * sigma)))[::-1][:3]
    print(f"base parameters (bodies and rotors): {beta.size}; within 5 % of the plant's: "
          f"{int(np.sum(rel <= 0.05))}, within 5 % or 2 σ: {int(np.sum(ok))}; the worst: "
          + ", ".join(f"{beta[i]:.4g} for {beta_true[i]:.4g} (σ {sigma[i]:.2g})"
                      for i in worst))  # fmt: skip
    identified = result.apply(robot)
    data_i, data_t = identified.model.createData(), truth.model.createData()
    g_err, m_err = [], []
    for _ in range(50):
        q = rng.uniform(robot.lower_limits + 0.1, robot.upper_limits - 0.1)
        g_err.append(np.abs(identified.gravity(q) - truth.gravity(q)).max())
        mi = np.triu(pin.crba(identified.model, data_i, q))
        mt = np.triu(pin.crba(truth.model, data_t, q))
        m_err.append(np.abs(mi - mt).max() / np.abs(mt).max())

    # a body the constraint holds: its pseudo-inertia's smallest eigenvalue at the fit's
    # floor (a millionth of the trace of the URDF body's)
    def pseudo(p: np.ndarray) -> np.ndarray:
        return pin.PseudoInertia.FromDynamicParameters(p).toMatrix()

    lowest = [np.linalg.eigvalsh(pseudo(p))[0] for p in result.inertial]
    floors = [1e-6 * np.trace(pseudo(p)) for p in robot.inertial_parameters]
    held = sum(e < 2.0 * f for e, f in zip(lowest, floors, strict=True))
    print(f"over 50 configurations: gravity within {max(g_err):.3f} N·m of the plant's, the "
          f"inertia within {100 * max(m_err):.1f} % of its largest entry; bodies unphysical: "
          f"{len(result.unphysical)}, held on the boundary by the constraint: {held} of "
          f"{len(lowest)}")  # fmt: skip
    print()
    cols = ("free RMS [N]", "rest bias [N]", "push err [N]")
    print(f"{'model':11s} " + " ".join(f"{c:>14s}" for c in cols))
    for label, model in (("URDF", robot), ("identified", identified), ("true", truth)):
        try:
            free, rest, push = runs(model, body, joints)
            print(f"{label:11s} {free:14.3f} {rest:14.3f} {push:14.3f}")
        except sa.exceptions.DivergenceError as exc:
            print(f"{label:11s} diverged at {exc.time:.2f} s ({exc.quantity})")
    # at rest each joint's dry friction holds any torque within ±frictionloss unseen: per
    # task axis the largest force it can hide is Σ_j |(J⁺ᵀ)_ij| frictionloss_j
    bound = sa.identification.hidden_force(truth, scenarios.PANDA_Q0, joints["frictionloss"])
    print("at rest at the push's pose the dry friction can hide, per axis x, y, z [N]:",
          np.round(bound[:3], 2))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
