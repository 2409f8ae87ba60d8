"""The workspace as pure data for pictures: the floor as a square and every keep-out box as corners and edges,
in the world frame (m), for matplotlib (``Line3DCollection``, ``Poly3DCollection``) and for the panel (viser's
``add_line_segments`` / ``add_box``). Nothing here imports a plotting library.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robokin.model.workspace import Box, Workspace, WorkspaceFrame

_CORNERS = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)
BOX_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1])
"""The 12 edges of a box as pairs of :attr:`BoxDrawing.corners_m` indices."""
BOX_FACES = np.array([[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]])
"""The 6 faces of a box as quadrilaterals of corner indices (for a filled, translucent drawing)."""


@dataclass(frozen=True)
class BoxDrawing:
    """One keep-out box in the world: ``corners_m`` (8, 3), ``edges_m`` (12, 2, 3), ``faces_m`` (6, 4, 3); and,
    for a solid (viser's ``add_box``), its ``centre_m`` (3,), ``size_m`` (3,, along the base axes) and
    ``R_world_box`` (3, 3), the base frame's rotation."""

    name: str
    corners_m: np.ndarray
    edges_m: np.ndarray
    faces_m: np.ndarray
    centre_m: np.ndarray
    size_m: np.ndarray
    R_world_box: np.ndarray


@dataclass(frozen=True)
class WorkspaceDrawing:
    """The floor (None: no floor) as ``floor_corners_m`` (4, 3), a closed loop, and every box, world frame (m)."""

    floor_corners_m: np.ndarray | None
    boxes: tuple[BoxDrawing, ...]

    def segments_m(self) -> np.ndarray:
        """Every edge to draw, (K, 2, 3): the floor's outline, then each box's 12 edges."""
        parts = [b.edges_m for b in self.boxes]
        if self.floor_corners_m is not None:
            c = self.floor_corners_m
            parts.insert(0, np.stack([c, np.roll(c, -1, axis=0)], axis=1))
        return np.concatenate(parts) if parts else np.zeros((0, 2, 3))


def _to_world(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ T[:3, :3].T + T[:3, 3]


def _box(box: Box, T: np.ndarray) -> BoxDrawing:
    lo, hi = np.asarray(box.min_m), np.asarray(box.max_m)
    corners = _to_world(T, lo + _CORNERS * (hi - lo))
    return BoxDrawing(name=box.name, corners_m=corners, edges_m=corners[BOX_EDGES], faces_m=corners[BOX_FACES],
                      centre_m=_to_world(T, (lo + hi) / 2), size_m=hi - lo, R_world_box=T[:3, :3].copy())


def workspace_drawing(workspace: Workspace | None, *, T_world_base: np.ndarray | None = None,
                      half_size_m: float = 0.5) -> WorkspaceDrawing:
    """What to draw of ``workspace``: the floor as a square of half side ``half_size_m`` (e.g. 1.1 × the arm's
    reach) about the point under the base origin, and the boxes; placed in the world by ``T_world_base`` (the
    config's ``base:``, ``arm.spec.T_world_base``; default identity; ignored for a ``frame: world`` block)."""
    world = workspace is not None and workspace.frame is WorkspaceFrame.WORLD
    T = np.eye(4) if T_world_base is None or world else np.asarray(T_world_base, dtype=float)
    if workspace is None:
        return WorkspaceDrawing(None, ())
    floor = None
    if workspace.floor_z_m is not None:
        h = float(half_size_m)
        z = workspace.floor_z_m
        floor = _to_world(T, np.array([[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]]))
    return WorkspaceDrawing(floor, tuple(_box(b, T) for b in workspace.keep_out))
