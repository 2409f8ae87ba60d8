"""The workspace as planning uses it: a target's joint values chosen clear of the floor and the keep-out boxes,
and every planned path refused where it would take a link into them — before anything moves.

:func:`require_clear_target` refuses a tool point that is itself in an obstacle (no pose can reach it);
:func:`clear_goals` gives IK's answer and, when that one is blocked or its path is, every other solution, clear
ones first; :func:`plan_clear` plans to them in turn and returns the first trajectory that stays clear.
Arrays in SI (m, rad), the arm's world frame for targets; messages in the config's length unit.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Protocol, TypeVar

import numpy as np

from robokin.model.workspace import Workspace
from robokin.workspace.clear import blocked_target, prefer_clear
from robokin.workspace.path import (
    Contact,
    Violation,
    WorkspaceError,
    blocked,
    check_path,
    check_pose,
    first_contact,
)

if TYPE_CHECKING:
    from robokin.arm import Arm


def workspace_of(arm: Arm) -> Workspace | None:
    """The arm's configured workspace, or None when it has none or forbids nothing."""
    ws = arm.spec.workspace
    return None if ws is None or ws.empty else ws


def require_clear_target(arm: Arm, target: np.ndarray) -> None:
    """Raise :class:`WorkspaceError` when the tool point of ``target`` (a point (3,) or pose (4, 4), world, m)
    lies below the floor or inside a box: no joint values can put it there."""
    ws = workspace_of(arm)
    if ws is None:
        return
    t = np.asarray(target, dtype=float)
    why = blocked_target(arm, t[:3, 3] if t.shape == (4, 4) else t, ws)
    if why is not None:
        raise WorkspaceError(f"the tool point cannot go there: {why}")


def clear_goals(arm: Arm, target: np.ndarray, q_seed: np.ndarray, q_first: np.ndarray) -> Iterator[np.ndarray]:
    """Goal joint values for ``target`` to try in turn: IK's answer ``q_first`` (nearest ``q_seed``) when it is
    clear, then, only when asked for more (its path was blocked, or it was), every solution of a full IK
    search, clear ones first, nearest ``q_seed`` first. Blocked solutions are not yielded."""
    ws = workspace_of(arm)
    first_ok = ws is None or not bool(blocked(arm, np.asarray(q_first)[None], ws)[0])
    if first_ok:
        yield np.asarray(q_first, dtype=float)
    if ws is None:
        return
    res = arm.ik(target, q_seed, all_solutions=True)
    for q in prefer_clear(arm, list(res.solutions) if res.success else [], ws, q_seed):
        if bool(blocked(arm, q[None], ws)[0]):
            return
        if not np.allclose(q, q_first, atol=1e-9) or not first_ok:
            yield q


def check_planned(arm: Arm, q_path: np.ndarray, t_s: np.ndarray | None = None) -> Violation | None:
    """The first place a planned joint path (N, n) enters the workspace's obstacles (densely, every link), or
    None. A path that starts with a link already inside (the arm stands there now) may take it out."""
    return check_path(arm, q_path, workspace_of(arm), t_s=t_s, allow_start_inside=True)


def planned_contact(arm: Arm, q_path: np.ndarray) -> Contact | None:
    """Where a planned joint path (N, n), checked as :func:`check_planned` checks it, first takes a link into an
    obstacle, without the violation's point and depth (:func:`~robokin.workspace.path.first_contact`: cheap
    enough for every control cycle), or None."""
    return first_contact(arm, q_path, workspace_of(arm), allow_start_inside=True)


def require_clear_planned(arm: Arm, q_path: np.ndarray, t_s: np.ndarray | None = None, what: str = "") -> None:
    """:func:`check_planned`, raising :class:`WorkspaceError` with the one line (``what``: a prefix such as
    ``"the approach: "``)."""
    v = check_planned(arm, q_path, t_s)
    if v is not None:
        raise WorkspaceError(what + v.message(arm.spec.length_unit), v)


class PlannedPath(Protocol):
    """A planned path as :class:`robokin.motion.planning.Trajectory` has it: ``q`` (N, n), ``t_s`` (N,)."""

    q: np.ndarray
    t_s: np.ndarray


P = TypeVar("P", bound=PlannedPath)


def plan_clear(arm: Arm, target: np.ndarray, q_seed: np.ndarray, q_first: np.ndarray,
               plan: Callable[[np.ndarray], P]) -> P:
    """The first of ``plan(goal)`` over :func:`clear_goals` whose whole path stays clear (IK's answer first, so
    an arm without a workspace plans exactly as before). Raises :class:`WorkspaceError`: the first planned
    path's violation when every clear goal's path is blocked, or, when no answer is clear at all, that no joint
    values reach the target clear of the workspace, naming the link of IK's nearest answer."""
    if workspace_of(arm) is None:
        return plan(q_first)
    first: Violation | None = None
    for q_goal in clear_goals(arm, target, q_seed, q_first):
        traj = plan(q_goal)
        v = check_planned(arm, traj.q, traj.t_s)
        if v is None:
            return traj
        first = first or v
    if first is not None:
        raise WorkspaceError(first.message(arm.spec.length_unit), first)
    v = check_pose(arm, q_first, workspace_of(arm))
    tail = "" if v is None else ": " + v.message(arm.spec.length_unit)
    raise WorkspaceError("no joint values reach the target with the arm clear of its workspace" + tail, v)
