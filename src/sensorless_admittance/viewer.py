"""Meshcat visualisation: robot, environment, force arrows, markers, replays.

Optional: ``pip install "sensorless-admittance[viz]"``. Meshcat runs its own
local server (a subprocess on 127.0.0.1); :class:`Viewer` starts it, and
:meth:`Viewer.close` (or leaving a ``with`` block) stops it. A replay built
from a :class:`~sensorless_admittance.SimulationLog` exports as one
self-contained HTML page that opens in any browser with no server running.

Colours: true contact force red, estimated force blue, reference position
green, commanded position orange, environment grey. A force arrow points
along the force the environment applies, its head at the end effector (the
way a push would be drawn), ``force_scale`` metres per newton.
"""

from __future__ import annotations

import contextlib
import html
import io
import logging
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pinocchio as pin

from .environments import CompositeEnvironment, Environment, SpringDamperPlane
from .exceptions import (
    ModelLoadError,
    OptionalDependencyError,
    SensorlessAdmittanceError,
    ViewerError,
)
from .robot import RobotModel
from .simulator import SimulationLog

log = logging.getLogger(__name__)

COLORS = {
    "true": 0xD62728,
    "estimate": 0x1F77B4,
    "reference": 0x2CA02C,
    "commanded": 0xFF7F0E,
    "environment": 0x9A9A9A,
}
LEGEND = [
    ("true contact force", "true"),
    ("estimated contact force", "estimate"),
    ("reference position p_d", "reference"),
    ("commanded position p_c", "commanded"),
]


def _meshcat():
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
    except ImportError:
        raise OptionalDependencyError("meshcat", "viz") from None
    return meshcat


def _rotation_y_to(direction: np.ndarray) -> np.ndarray:
    """Rotation taking the y axis (meshcat cylinders) onto ``direction``."""
    n = np.linalg.norm(direction)
    if n < 1e-12:
        return np.eye(3)
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), direction / n).matrix()


def _probe(zmq_url: str, timeout: float) -> None:
    """Ask the meshcat server at ``zmq_url`` for its URL; raise if it does not answer.

    meshcat's own client waits forever for a server that is not there.
    """
    import zmq

    sock = zmq.Context.instance().socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
    try:
        sock.connect(zmq_url)
        sock.send(b"url")
        sock.recv()
    except zmq.ZMQError as exc:
        raise ViewerError(
            f"no meshcat server answers at {zmq_url} within {timeout:g} s ({exc}); start one "
            "with: python -m meshcat.servers.zmqserver, or leave zmq_url unset to start one here"
        ) from exc
    finally:
        sock.close()


def visual_model(robot: RobotModel) -> pin.GeometryModel:
    """The robot's visual geometry, reduced like the robot (locked joints removed).

    Raises:
        SensorlessAdmittanceError: The robot was not loaded from a URDF.
    """
    src = robot.source
    if "urdf" not in src:
        raise SensorlessAdmittanceError("the robot was not loaded from a URDF: no visual geometry")
    full = pin.buildModelFromUrdf(src["urdf"])
    try:
        geom = pin.buildGeomFromUrdf(
            full, src["urdf"], pin.GeometryType.VISUAL, package_dirs=src["package_dirs"]
        )
    except (RuntimeError, ValueError) as exc:
        raise ModelLoadError(
            f"could not load the visual meshes of {src['urdf']}: {exc}. Pass the folders that "
            "resolve its package:// URIs (package_dirs=..., or --package-dir on the command line)",
            src["urdf"],
        ) from exc
    locked = [full.getJointId(n) for n in src.get("locked_joints", [])]
    if locked:
        q_ref = np.array(src["locked_configuration"])
        _, geoms = pin.buildReducedModel(full, [geom], locked, q_ref)
        geom = geoms[0]
    return geom


