"""Time one control step (observer + admittance + inner loop) of the library.

For the 2-DOF arm and the Panda (3 and 6 task axes) it records a closed-loop
run once, then replays the measured joint positions through

- the library's compiled step (``AdmittanceController(compiled=True)``),
- a straightforward reference implementation of the same step, written the
  way a user would first write it with Pinocchio and numpy (kept below),
- the rigid-body floor: the two Pinocchio calls the compiled step makes,
  ``rnea(q, v, 0)`` and ``crba(q, WORLD)``, alone, and
- with ``--baseline DIR`` (the ``src`` folder of another checkout of the
  library, an older main say), that checkout's compiled step, in a process of
  its own fed the same positions,

interleaving them so that all see the same machine load, and prints the
median time per step of each and the ratios the speed targets are stated in.
The same kernels run as Python (``compiled=False``) are timed once, on the
first 200 steps. It also times the first build of a compiled controller in a
fresh process, with an empty numba cache and with the cache that build left
(and the baseline's, with an empty cache of its own). Machines here are shared
and noisy: compare the ratios, not the absolute numbers across runs.

    python benchmarks/step_time.py [--repeats 7] [--baseline ../old/src]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from sensorless_admittance import RobotModel
from sensorless_admittance.app import scenarios

LWA = pin.LOCAL_WORLD_ALIGNED


class ReferenceStep:
    """The same control step, written plainly.

    One Pinocchio call per quantity, numpy.linalg for every inverse,
    forward-Euler discretisation.
    """

    def __init__(
        self, robot: RobotModel, omega, mass, damping, stiffness, k1, k2, dt, kn=25.0, dn=10.0
    ):
        self.model = pin.Model(robot.model)
        self.data = self.model.createData()
        self.fid = robot.ee_frame_id
        self.rows = robot.task.rows
        self.w, self.dt = omega, dt
        m = len(self.rows)
        self.Md, self.Cd, self.Kd = (
            np.diag(np.broadcast_to(x, m)).astype(float) for x in (mass, damping, stiffness)
        )
        self.k1, self.k2, self.kn, self.dn = k1, k2, kn, dn

    def reset(self, q0):  # noqa: D102 - same interface as the controller
        n = self.model.nv
        self.v1, self.v2 = q0.copy(), np.zeros(n)
        self.posture = q0.copy()
        self.e, self.ed = np.zeros(len(self.rows)), np.zeros(len(self.rows))
        pin.framesForwardKinematics(self.model, self.data, q0)
        self.p_d = self.data.oMf[self.fid].translation.copy()
        self.R_d = self.data.oMf[self.fid].rotation.copy()
        self.u = pin.computeGeneralizedGravity(self.model, self.data, q0).copy()
        self.xhat2 = np.zeros(n)

    def step(self, q):  # noqa: D102 - same interface as the controller
        model, data, w, dt = self.model, self.data, self.w, self.dt
        # observer, eq. (5), forward Euler
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(model, data, q, self.xhat2)
        err = q - self.v1
        a = np.linalg.solve(M, self.u - nle)
        v1_dot = self.v2 + 2 * w * err
        self.v1 = self.v1 + dt * v1_dot
        self.v2 = self.v2 + dt * (a + w * w * err)
        err = q - self.v1
        xhat2 = self.v2 + 2 * w * err
        dhat = w * w * err
        self.xhat2 = xhat2
        # kinematics
        J = pin.computeFrameJacobian(model, data, q, self.fid, LWA)[self.rows]
        pin.forwardKinematics(model, data, q, xhat2, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        jdot_v = pin.getFrameClassicalAcceleration(model, data, self.fid, LWA).vector[self.rows]
        oMf = data.oMf[self.fid]
        # force estimate, eq. (12)
        F = np.linalg.pinv(J.T) @ (M @ dhat)
        # admittance, passive convention, forward Euler
        acc = np.linalg.solve(self.Md, F - self.Cd @ self.ed - self.Kd @ self.e)
        self.ed = self.ed + dt * acc
        self.e = self.e + dt * self.ed
        e6 = np.zeros(6)
        e6[self.rows] = self.e
        p_c = self.p_d + e6[:3]
        R_c = pin.exp3(e6[3:]) @ self.R_d
        # inner loop, eq. (14)
        z1 = np.concatenate([oMf.translation - p_c, pin.log3(oMf.rotation @ R_c.T)])[self.rows]
        xc_dot, xc_ddot = self.ed, acc
        alpha1 = xc_dot - self.k1 * z1
        z2 = J @ xhat2 - alpha1
        alpha1_dot = xc_ddot - self.k1 * (J @ xhat2 - xc_dot)
        J_pinv = np.linalg.pinv(J)
        qdd = J_pinv @ (alpha1_dot - jdot_v - self.k2 * z2)
        qdd0 = -self.kn * (q - self.posture) - self.dn * xhat2
        qdd = qdd + (np.eye(model.nv) - J_pinv @ J) @ qdd0
        nle_hat = pin.nonLinearEffects(model, data, q, xhat2)
        self.u = -M @ dhat + nle_hat + M @ qdd
        return self.u


def cases():
    """(label, compiled controller, Python-run controller, reference step, recorded positions)."""
    out = []
    sc = scenarios.paper_2dof("proposed")
    qs = sc.run(0.6).q_measured
    g = scenarios.PAPER_GAINS
    ref = ReferenceStep(
        sc.robot,
        scenarios.PAPER_OMEGA,
        g["mass"],
        g["damping"],
        g["stiffness"],
        g["k1"],
        g["k2"],
        1e-3,
    )
    fast, plain = (scenarios.paper_controller(sc.robot, compiled=c) for c in (True, False))
    out.append(("2-DOF, 2 axes", fast, plain, ref, qs))
    for axes in (("x", "y", "z"), ("x", "y", "z", "rx", "ry", "rz")):
        robot = scenarios.panda_robot(axes)
        sc = scenarios.panda_push()
        qs = sc.run(0.6).q_measured
        rows = robot.task.rows
        ref = ReferenceStep(
            robot,
            scenarios.PANDA_OMEGA,
            scenarios.PANDA_MASS[rows],
            scenarios.PANDA_DAMPING[rows],
            scenarios.PANDA_STIFFNESS[rows],
            scenarios.PANDA_K,
            scenarios.PANDA_K,
            1e-3,
        )
        fast, plain = (scenarios.panda_controller(robot, compiled=c) for c in (True, False))
        out.append((f"Panda, {len(axes)} axes", fast, plain, ref, qs))
    return out


def time_replay(obj, qs) -> float:
    """Median time of one step over a replay of ``qs`` [s]."""
    obj.reset(qs[0])
    times = np.empty(len(qs) - 1)
    step = obj.step
    clock = time.perf_counter
    for i, q in enumerate(qs[1:]):
        t0 = clock()
        step(q)
        times[i] = clock() - t0
    return float(np.median(times))


class Floor:
    """The Pinocchio calls of the compiled step alone: ``rnea(q, v, 0)`` and ``crba(q, WORLD)``."""

    def __init__(self, robot: RobotModel):
        self.model = robot.model
        self.data = self.model.createData()
        self.v = np.zeros(robot.nv)
        self.zero = np.zeros(robot.nv)

    def reset(self, q0):  # noqa: D102 - same interface as the controller
        self.v[:] = 0.0

    def step(self, q):  # noqa: D102 - same interface as the controller
        pin.rnea(self.model, self.data, q, self.v, self.zero)
        pin.crba(self.model, self.data, q, pin.Convention.WORLD)


_BUILD = """
import time
t0 = time.perf_counter()
from sensorless_admittance.app import scenarios
robot = scenarios.panda_robot()
t1 = time.perf_counter()
scenarios.panda_controller(robot, compiled=True)
print(time.perf_counter() - t1)
"""

# the baseline's step, in a process of its own: the label and the positions in on stdin
# (one replay per line asked for), the median step time out
_BASELINE = """
import sys, time
import numpy as np
from sensorless_admittance.app import scenarios
cases = {}
for line in sys.stdin:
    label, path = line.split("|")
    if label not in cases:
        if label.startswith("2-DOF"):
            robot = scenarios.paper_2dof("proposed").robot
            ctrl = scenarios.paper_controller(robot, compiled=True)
        else:
            axes = ("x", "y", "z") if "3 axes" in label else ("x", "y", "z", "rx", "ry", "rz")
            ctrl = scenarios.panda_controller(scenarios.panda_robot(axes), compiled=True)
        cases[label] = (ctrl, np.load(path.strip()))
    ctrl, qs = cases[label]
    ctrl.reset(qs[0])
    step, clock, times = ctrl.step, time.perf_counter, []
    for q in qs[1:]:
        t0 = clock()
        step(q)
        times.append(clock() - t0)
    print(float(np.median(times)), flush=True)
