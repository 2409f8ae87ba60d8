"""Which IK solution to prefer: the arm's clearance from its workspace's obstacles, solutions ordered clear first,
and targets no pose can reach clear of them. SI (m, rad) in, messages in the config's units out."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from robokin.model.workspace import TOUCH_TOL_M, Workspace, fmt_point
from robokin.workspace.geometry import segment_box_distance
from robokin.workspace.path import Violation, blocked, check_pose, in_workspace_frame, points_ws_m

if TYPE_CHECKING:
    from robokin.arm import Arm


def blocked_target(arm: Arm, p_world_m: np.ndarray | list[float], workspace: Workspace | None) -> str | None:
    """Why no pose can put the tool point at ``p_world_m`` (world frame, m: as ``Arm.ik`` takes it) — it lies below
    the floor or inside a box — as one line in config units, or None. Cheap: ask it before IK."""
    if workspace is None or workspace.empty:
        return None
    p = in_workspace_frame(arm, p_world_m, workspace)
    unit = arm.spec.length_unit
    where = f"the target {fmt_point(tuple(float(v) for v in p), unit)}"
    if workspace.floor_z_m is not None and p[2] < workspace.floor_z_m - TOUCH_TOL_M:
        return f"{where} is below the {workspace.describe_floor(unit)}"
    for box in workspace.keep_out:
        if np.all(p > np.asarray(box.min_m) + TOUCH_TOL_M) and np.all(p < np.asarray(box.max_m) - TOUCH_TOL_M):
            return f"{where} is inside {box.describe(unit)}"
    return None


def clearance(arm: Arm, q: np.ndarray | list[float], workspace: Workspace | None) -> float | np.ndarray:
    """Signed distance (m) of the arm at ``q`` (n,) → float, (B, n) → (B,) from the nearest obstacle: > 0 the
    gap, < 0 how deep the deepest link reaches in (+inf: nothing to keep away from). The floor is measured from
    the frame origins after the base (the base origin stands on the floor by definition), a box from the whole
    of every segment. A pose is clear where ``clearance >= -TOUCH_TOL_M`` (up to the search's rounding)."""
    Q = arm.check_q(q)
    P = points_ws_m(arm, np.atleast_2d(Q), workspace)
    best = np.full(len(P), math.inf)
    if workspace is not None and workspace.floor_z_m is not None:
        best = np.minimum(best, P[:, 1:, 2].min(axis=1) - workspace.floor_z_m)
    for box in () if workspace is None else workspace.keep_out:
        sd, _ = segment_box_distance(P[:, :-1], P[:, 1:], np.asarray(box.min_m), np.asarray(box.max_m))
        best = np.minimum(best, sd.min(axis=1))
    return float(best[0]) if Q.ndim == 1 else best


def prefer_clear(arm: Arm, candidates_q: list[np.ndarray] | np.ndarray, workspace: Workspace | None,
                 seed_q: np.ndarray | list[float]) -> list[np.ndarray]:
    """IK solutions ordered clear of the workspace first (:func:`check_pose`), then nearest ``seed_q``
    (Euclidean in joint space, as IK orders them); stable, so equal distances keep their order."""
    seed = np.asarray(seed_q, dtype=float)
    cands = [np.asarray(q, dtype=float) for q in candidates_q]
    if not cands:
        return []
    Q = np.stack(cands)
    order = np.lexsort((np.linalg.norm(Q - seed, axis=1), blocked(arm, Q, workspace)))
    return [cands[i] for i in order]


def first_clear(arm: Arm, candidates_q: list[np.ndarray] | np.ndarray, workspace: Workspace | None,
                seed_q: np.ndarray | list[float]) -> tuple[np.ndarray | None, Violation | None]:
    """The clear candidate nearest ``seed_q`` and None, or (None, the nearest candidate's violation) when none is
    clear, or (None, None) when there is no candidate."""
    ordered = prefer_clear(arm, candidates_q, workspace, seed_q)
    if not ordered:
        return None, None
    v = check_pose(arm, ordered[0], workspace)
    return (ordered[0], None) if v is None else (None, v)
