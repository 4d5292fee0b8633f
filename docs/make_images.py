"""Regenerate the small images under docs/images (needs chromium and meshcat).

    python docs/make_images.py [--franka]

Runs the Panda demo and the paper study, takes a headless-Chromium screenshot
of the replay page at the middle of the side push, and writes compact PNGs.
``--franka`` instead identifies franky-sim's FR3 through libfranka (20 s of
excitation) and plots a hold-push-release run on the URDF and on the identified
model (``fr3_identified.png``, about 3 minutes).
"""

from __future__ import annotations

import multiprocessing as mp
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402 - after choosing the backend
from PIL import Image  # noqa: E402

from sensorless_admittance.app import scenarios  # noqa: E402
from sensorless_admittance.visualization import Viewer, export_replay  # noqa: E402

OUT = Path(__file__).resolve().parent / "images"


def screenshot(page: Path, png: Path, size=(900, 600)) -> None:
    """Render ``page`` in headless Chromium into ``png``."""
    exe = shutil.which("chromium")
    if exe is None:
        raise SystemExit("chromium is needed: apt-get install chromium")
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [
                exe, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
                "--enable-unsafe-swiftshader", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run",
                f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
                "--timeout=15000", f"--screenshot={png}", page.as_uri(),
            ],
            check=True,
            capture_output=True,
            timeout=180,
        )  # fmt: skip


def compact(png: Path) -> None:
    """Re-save ``png`` downscaled to at most 800 px wide, RGB, optimised."""
    img = Image.open(png).convert("RGB")
    if img.width > 800:
        img = img.resize((800, round(img.height * 800 / img.width)), Image.LANCZOS)
    img.save(png, optimize=True)


def franka_identified(png: Path) -> None:
    """The FR3 of franky-sim, identified through libfranka; the push on both models."""
    import franky_sim
    import numpy as np

    import sensorless_admittance as sa
    from sensorless_admittance.hardware import Franka, RealtimeWarning, franka_sim

    warnings.simplefilter("ignore", RealtimeWarning)  # (no real-time kernel here)
    assets = Path(franky_sim.__file__).parent / "assets"
    ctx = mp.get_context("spawn")
    push, ready, stop = ctx.Array("d", [0.0] * 5), ctx.Event(), ctx.Event()
    server = ctx.Process(target=franka_sim.serve, args=(push,), daemon=True,
                         kwargs={"realtime": 2.0, "lifetime": 900.0, "ready": ready,
                                 "stop": stop})  # fmt: skip
    server.start()
    try:
        if not ready.wait(120):
            raise SystemExit("the simulated Franka did not start")
        fingers = ["fr3_finger_joint1", "fr3_finger_joint2"]
        urdf = sa.RobotModel.from_urdf(assets / "fr3.urdf", "fr3_hand_tcp", locked_joints=fingers)
        with Franka(franka_sim.HOST, urdf) as arm:
            home = arm.start().q.copy()
        traj = sa.identification.excitation_trajectory(urdf, 20.0, seed=0, q0=home, candidates=8)
        rec = sa.identification.run_excitation(Franka(franka_sim.HOST, urdf), urdf, traj)
        result = sa.identification.identify(urdf, rec.t, rec.q, rec.tau,
                                            friction="viscous_coulomb", armature=True,
                                            links=True)  # fmt: skip
        push[:] = [2.0, 4.0, 0.0, 10.0, 0.0]
        logs = {}
        for label, model in (("URDF", urdf), ("identified", result.apply(urdf))):
            with Franka(franka_sim.HOST, model) as arm:
                logs[label] = sa.run(scenarios.panda_controller(model), arm, 6.0)
    finally:
        stop.set()
        server.join(30)
        if server.is_alive():
            server.terminate()
    fig, ax = plt.subplots(figsize=(7, 3))
    t = logs["URDF"].t
    ax.plot(t, np.where((t >= 2.0) & (t < 4.0), 10.0, 0.0), "k--", lw=2, label="push")
    for label, log in logs.items():
        ax.plot(log.t, log.wrench_est[:, 1], lw=1.2, label=f"estimated, {label} model")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("F_y [N]")
    ax.set_title("franky-sim's FR3 through libfranka: hold, push 10 N, let go", fontsize=9,
                 loc="left")  # fmt: skip
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    compact(png)
    for label, log in logs.items():
        y = log.wrench_est[:, 1]
        print(f"{label}: push {y[log.mask(3.0, 4.0)].mean():.2f} N, 0.5 s after release "
              f"{np.abs(y[log.mask(4.45, 4.55)]).mean():.2f} N, at rest "
              f"{np.abs(y[log.mask(1.0, 2.0)]).mean():.3f} N")  # fmt: skip


def main() -> None:
    """Write docs/images/*.png."""
    OUT.mkdir(exist_ok=True)
    if "--franka" in sys.argv[1:]:
        franka_identified(OUT / "fr3_identified.png")
        return
    robot = scenarios.panda_robot()
    scenario = scenarios.contact_demo(scenarios.panda_controller(robot), scenarios.PANDA_Q0)
    log = scenario.run()
    t_push = sum(scenario.phase("push")) / 2
    with tempfile.TemporaryDirectory() as tmp, Viewer(robot) as viewer:
        page = export_replay(
            viewer,
            log.window(0.0, t_push),
            Path(tmp) / "replay.html",
            environment=scenario.environment,
            title="Franka Panda: sensorless admittance",
            notes=["resting on the table, pushed from the side"],
        )
        screenshot(page, OUT / "panda_replay.png")
    compact(OUT / "panda_replay.png")

    fig, axs = plt.subplots(2, 1, figsize=(7, 4), sharex=True)
    for ax, i, name in ((axs[0], 1, "y (side push)"), (axs[1], 2, "z (table)")):
        ax.plot(log.t, log.wrench_task[:, i], "k--", lw=2, label="true")
        ax.plot(log.t, log.wrench_est[:, i], lw=1.2, label="estimated (proposed observer)")
        ax.set_ylabel(f"F_{name[0]} [N]")
        ax.set_title(name, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(OUT / "panda_forces.png", dpi=90)
    compact(OUT / "panda_forces.png")

    from sensorless_admittance.app import plotting

    logs = {name: scenarios.paper_2dof(key).run() for key, name in
            (("eso", "ESO"), ("esmo", "ESMO"), ("proposed", "Proposed"))}  # fmt: skip
    plotting.plot_forces({k: v.window(0.15, 0.5) for k, v in logs.items()}, OUT / "paper_fig3.png")
    compact(OUT / "paper_fig3.png")
    for p in sorted(OUT.glob("*.png")):
        print(f"{p}  {p.stat().st_size / 1024:.0f} kB")


if __name__ == "__main__":
    main()
