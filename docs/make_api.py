"""Generate docs/api.md from the package's docstrings.

    python docs/make_api.py          # rewrite docs/api.md
    python docs/make_api.py --check  # exit 1 if docs/api.md is out of date

The test suite runs the check, so the reference always matches the code.
"""

from __future__ import annotations

import argparse
import inspect
import sys
from pathlib import Path

import sensorless_admittance as sa

OUT = Path(__file__).resolve().parent / "api.md"
MODULES = {
    # None: the module's __all__
    "sensorless_admittance.observers": None,
    "sensorless_admittance.exceptions": None,
    "sensorless_admittance.friction": None,
    "sensorless_admittance.identification": None,
    "sensorless_admittance.simulation": None,
    "sensorless_admittance.hardware": None,
    "sensorless_admittance.hardware.franka_sim": ["serve", "ARMATURE", "FRICTION", "HOST"],
    "sensorless_admittance.admittance": ["AdmittanceFilter", "AdmittanceState"],
    "sensorless_admittance.backstepping": ["BacksteppingLoop", "InnerLoopOutput"],
    "sensorless_admittance.dynamics": ["RobotDynamics", "RobotState"],
    "sensorless_admittance.task": ["TaskSpace"],
    "sensorless_admittance.detection": ["CollisionDetector", "FRANKA_JOINT_THRESHOLDS"],
    "sensorless_admittance.stability": ["ContactStabilizer"],
    "sensorless_admittance.supervision": ["MeasurementSupervisor"],
    "sensorless_admittance.pipeline": ["observe", "control", "compile_step", "Step"],
    "sensorless_admittance.limits": ["JointLimitGuard"],
    "sensorless_admittance.visualization": ["Viewer", "export_replay", "animation", "visual_model"],
    "sensorless_admittance.app.scenarios": [
        "Scenario",
        "paper_2dof",
        "panda_push",
        "contact_demo",
        "panda_robot",
        "planar_robot",
        "panda_controller",
        "paper_controller",
        "default_controller",
        "observer_params",
        "planar_ik",
        "Waypoints",
    ],
    "sensorless_admittance.app.metrics": [
        "step_metrics",
        "StepMetrics",
        "contact_summary",
        "ContactSummary",
        "format_table",
        "format_column",
    ],
    "sensorless_admittance.app.outputs": ["write_outputs", "live_callback"],
    "sensorless_admittance.app.plotting": [
        "plot_forces",
        "plot_positions",
        "plot_torques",
        "plot_velocity_error",
    ],
    "sensorless_admittance.robot_data": ["robots_dir", "available_robots", "urdf_path"],
}


def _doc(obj) -> str:
    return inspect.cleandoc(obj.__doc__ or "(undocumented)")


def _signature(name: str, obj) -> str:
    try:
        sig = str(inspect.signature(obj))
    except (TypeError, ValueError):
        return name
    sig = sig.replace("(self, ", "(").replace("(self)", "()").replace("'", "")
    return f"{name}{sig}"


def _entry(name: str, obj, level: str = "###") -> list[str]:
    lines = [f"{level} `{name}`", ""]
    if inspect.isclass(obj) or inspect.isfunction(obj):
        lines += ["```text", _signature(name, obj), "```", ""]
    lines += [_doc(obj), ""]
    if inspect.isclass(obj) and not issubclass(obj, BaseException):
        for attr, member in sorted(vars(obj).items()):
            if attr.startswith("_"):
                continue
            if isinstance(member, property):
                lines += [f"- `{attr}` (property): {_doc(member).splitlines()[0]}"]
            elif inspect.isfunction(member) or isinstance(member, (classmethod, staticmethod)):
                fn = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
                first = _doc(fn).splitlines()[0]
                lines += [f"- `{_signature(attr, fn)}`: {first}"]
        lines += [""]
    return lines


def render() -> str:
    """The text of docs/api.md."""
    lines = [
        "# API reference",
        "",
        "Generated from the docstrings by `docs/make_api.py`; do not edit by hand.",
        "",
        "## `sensorless_admittance`",
        "",
        _doc(sa),
        "",
    ]
    for name in sa.__all__:
        obj = getattr(sa, name)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            lines += _entry(name, obj)
        else:
            lines += [f"### `{name}`", "", f"`{obj!r}`", ""]
    for module_name, names in MODULES.items():
        module = __import__(module_name, fromlist=["_"])
        lines += [f"## `{module_name}`", "", _doc(module), ""]
        for name in module.__all__ if names is None else names:
            obj = getattr(module, name)
            if inspect.isclass(obj) or inspect.isfunction(obj):
                lines += _entry(name, obj)
            else:
                lines += [f"### `{name}`", "", f"`{obj!r}`", ""]
    return "\n".join(lines).rstrip() + "\n"


def main() -> int:
    """Write or check docs/api.md."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--check", action="store_true", help="fail if docs/api.md is stale")
    args = parser.parse_args()
    text = render()
    if args.check:
        if not OUT.exists() or OUT.read_text(encoding="utf-8") != text:
            print("docs/api.md is out of date: run python docs/make_api.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text, encoding="utf-8")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
