"""Friction the model lacks, at rest: which observers and settings stay still, which do not.

The Panda presets hold the home pose for 3 s with 20-bit encoders while the plant
has Stribeck friction: ``τ_s`` falling to ``τ_c`` (the Panda's published friction
at 1 rad/s, Gaz et al. 2019) over ``v_st = 0.05`` rad/s, or exact stick-slip
(Karnopp, ``DryFriction``). The controller's model is the URDF's (no friction) or
carries the shipped Panda friction. Each cell prints how it ended: still (the
largest joint speed seen and the hand's spread over the last second) or the
fault and why (``LIMIT_CYCLE``, ``OVERSPEED``: when, and the largest joint speed
before).

    python benchmarks/stick_slip.py [--observers proposed,eso]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

TWENTY_BITS = 2 * np.pi / 2**20
RATIOS = (1.5, 2.0, 3.0)  # τ_s / τ_c


def cell(observer: str, model: str, plant_friction: sa.friction.Friction) -> str:
    panda = scenarios.panda_robot()
    known = panda.with_friction(sa.friction.panda_friction()) if model == "shipped" else panda
    ctrl = scenarios.panda_controller(known, observer)
    sim = sa.simulation.Simulator(ctrl, plant=panda.with_friction(plant_friction),
                                  divergence=None, encoder_resolution=TWENTY_BITS)  # fmt: skip
    log = sim.run(3.0, scenarios.PANDA_Q0)
    hits = np.flatnonzero(log.flagged(sa.Status.FAULT))
    end = log.t[hits[0]] if hits.size else np.inf
    speed = float(np.abs(log.v[log.t < end]).max())
    if hits.size:
        causes = sa.Status.LIMIT_CYCLE | sa.Status.OVERSPEED | sa.Status.SAMPLE_REJECTED
        why = str(sa.Status(int(log.status[hits[0]])) & causes) or "FAULT"
        return f"{why} {end:.2f} s ({speed:.3f} rad/s)"
    last = log.t > log.t[-1] - 1.0
    spread = 1e3 * float(np.ptp(log.position[last], axis=0).max())
    return f"still ({speed:.3f} rad/s, {spread:.3f} mm)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--observers", default="proposed,eso,esmo,momentum")
    args = parser.parse_args(argv)
    tc = sa.friction.panda_friction().torque(np.ones(7))
    plants: dict[str, sa.friction.Friction] = {
        f"Stribeck τ_s = {r:g} τ_c": sa.friction.StribeckFriction(
            static=r * tc, coulomb=tc, stribeck_velocity=0.05, velocity_scale=0.01
        )
        for r in RATIOS
    }
    plants["stick-slip τ_s = 2 τ_c"] = sa.friction.DryFriction(static=2 * tc, coulomb=tc)
    for observer in args.observers.split(","):
        for model in ("urdf", "shipped"):
            for name, friction in plants.items():
                t0 = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    result = cell(observer, model, friction)
                print(f"{observer:<9} {model:<8} {name:<22} {result}  "
                      f"[{time.perf_counter() - t0:.0f} s]", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
