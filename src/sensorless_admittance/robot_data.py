"""Locate robot descriptions: the one this package ships, and ``example-robot-data``'s.

:func:`planar_2dof_urdf` returns the paper's 2-DOF arm, shipped inside the
package (the project's ``robots/`` folder), from any install.

``example-robot-data`` (6.x) on PyPI installs URDF, SRDF and mesh files under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots`` and no Python
loader. This module finds those files through the package's installed-file
metadata, so no loader package (which would pin an older data release) is
needed and nothing is downloaded.
"""

from __future__ import annotations

import importlib.metadata
import importlib.resources
import os
from dataclasses import dataclass
from pathlib import Path

from .exceptions import ModelLoadError

DISTRIBUTION = "example-robot-data"
"""Name of the PyPI distribution holding the robot files."""

ENV_VAR = "EXAMPLE_ROBOT_DATA_DIR"
"""Environment variable that may point at a ``robots`` folder to use instead."""


@dataclass(frozen=True)
class RobotDescription:
    """Where one example-robot-data robot lives and how the library uses it.

    Attributes:
        urdf: Path of the URDF, relative to the ``robots`` folder.
        locked_joints: Joints locked by default (e.g. gripper fingers).
        ee_frame: A sensible end-effector frame.
        axes: The task axes the arm can hold (``None``: all six).
        armature: Rotor inertia per joint the URDF lacks [kg·m²], a low
            estimate for the arm (``0``: the URDF's own, none).
    """

    urdf: str
    locked_joints: tuple[str, ...] = ()
    ee_frame: str | None = None
    axes: str | None = None
    armature: float = 0.0


KNOWN_ROBOTS: dict[str, RobotDescription] = {
    "panda": RobotDescription(
        "panda_description/urdf/panda.urdf",
        ("panda_finger_joint1", "panda_finger_joint2"),
        "panda_hand_tcp",
    ),
    "ur5": RobotDescription("ur_description/urdf/ur5_robot.urdf", (), "tool0"),
    # Kinova Jaco 2 (6 joints, 1, 4 and 6 continuous), tool frame beyond the wrist
    "kinova": RobotDescription(
        "kinova_description/robots/kinova.urdf", (), "j2s6s200_end_effector"
    ),
    # SO-100 (5 joints and a gripper, which is locked): the hand's position only; its
    # joint and link "gripper" share a name (the link's frame is the one meant). Its
    # links give 7e-5 (the wrist roll) to 3e-2 kg·m² of joint inertia; its STS3215 servos
    # (1:345 gears) add their rotors'. Without any the model is an arm that does not
    # exist: the hand's mass on a 10⁶ N/m surface rings above what 1 kHz can follow, and
    # the presets faulted. No measured figure is published (MuJoCo Menagerie's model,
    # trs_so_arm100, sets 0.1 on every joint); 0.01 is a low estimate on purpose: a model
    # that overestimates it raises the loop's gain (0.1 on an arm with 0.01: a fault at
    # rest in 36 ms), one that underestimates it only softens it (0.01 held the touch on
    # arms with none, 0.003 and 0.1).
    "so100": RobotDescription(
        "so_arm_description/urdf/so100.urdf", ("gripper",), "jaw", "x,y,z", armature=0.01
    ),
    "double_pendulum": RobotDescription(
        "double_pendulum_description/urdf/double_pendulum.urdf", (), None
    ),
}
"""Robots with curated defaults; others resolve as ``<name>_description/urdf/<name>.urdf``."""


def shipped_file(name: str) -> Path:
    """Path of a file the package ships in its ``robots`` folder (URDFs, parameter data).

    Raises:
        ModelLoadError: The file is missing from the installed package.
    """
    path = Path(str(importlib.resources.files("sensorless_admittance") / "robots" / name))
    if not path.is_file():
        raise ModelLoadError(
            f"{name} is missing from the installed package (looked at {path}); "
            "reinstall sensorless-admittance",
            str(path),
        )
    return path


def planar_2dof_urdf() -> Path:
    """Path of the paper's 2-DOF planar arm, ``planar_2dof.urdf``, shipped with the package.

    Its end-effector frame is ``ee``; it moves in the world x–z plane (task
    axes ``("x", "z")``). The parameters are assumed (the paper does not give
    them): see ``robots/README.md`` beside it.

    Raises:
        ModelLoadError: The file is missing from the installed package.
    """
    return shipped_file("planar_2dof.urdf")


def robots_dir() -> Path:
    """Return the ``robots`` folder of the installed example-robot-data files.

    Raises:
        ModelLoadError: The package is not installed or holds no robots folder.
    """
    override = os.environ.get(ENV_VAR)
    if override:
        path = Path(override)
        if not path.is_dir():
            raise ModelLoadError(f"{ENV_VAR}={override} is not a folder", override)
        return path
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        raise ModelLoadError(
            f"the {DISTRIBUTION} package is not installed; pip install {DISTRIBUTION}",
            DISTRIBUTION,
        ) from None
    for file in dist.files or ():
        parts = file.parts
        if "example-robot-data" in parts and "robots" in parts:
            idx = parts.index("robots")
            if idx > 0 and parts[idx - 1] == "example-robot-data":
                path = Path(str(dist.locate_file(Path(*parts[: idx + 1]))))
                if path.is_dir():
                    return path
    raise ModelLoadError(f"no robots folder found in the installed {DISTRIBUTION}", DISTRIBUTION)


def package_dir() -> Path:
    """Folder that resolves ``package://example-robot-data/...`` mesh URIs."""
    return robots_dir().parent.parent


def available_robots() -> list[str]:
    """Names accepted by :func:`urdf_path`, sorted."""
    root = robots_dir()
    names = {name for name, desc in KNOWN_ROBOTS.items() if (root / desc.urdf).is_file()}
    for folder in root.glob("*_description"):
        name = folder.name[: -len("_description")]
        if (folder / "urdf" / f"{name}.urdf").is_file():
            names.add(name)
    return sorted(names)


def describe(name: str) -> RobotDescription:
    """Return the description of robot ``name``.

    Raises:
        ModelLoadError: No URDF for that name; the message lists valid names.
    """
    desc = KNOWN_ROBOTS.get(name, RobotDescription(f"{name}_description/urdf/{name}.urdf"))
    if not (robots_dir() / desc.urdf).is_file():
        raise ModelLoadError(
            f'robot "{name}" not found in {DISTRIBUTION}; robots are: {available_robots()}', name
        )
    return desc


def urdf_path(name: str) -> Path:
    """Absolute path of the URDF of robot ``name``."""
    return robots_dir() / describe(name).urdf
