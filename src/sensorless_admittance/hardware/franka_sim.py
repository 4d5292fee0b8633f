"""A simulated Franka on this machine: franky-sim's MuJoCo FR3, speaking libfranka's protocol.

``python -m sensorless_admittance.hardware.franka_sim`` (``make franka-sim``)
serves one FR3 on 127.0.0.1 (libfranka's ports 1337 and 1338, fixed) until
stopped; :class:`~sensorless_admittance.hardware.Franka` connects to it as to a
real one. A push on the hand can be scripted: a force, applied at the hand's
TCP from one time to another after each torque motion starts. It needs
``franky-sim`` (in the ``test`` extra), never a network beyond loopback.
"""

from __future__ import annotations

import argparse
import importlib
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..exceptions import OptionalDependencyError

__all__ = ["ARMATURE", "FRICTION", "HOST", "TCP_OFFSET", "main", "serve"]

HOST = "127.0.0.1"
"""Where the simulated robot is served (loopback only)."""

ARMATURE = (0.195, 0.195, 0.195, 0.195, 0.074, 0.074, 0.074)
"""The rotor inertias [kg·m²] of franky-sim's FR3 (its MuJoCo model's ``armature``):
what :meth:`RobotModel.with_armature <sensorless_admittance.RobotModel.with_armature>`
gives a model of it."""

FRICTION = (1.137, 1.137, 1.137, 1.137, 0.763, 0.44, 0.248)
"""Its dry friction per joint [N·m] (MuJoCo's ``frictionloss``), which no URDF has."""

TCP_OFFSET = 0.1034
"""The hand's TCP along the hand's z axis [m] (``fr3_hand_tcp``), where a push acts."""


def _import(name: str) -> Any:
    try:
        return importlib.import_module(name)
    except ImportError:
        raise OptionalDependencyError("franky-sim", "test") from None


def serve(
    push: Sequence[float] | None = None,
    *,
    realtime: float = 1.0,
    lifetime: float | None = None,
    ready: Any = None,
    stop: Any = None,
) -> None:
    """Serve a simulated FR3 on 127.0.0.1 until ``stop`` is set or ``lifetime`` passes.

    Args:
        push: ``(t0, t1, fx, fy, fz)``: a force [N] (world axes) on the hand's TCP
            from ``t0`` to ``t1`` [s] after each torque motion starts; read every
            simulation step, so a shared array (``multiprocessing.Array``) may
            change it while the server runs.
        realtime: Wall-clock time per simulated millisecond, in milliseconds
            (1: real time; 3: a third of it, so that a loaded machine's client
            sees every state).
        lifetime: Longest time to serve [s] (wall clock); default until stopped.
        ready: An event set once the robot is served (``multiprocessing.Event``).
        stop: An event that ends the service when set.
    """
    server_module = _import("franky_sim")
    sim_module = _import("franky_sim.mujoco_simulator")
    mujoco = _import("mujoco")
    started: list[float | None] = [None]  # simulation time at which the motion started
    with sim_module.MujocoSimulator() as sim:
        sim.add_robot()
        holder: list[Any] = []

        def apply_push(simulator: Any) -> None:
            model, data = simulator.model, simulator.data
            if not holder:
                holder.append(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "robot0_hand"))
            hand = holder[0]
            data.xfrc_applied[hand] = 0.0
            if push is None or not servers:
                return
            moving = servers[0].robot_servers[0].current_motion_id > 0
            if not moving:
                started[0] = None
                return
            start = started[0]
            if start is None:
                start = started[0] = float(data.time)
            t = float(data.time) - start
            t0, t1, fx, fy, fz = (float(x) for x in push)
            if t0 <= t < t1:
                force = np.array([fx, fy, fz])
                rotation = data.xmat[hand].reshape(3, 3)
                tcp = data.xpos[hand] + rotation[:, 2] * TCP_OFFSET
                data.xfrc_applied[hand, :3] = force
                data.xfrc_applied[hand, 3:] = np.cross(tcp - data.xipos[hand], force)

        servers: list[Any] = []
        sim.register_pre_step_callback(apply_push)
        with server_module.SimulationServer(sim, hostname_candidates=[HOST]) as server:
            servers.append(server)
            server.run_async(realtime=realtime)
            if ready is not None:
                ready.set()
            deadline = None if lifetime is None else time.monotonic() + lifetime
            try:
                while (stop is None or not stop.is_set()) and (
                    deadline is None or time.monotonic() < deadline
                ):
                    time.sleep(0.05)
            except KeyboardInterrupt:
                pass


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sensorless_admittance.hardware.franka_sim``: serve until Ctrl-C."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--push", type=float, nargs=5, metavar=("T0", "T1", "FX", "FY", "FZ"),
        default=(2.0, 4.0, 0.0, 10.0, 0.0),
        help="a force [N] on the hand from T0 to T1 [s] after each torque motion starts "
        "(default: %(default)s, the demo's push)",
    )  # fmt: skip
    parser.add_argument("--no-push", action="store_true", help="no push at all")
    parser.add_argument(
        "--realtime", type=float, default=1.0,
        help="wall-clock milliseconds per simulated one (default %(default)g)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    print(f"a simulated FR3 on {HOST} (franky-sim); Ctrl-C stops it", flush=True)
    serve(None if args.no_push else args.push, realtime=args.realtime)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
