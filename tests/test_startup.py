"""``import sensorless_admittance`` loads neither scipy nor numba; they load when used.

scipy (``scipy.signal`` alone took 1.5 s of the 2 s import) is for
identification, numba for the compiled plant and step (numba imports parts of
scipy itself, not ``scipy.signal``). Each check runs in a fresh interpreter on
the copy of the package this suite imports.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import sensorless_admittance as sa

SRC = str(Path(sa.__file__).resolve().parents[1])
URDF = str(Path(__file__).resolve().parents[1] / "robots" / "planar_2dof.urdf")


def fresh(code: str) -> list[str]:
    """What ``code`` prints in a new interpreter, one line each."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")]))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    return res.stdout.split("\n")[:-1]


def test_importing_the_package_loads_no_scipy():
    # identification imports it where it filters and fits, the simulation not at all
    out = fresh("import sys, sensorless_admittance\nprint('scipy' in sys.modules)")
    assert out == ["False"]


def test_importing_the_package_loads_no_numba():
    # the plant imports its kernels when it builds them; the controller core
    # (compiled.py, _kernels.py) must keep its own import of numba lazy too
    out = fresh("import sys, sensorless_admittance\nprint('numba' in sys.modules)")
    assert out == ["False"]


def test_numba_loads_with_the_first_compiled_plant():
    code = (
        "import sys\n"
        "import sensorless_admittance as sa\n"
        f"robot = sa.RobotModel.from_urdf({URDF!r}, 'ee', axes=('x', 'z'))\n"
        "plant = sa.simulation.Plant(robot, sa.simulation.StepForce([0, 0, 1.0]), compiled=False)\n"
        "print(plant.unsupported(), 'numba' in sys.modules)\n"
        "plant = sa.simulation.Plant(robot, sa.simulation.StepForce([0, 0, 1.0]))\n"
        "print(plant.compiled, 'numba' in sys.modules)\n"
    )
    assert fresh(code) == ["None False", "True True"]


def test_without_numba_the_plant_says_so_and_runs_in_python():
    code = (
        "import sys\n"
        "sys.modules['numba'] = None  # as if it were not installed\n"
        "import numpy as np\n"
        "import sensorless_admittance as sa\n"
        f"robot = sa.RobotModel.from_urdf({URDF!r}, 'ee', axes=('x', 'z'))\n"
        "plant = sa.simulation.Plant(robot, sa.simulation.StepForce([0, 0, 1.0]))\n"
        "print(plant.compiled, plant.unsupported())\n"
        "try:\n"
        "    sa.simulation.Plant(robot, compiled=True)\n"
        "except sa.exceptions.ParameterError as exc:\n"
        "    print('numba is not installed' in str(exc))\n"
        "print(plant.wrench(0.0, np.zeros(2), np.zeros(2))[2])\n"
    )
    assert fresh(code) == ["False numba is not installed", "True", "1.0"]
