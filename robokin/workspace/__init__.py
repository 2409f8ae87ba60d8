"""The workspace an arm stays in: the floor it stands on and keep-out boxes (config ``workspace:``), and the arm's
links checked against them — poses, whole paths densely, clearance for IK, and data to draw.

- :mod:`robokin.model.workspace`: :class:`Workspace`, :class:`Box`, :func:`parse_workspace` (the YAML block).
- :mod:`robokin.workspace.geometry`: exact segment tests against a half-space and a box (numpy).
- :mod:`robokin.workspace.path`: the links, :func:`check_pose`, :func:`blocked` (a batch), :func:`check_path`
  (dense), :func:`first_contact` (as dense, without the details: a :class:`Contact`), :class:`Violation`,
  :class:`WorkspaceError`, :func:`require_clear_path`.
- :mod:`robokin.workspace.clear`: :func:`clearance`, :func:`prefer_clear`, :func:`first_clear` (IK's choice),
  :func:`blocked_target`.
- :mod:`robokin.workspace.guard`: what planning uses: :func:`require_clear_target`, :func:`plan_clear` (IK's
  answers clear first, the first whose whole path stays clear), :func:`require_clear_planned`,
  :func:`planned_contact`.
- :mod:`robokin.workspace.draw`: :func:`workspace_drawing` (corners and edges, world frame).

Base frame, SI (m, rad) inside; messages in the config's length unit.
"""

from __future__ import annotations

from robokin.model.workspace import TOUCH_TOL_M, Box, Workspace, WorkspaceFrame, parse_workspace
from robokin.workspace.clear import blocked_target, clearance, first_clear, prefer_clear
from robokin.workspace.draw import BoxDrawing, WorkspaceDrawing, workspace_drawing
from robokin.workspace.guard import (
    check_planned,
    plan_clear,
    planned_contact,
    require_clear_planned,
    require_clear_target,
    workspace_of,
)
from robokin.workspace.path import (
    DEFAULT_STEP_M,
    Contact,
    Obstacle,
    Violation,
    WorkspaceError,
    blocked,
    check_path,
    check_pose,
    first_contact,
    link_names,
    require_clear_path,
)

__all__ = [
    "DEFAULT_STEP_M",
    "TOUCH_TOL_M",
    "Box",
    "BoxDrawing",
    "Contact",
    "Obstacle",
    "Violation",
    "Workspace",
    "WorkspaceDrawing",
    "WorkspaceError",
    "WorkspaceFrame",
    "blocked",
    "blocked_target",
    "check_path",
    "check_planned",
    "check_pose",
    "clearance",
    "first_clear",
    "first_contact",
    "link_names",
    "parse_workspace",
    "plan_clear",
    "planned_contact",
    "prefer_clear",
    "require_clear_path",
    "require_clear_planned",
    "require_clear_target",
    "workspace_drawing",
    "workspace_of",
]
