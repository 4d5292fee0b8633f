"""What a joint's static friction hides at rest: the bound no estimate from positions beats."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import InvalidArgumentError, ParameterError, ShapeError
from ..robot import RobotModel

__all__ = ["hidden_force"]


def hidden_force(robot: RobotModel, q: ArrayLike, static: ArrayLike) -> np.ndarray:
    """The largest force per task axis that joints held by static friction hide at ``q``.

    At rest a joint whose static friction is ``static[j]`` holds any torque within
    ``±static[j]`` without moving, so nothing measured of its position sees it. The
    force estimate reads a joint torque ``τ`` as ``J⁺ᵀ τ`` (away from singularities);
    over that box of torques its largest value on task axis ``i`` is
    ``Σ_j |(J⁺ᵀ)_ij| static[j]``, reached by the torques ``static[j] sign((J⁺ᵀ)_ij)``.
    An estimate from joint positions can be that far off at rest along that axis,
    whatever its model; an identified friction model does not change it.

    Args:
        robot: The model (its task axes and end-effector frame).
        q: The configuration (nq,) [rad].
        static: Each joint's static friction (nv,) or one for all [N·m] (for a
            fitted viscous-Coulomb model its ``coulomb`` is a lower estimate of it).

    Returns:
        Per task axis (m,) [N on translations, N·m on rotations].

    Raises:
        ShapeError: ``static`` is not one value or one per joint.
        ParameterError: ``static`` is negative or not finite.
    """
    if not isinstance(robot, RobotModel):
        raise InvalidArgumentError("robot", "a RobotModel", robot)
    level = np.asarray(static, dtype=float)
    if level.ndim > 1 or (level.ndim == 1 and level.size != robot.nv):
        raise ShapeError("static", (robot.nv,), level.shape)
    if not np.all(np.isfinite(level)) or np.any(level < 0.0):
        raise ParameterError("static", static, "finite and ≥ 0 [N·m]")
    state = robot.compute(q, np.zeros(robot.nv))
    return np.abs(state.J_pinv.T) @ np.broadcast_to(level, (robot.nv,))