class Viewer:
    """A meshcat scene of one robot with force arrows and position markers.

    Args:
        robot: The robot to show.
        zmq_url: Connect to a running meshcat server instead of starting one.
        force_scale: Arrow length per unit force [m/N].
        root: Name of the scene node of the robot.
        timeout: How long to wait for the server at ``zmq_url`` to answer [s].

    Raises:
        OptionalDependencyError: meshcat is not installed.
        ViewerError: The server could not be started, or ``zmq_url`` does not answer.
    """

    def __init__(
        self,
        robot: RobotModel,
        *,
        zmq_url: str | None = None,
        force_scale: float = 0.015,
        root: str = "robot",
        timeout: float = 5.0,
    ):
        meshcat = _meshcat()
        from pinocchio.visualize import MeshcatVisualizer

        self.robot = robot
        self.force_scale = float(force_scale)
        self._mc = meshcat
        visuals = visual_model(robot)  # before any server starts: a bad URDF leaves none behind
        if zmq_url is not None:
            _probe(zmq_url, timeout)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL; see .url
                self._vis = meshcat.Visualizer(zmq_url=zmq_url)
        except Exception as exc:  # noqa: BLE001 - meshcat raises bare RuntimeError/zmq errors
            where = zmq_url or "a local meshcat server (python -m meshcat.servers.zmqserver)"
            raise ViewerError(
                f"could not start or reach {where}: {exc}. The headless outputs do not need "
                "it (pass --no-replay); check that meshcat is installed: "
                'pip install "sensorless-admittance[viz]"'
            ) from exc
        self._viz = MeshcatVisualizer(pin.Model(robot.model), None, visuals)
        self._viz.initViewer(viewer=self._vis)
        self._viz.loadViewerModel(rootNodeName=root)
        self._root = root
        self._build_overlays()
        self.auto_camera(robot.neutral())
        self.display(robot.neutral())

    # ----------------------------------------------------------------- access
    @property
    def url(self) -> str:
        """Web address of the live viewer."""
        return self._vis.url()

    @property
    def visualizer(self):
        """The underlying ``meshcat.Visualizer``."""
        return self._vis

    # --------------------------------------------------------------- drawing
    def _build_overlays(self) -> None:
        g = self._mc.geometry
        # the true arrow is wide and translucent, the estimate thin and solid, so both
        # stay visible when they coincide
        for name, radius, opacity in (("true", 0.011, 0.45), ("estimate", 0.005, 1.0)):
            mat = g.MeshLambertMaterial(
                color=COLORS[name], opacity=opacity, transparent=opacity < 1
            )
            body = self._vis["forces"][name]["body"]
            body["shaft"].set_object(g.Cylinder(0.8, radius), mat)
            body["shaft"].set_transform(pin.SE3(np.eye(3), np.array([0.0, 0.4, 0.0])).homogeneous)
            body["head"].set_object(g.Cylinder(0.2, radiusTop=0.0, radiusBottom=2.5 * radius), mat)
            body["head"].set_transform(pin.SE3(np.eye(3), np.array([0.0, 0.9, 0.0])).homogeneous)
        for name in ("reference", "commanded"):
            self._vis["markers"][name].set_object(
                g.Sphere(0.012),
                g.MeshLambertMaterial(color=COLORS[name], opacity=0.8, transparent=True),
            )

    def set_camera(
        self, target: Iterable[float] = (0.3, 0.0, 0.3), offset: Iterable[float] = (1.1, 1.0, 0.5)
    ) -> None:
        """Point the camera at ``target`` from ``target + offset`` (world frame) [m]."""
        target = np.asarray(tuple(target), float)
        dx, dy, dz = (float(x) for x in offset)
        self._vis["/Cameras/default"].set_transform(pin.SE3(np.eye(3), target).homogeneous)
        # the camera node below "rotated" lives in three.js axes (y up)
        self._vis["/Cameras/default/rotated/<object>"].set_property("position", [dx, dz, -dy])

    def auto_camera(self, q: np.ndarray) -> None:
        """Frame the arm at ``q``: x–z planar arms from the side, others from the front-right."""
        p = self.robot.ee_pose(q).translation
        reach = max(float(np.linalg.norm(p)), 0.2)
        target = np.array([p[0] / 2, p[1] / 2, max(p[2] / 2, 0.1)])
        if "y" not in self.robot.axes and "x" in self.robot.axes:
            direction = np.array([0.15, -1.0, 0.35])  # x-z plane arm: look along +y
        else:
            direction = np.array([1.0, 0.8, 0.65])
        self.set_camera(target, direction / np.linalg.norm(direction) * 1.6 * reach)

    def draw_environment(self, environment: Environment, extent: float = 0.6) -> None:
        """Draw the walls and tables of ``environment`` (spring-damper planes).

        Args:
            environment: Any environment; the planes in it are drawn as thin slabs.
            extent: Side of the drawn slab [m].
        """
        g = self._mc.geometry
        self._vis["environment"].delete()
        parts = (
            environment.parts if isinstance(environment, CompositeEnvironment) else (environment,)
        )
        planes = [p for p in parts if isinstance(p, SpringDamperPlane)]
        for i, plane in enumerate(planes):
            thick = 0.01
            rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), plane.normal).matrix()
            centre = plane.point - plane.normal * thick / 2
            node = self._vis["environment"][f"plane{i}"]
            node.set_object(
                g.Box([extent, extent, thick]),
                g.MeshLambertMaterial(color=COLORS["environment"], opacity=0.35, transparent=True),
            )
            node.set_transform(pin.SE3(rot, centre).homogeneous)

    def _arrow_pose(self, tip, force) -> tuple[np.ndarray, list[float]]:
        """Pose and scale of an arrow along ``force`` whose head touches ``tip``."""
        force = np.asarray(force, float)
        length = float(np.linalg.norm(force)) * self.force_scale
        tail = np.asarray(tip, float) - force * self.force_scale
        transform = pin.SE3(_rotation_y_to(force), tail).homogeneous
        scale = [1.0, max(length, 1e-4), 1.0] if length > 1e-4 else [1e-4, 1e-4, 1e-4]
        return transform, scale

    def display(
        self,
        q: np.ndarray,
        *,
        force_true: np.ndarray | None = None,
        force_est: np.ndarray | None = None,
        reference: np.ndarray | None = None,
        commanded: np.ndarray | None = None,
    ) -> None:
        """Show configuration ``q`` with optional force arrows and markers.

        Args:
            q: Joint positions.
            force_true: True force on the end effector, world axes (3,) [N].
            force_est: Estimated force (3,) [N].
            reference: Reference position (3,) [m].
            commanded: Commanded position (3,) [m].
        """
        q = self.robot.check_q(q)
        self._viz.display(q)
        origin = self.robot.ee_pose(q).translation
        for name, force in (("true", force_true), ("estimate", force_est)):
            node = self._vis["forces"][name]
            transform, scale = self._arrow_pose(origin, np.zeros(3) if force is None else force)
            node.set_transform(transform)
            node["body"].set_property("scale", scale)
        for name, pos in (("reference", reference), ("commanded", commanded)):
            node = self._vis["markers"][name]
            node.set_property("visible", pos is not None)
            if pos is not None:
                node.set_transform(pin.SE3(np.eye(3), np.asarray(pos, float)).homogeneous)

    # --------------------------------------------------------------- replays
    def animation(self, sim_log: SimulationLog, fps: float = 30.0):
        """Build a meshcat animation of a run (robot, arrows, markers).

        Args:
            sim_log: The run.
            fps: Frames per second of the replay (the log is resampled).
        """
        mc = self._mc
        anim = mc.animation.Animation(default_framerate=fps)
        model, data = self._viz.model, self._viz.data
        gmodel, gdata = self._viz.visual_model, self._viz.visual_data
        names = [
            self._viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in gmodel.geometryObjects
        ]
        scales = [np.diag(np.concatenate((g.meshScale, [1.0]))) for g in gmodel.geometryObjects]
        t_end = float(sim_log.t[-1])
        n_frames = int(np.floor(t_end * fps)) + 1
        idx = np.searchsorted(sim_log.t, np.arange(n_frames) / fps).clip(0, len(sim_log.t) - 1)
        rows = list(sim_log.task_rows)
        f_est = np.zeros((len(sim_log.t), 6))
        f_est[:, rows] = sim_log.wrench_est
        for frame, k in enumerate(idx):
            q = sim_log.q[k]
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, gmodel, gdata)
            with anim.at_frame(self._vis, frame) as f:
                for i, name in enumerate(names):
                    f[name].set_transform(gdata.oMg[i].homogeneous @ scales[i])
                origin = sim_log.position[k]
                for arrow, force in (("true", sim_log.wrench[k, :3]), ("estimate", f_est[k, :3])):
                    transform, scale = self._arrow_pose(origin, force)
                    f["forces"][arrow].set_transform(transform)
                    f["forces"][arrow]["body"].set_property("scale", "vector3", scale)
                for marker, pos in (
                    ("reference", sim_log.reference_position[k]),
                    ("commanded", sim_log.commanded_position[k]),
                ):
                    f["markers"][marker].set_transform(pin.SE3(np.eye(3), pos).homogeneous)
        return anim

    def export_replay(
        self,
        sim_log: SimulationLog,
        path: str | Path,
        *,
        environment: Environment | None = None,
        fps: float = 30.0,
        title: str = "sensorless admittance replay",
        notes: Iterable[str] = (),
    ) -> Path:
        """Write a self-contained replay page of a run; return its path.

        The page holds the scene, the meshes and the animation (it plays on
        open; the meshcat panel has the controls), plus a legend.
        """
        if environment is not None:
            self.draw_environment(environment)
        # The viewer restores the pre-animation scene when playback ends: make that
        # scene the last frame, so that the page rests on the end of the run.
        rows = list(sim_log.task_rows)
        f_est = np.zeros(6)
        f_est[rows] = sim_log.wrench_est[-1]
        self.display(
            sim_log.q[-1],
            force_true=sim_log.wrench[-1, :3],
            force_est=f_est[:3],
            reference=sim_log.reference_position[-1],
            commanded=sim_log.commanded_position[-1],
        )
        self._vis.set_animation(self.animation(sim_log, fps), play=True, repetitions=1)
        page = self._vis.static_html()
        legend = "".join(
            f'<div><span style="display:inline-block;width:12px;height:12px;margin-right:6px;'
            f'background:#{COLORS[key]:06x}"></span>{html.escape(label)}</div>'
            for label, key in LEGEND
        )
        extra = "".join(f"<div>{html.escape(n)}</div>" for n in notes)
        overlay = (
            '<div id="sa-legend" style="position:fixed;left:10px;bottom:10px;z-index:10;'
            "font:13px sans-serif;background:rgba(255,255,255,0.85);padding:8px 10px;"
            f'border-radius:4px"><b>{html.escape(title)}</b>{legend}'
            f"<div>arrows: {self.force_scale * 1000:g} mm per N</div>{extra}</div>"
        )
        page = (
            page.replace("</body>", overlay + "</body>", 1) if "</body>" in page else page + overlay
        )
        path = Path(path)
        path.write_text(page, encoding="utf-8")
        return path

    # -------------------------------------------------------------- shutdown
    def close(self) -> None:
        """Stop the meshcat server this viewer started (if any)."""
        window = self._vis.window
        proc = getattr(window, "server_proc", None)
        try:
            window.zmq_socket.close(linger=0)
        except Exception:  # noqa: BLE001 - closing is best effort; the process goes next
            log.debug("zmq socket close failed", exc_info=True)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        for stream in (getattr(proc, "stdout", None), getattr(proc, "stderr", None)):
            if stream is not None:
                stream.close()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
