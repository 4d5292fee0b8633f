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
    ``±static[j]`` without moving. A force ``F`` at the hand whose joint torques
    ``Jᵀ F`` all stay within that is held without any joint moving, so nothing measured
    of the positions sees it, whatever the estimator and its model. Per task axis ``i``
    this is ``max Fᵢ`` subject to ``|Jᵀ F| ≤ static`` (a linear program). The library's
    estimate ``J⁺ᵀ τ`` can be further off (up to ``Σ_j |(J⁺ᵀ)_ij| static[j]`` on a
    redundant arm, whose held torques need not be any force's).

    Args:
        robot: The model (its task axes and end-effector frame).
        q: The configuration (nq,) [rad].
        static: Each joint's static friction (nv,) or one for all [N·m] (for a
            fitted viscous-Coulomb model its ``coulomb`` is a lower estimate of it).

    Returns:
        Per task axis (m,) [N on translations, N·m on rotations]; ``inf`` on an axis
        no joint moves (at a singularity).

    Raises:
        ShapeError: ``static`` is not one value or one per joint, or ``q`` is not nq long.
        ParameterError: ``static`` is not a number ≥ 0.
    """
    from scipy.optimize import linprog  # (scipy is imported where it is used)

    if not isinstance(robot, RobotModel):
        raise InvalidArgumentError("robot", "a RobotModel", robot)
    try:
        level = np.asarray(static, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("static", static, "a number ≥ 0 [N·m] or one per joint") from None
    if level.ndim > 1 or (level.ndim == 1 and level.size != robot.nv):
        raise ShapeError("static", (robot.nv,), level.shape)
    if not np.all(np.isfinite(level)) or np.any(level < 0.0):
        raise ParameterError("static", static, "finite and ≥ 0 [N·m]")
    level = np.broadcast_to(level, (robot.nv,))
    J = robot.compute(q, np.zeros(robot.nv)).J  # (m, n)
    rows, bound = np.vstack((J.T, -J.T)), np.concatenate((level, level))
    out = np.empty(J.shape[0])
    for i in range(J.shape[0]):
        goal = np.zeros(J.shape[0])
        goal[i] = -1.0
        sol = linprog(goal, A_ub=rows, b_ub=bound, bounds=(None, None), method="highs")
        out[i] = np.inf if sol.status == 3 else -sol.fun  # (3: unbounded)
    return out