"""


def first_build(cache: str, src: str | None = None) -> float:
    """Seconds a fresh process takes to build its first compiled controller."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, XDG_CACHE_HOME=cache)
    if src is not None:
        env["PYTHONPATH"] = src
    res = subprocess.run(
        [sys.executable, "-c", _BUILD], env=env, capture_output=True, text=True, check=True
    )
    return float(res.stdout.strip().splitlines()[-1])


class Baseline:
    """Another checkout's compiled step, replaying in its own process."""

    def __init__(self, src: str, folder: str):
        env = dict(os.environ, PYTHONPATH=src)
        self.folder = Path(folder)
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _BASELINE], env=env, stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, text=True,
        )  # fmt: skip

    def time(self, label: str, qs: np.ndarray) -> float:
        """Median step time of a replay of ``qs`` [s]."""
        path = self.folder / f"{abs(hash(label))}.npy"
        if not path.exists():
            np.save(path, qs)
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(f"{label}|{path}\n")
        self.proc.stdin.flush()
        return float(self.proc.stdout.readline())

    def close(self) -> None:
        """End the process."""
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        self.proc.wait(timeout=60)


def main(argv=None) -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--repeats", type=int, default=7, help="interleaved replays per implementation"
    )
    parser.add_argument("--no-build", action="store_true", help="skip the first-build timing")
    parser.add_argument("--baseline", help="another checkout's src folder, timed alongside")
    args = parser.parse_args(argv)
    print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; medians per step [us]")
    all_cases = cases()
    with tempfile.TemporaryDirectory() as folder:
        base = Baseline(args.baseline, folder) if args.baseline else None
        head = f"{'case':<15} {'compiled':>9} {'python':>8} {'plain':>7} {'floor':>6}"
        head += f" {'compiled/plain':>15} {'compiled/floor':>15}"
        print(head + (f" {'baseline':>9} {'compiled/baseline':>18}" if base else ""))
        for label, fast, python_ctrl, ref, qs in all_cases:
            floor = Floor(fast.robot)
            times: dict[str, list[float]] = {"fast": [], "ref": [], "floor": [], "base": []}
            for _ in range(args.repeats):
                times["fast"].append(time_replay(fast, qs))
                times["ref"].append(time_replay(ref, qs))
                times["floor"].append(time_replay(floor, qs))
                if base is not None:
                    times["base"].append(base.time(label, qs))
            python = time_replay(python_ctrl, qs[:200]) * 1e6
            med = {k: float(np.median(v)) * 1e6 for k, v in times.items() if v}
            row = f"{label:<15} {med['fast']:9.2f} {python:8.0f} {med['ref']:7.1f}"
            row += f" {med['floor']:6.2f} {med['fast'] / med['ref']:15.3f}"
            row += f" {med['fast'] / med['floor']:15.2f}"
            if base is not None:
                row += f" {med['base']:9.2f} {med['fast'] / med['base']:18.3f}"
            print(row)
        if base is not None:
            base.close()
    if not args.no_build:
        with tempfile.TemporaryDirectory() as cache:
            cold = first_build(cache)
            warm = first_build(cache)
        print(f"\nfirst compiled controller in a fresh process: {cold:.1f} s with an empty numba")
        print(f"cache, {warm:.2f} s with the cache that build left")
        if args.baseline:
            with tempfile.TemporaryDirectory() as cache:
                old = first_build(cache, args.baseline)
            print(f"the baseline's, with an empty cache: {old:.1f} s (ratio {cold / old:.3f})")
    print(f"load after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
