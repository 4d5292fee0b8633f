"""Visualisation in meshcat: the live scene and self-contained replay pages.

Optional: ``pip install "sensorless-admittance[viz]"``. Importing this
subpackage does not import meshcat; creating a :class:`Viewer` does, and
raises :class:`~sensorless_admittance.OptionalDependencyError` with the
install hint when it is missing.

Colours: true contact force red, estimated force blue, reference position
green, commanded position orange, environment grey. A force arrow points
along the force the environment applies, its head at the end effector (the
way a push would be drawn), ``force_scale`` metres per newton.
"""

from .replay import animation, export_replay
from .scene import COLORS, Viewer, visual_model

__all__ = ["COLORS", "Viewer", "animation", "export_replay", "visual_model"]
