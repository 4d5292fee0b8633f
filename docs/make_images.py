"""Regenerate the small images under docs/images (needs chromium and meshcat).

    python docs/make_images.py

Runs the Panda demo and the paper study, takes a headless-Chromium screenshot
of the replay page at the middle of the side push, and writes compact PNGs.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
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


def main() -> None:
    """Write docs/images/*.png."""
    OUT.mkdir(exist_ok=True)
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
