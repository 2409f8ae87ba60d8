"""The arm against its :class:`~robokin.model.workspace.Workspace`: poses, whole paths, clearance, and which IK
solution to prefer. SI (m, rad) in, messages in the config's units out.

**Links.** The arm is the straight segments between consecutive origins of :meth:`robokin.Arm.frames` (base, the DH
frames, tool): link k joins frames k−1 and k (k = 1…n), and the tool segment joins the flange frame to the tool
point. They are tested exactly, in the workspace's frame (base, or world): a segment is below the floor when its
lower end is (:data:`~robokin.model.workspace.TOUCH_TOL_M` below ``floor_z`` or more), and in a box when the slab
method finds a part of it inside the box shrunk by the same tolerance. The base origin stands on the floor
(``floor_z <= 0`` is a rule of the config), so link 1 touching ``floor_z = 0`` at the base is clear.

**Paths.** :func:`check_path` follows a joint path piecewise linearly between its samples and checks it at so
many intermediate configurations that no point of any link moves more than ``max_step_m`` between two checks:
along a linear joint step Δq, a point moves at most Σ cᵢ·|Δqᵢ|, with cᵢ = 1 for a prismatic joint and, for a
revolute one, the sum of the translation lengths (|a| + |d|, the longest |d| a prismatic joint reaches, the tool
offset) from joint i outwards, a bound on any link point's distance from its axis. So any excursion deeper than
``max_step_m / 2`` into the floor or a box is found.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np

from robokin.errors import RobokinError
from robokin.model.workspace import TOUCH_TOL_M, Box, LengthUnitLike, Workspace, WorkspaceFrame, fmt_length, fmt_point
from robokin.workspace.geometry import segment_box_distance, segment_box_overlap

if TYPE_CHECKING:
    from robokin.arm import Arm

DEFAULT_STEP_M = 1e-3
"""The most any link point moves between two checked configurations of a path (m)."""
CHUNK = 2048
"""Configurations whose frames are computed together (bounds the memory of a long path)."""


class Obstacle(str, Enum):
    """What a link ran into."""

    FLOOR = "floor"
    BOX = "box"


@dataclass(frozen=True)
class Violation:
    """The first place a path (or a pose) leaves the workspace.

    ``link`` names the segment (``link 3 (elbow → wrist)``, ``tool (flange → tool point)``), ``link_index`` is its
    0-based index (link k is k−1, the tool segment n). ``point_m`` (the workspace's frame, m) is the deepest point
    of that link in the obstacle while it stays in, ``depth_m`` (> 0) how deep. ``q`` (rad / m) is the configuration
    where it first enters; ``fraction`` (0…1, of the time when the path has times, else of the samples), ``sample``
    (the path sample at or before it) and ``t_s`` (None without times) say where; ``fraction`` and ``sample`` are
    None for a single pose."""

    link: str
    link_index: int
    obstacle: Obstacle
    box: Box | None
    floor_z_m: float | None
    point_m: tuple[float, float, float]
    depth_m: float
    q: tuple[float, ...]
    fraction: float | None = None
    sample: int | None = None
    t_s: float | None = None

    def where(self) -> str:
        """``at 43 % of the move (t = 1.30 s)``, ``at the start of the move``, or "" for a single pose."""
        if self.fraction is None:
            return ""
        if self.fraction == 0.0:
            return "at the start of the move"
        pct = self.fraction * 100
        text = f"at {pct:.0f} % of the move" if pct >= 1 else f"at {pct:.1f} % of the move"
        return text + (f" (t = {self.t_s:.2f} s)" if self.t_s is not None else "")

    def message(self, unit: LengthUnitLike) -> str:
        """The one line a user reads, in ``unit`` (the config's length unit), e.g. ``link 3 (elbow → wrist)
        would reach z = -12.0 mm, below the floor (z = 0 mm), at 43 % of the move``."""
        where = self.where()
        tail = f", {where}" if where else ""
        if self.obstacle is Obstacle.FLOOR:
            floor = Workspace(floor_z_m=self.floor_z_m).describe_floor(unit)
            return f"{self.link} would reach z = {fmt_length(self.point_m[2], unit)}, below the {floor}{tail}"
        assert self.box is not None
        return f"{self.link} would enter {self.box.describe(unit)} at {fmt_point(self.point_m, unit)}{tail}"


class WorkspaceError(RobokinError):
    """A motion or target that would take the arm out of its workspace; ``violation`` says where (None for a
    target point that is itself in an obstacle, :func:`robokin.workspace.clear.blocked_target`)."""

    def __init__(self, message: str, violation: Violation | None = None) -> None:
        super().__init__(message)
        self.violation = violation


def link_names(arm: Arm) -> list[str]:
    """Names of the n+1 segments, as messages show them: ``link k (from → to)`` by the joint axes the frame
    origins sit on (standard DH: frame k on joint k+1's, frame n the flange; modified: frame k on joint k's),
    then ``tool (… → tool point)``."""
    names = arm.joint_names
    ends = ["base", *names] if arm.spec.convention.value == "modified" else ["base", *names[1:], "flange"]
    out = [f"link {k} ({ends[k - 1]} → {ends[k]})" for k in range(1, arm.dof + 1)]
    return [*out, f"tool ({ends[-1]} → tool point)"]


def in_workspace_frame(arm: Arm, p_world_m: np.ndarray, workspace: Workspace | None) -> np.ndarray:
    """Points (…, 3) of the world frame (m) in the workspace's frame: the base frame, or the world itself for a
    ``frame: world`` block."""
    p = np.asarray(p_world_m, dtype=float)
    if workspace is not None and workspace.frame is WorkspaceFrame.WORLD:
        return p
    T = np.asarray(arm.spec.T_world_base, dtype=float)
    return (p - T[:3, 3]) @ T[:3, :3]


def points_ws_m(arm: Arm, q: np.ndarray, workspace: Workspace | None) -> np.ndarray:
    """Frame origins (…, n+2, 3) in the workspace's frame (m) for ``q`` (n,) or (B, n)."""
    return in_workspace_frame(arm, arm.frames(q)[..., :3, 3], workspace)


def speed_bounds(arm: Arm, q_path: np.ndarray | None = None) -> np.ndarray:
    """cᵢ (n,): the most any link point moves per unit of joint i (m/rad or m/m), for every configuration inside
    the limits (and inside ``q_path``'s range, which may lie outside them)."""
    joints = arm.spec.joints
    ext = np.empty(len(joints))
    for i, j in enumerate(joints):
        if j.is_revolute:
            d = abs(j.d_m)
        else:
            vals = [j.limits[0], j.limits[1]]
            if q_path is not None:
                vals += [float(np.min(q_path[..., i])), float(np.max(q_path[..., i]))]
            d = max(abs(j.d_m + v) for v in vals)
        ext[i] = abs(j.a_m) + d
    tool = float(np.linalg.norm(np.asarray(arm.spec.T_flange_tool, dtype=float)[:3, 3]))
    reach = np.cumsum(ext[::-1])[::-1] + tool
    revolute = np.array([j.is_revolute for j in joints])
    return np.where(revolute, reach, 1.0)


def _steps(arm: Arm, Q: np.ndarray, max_step_m: float) -> np.ndarray:
    """Checks per path segment (N-1,) so that no link point moves more than ``max_step_m`` between two."""
    moved = np.abs(np.diff(Q, axis=0)) @ speed_bounds(arm, Q)
    return np.maximum(1, np.ceil(moved / max_step_m)).astype(np.int64)


def _dense(Q: np.ndarray, steps: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(configurations (M, n), their fractional sample index (M,)) in chunks, along the path's linear pieces;
    the last sample ends the last chunk."""
    N = len(Q)
    seg = np.repeat(np.arange(N - 1), steps)
    start = np.repeat(np.cumsum(steps) - steps, steps)
    s = np.concatenate([seg + (np.arange(len(seg)) - start) / steps[seg], [N - 1.0]])
    for k in range(0, len(s), CHUNK):
        sk = s[k:k + CHUNK]
        i = np.minimum(sk.astype(np.int64), N - 2)
        u = (sk - i)[:, None]
        yield Q[i] * (1.0 - u) + Q[i + 1] * u, sk


def _hits(P: np.ndarray, ws: Workspace) -> np.ndarray:
    """(B, n+1, K) True where segment l of configuration b enters obstacle k (the floor first, then the boxes)."""
    A, Bp = P[:, :-1], P[:, 1:]
    out = []
    if ws.floor_z_m is not None:
        out.append(np.minimum(A[..., 2], Bp[..., 2]) < ws.floor_z_m - TOUCH_TOL_M)
    for box in ws.keep_out:
        lo = np.asarray(box.min_m) + TOUCH_TOL_M
        hi = np.asarray(box.max_m) - TOUCH_TOL_M
        out.append(segment_box_overlap(A, Bp, lo, hi)[0])
    return np.stack(out, axis=-1)


def blocked(arm: Arm, Q: np.ndarray, workspace: Workspace | None) -> np.ndarray:
    """(B,) True where configuration ``Q[b]`` (B, n) has a link in an obstacle: :func:`check_pose` of a batch."""
    Q = arm.check_q(Q).reshape(-1, arm.dof)
    if workspace is None or workspace.empty:
        return np.zeros(len(Q), dtype=bool)
    return _hits(points_ws_m(arm, Q, workspace), workspace).any(axis=(1, 2))


def _obstacle(ws: Workspace, k: int) -> tuple[Obstacle, Box | None]:
    if ws.floor_z_m is not None:
        if k == 0:
            return Obstacle.FLOOR, None
        k -= 1
    return Obstacle.BOX, ws.keep_out[k]


def _depth(P: np.ndarray, link: int, obstacle: Obstacle, box: Box | None, ws: Workspace
           ) -> tuple[np.ndarray, np.ndarray]:
    """How deep (B,) segment ``link`` reaches into the obstacle in each configuration, and its deepest point (B, 3)."""
    a, b = P[:, link], P[:, link + 1]
    if obstacle is Obstacle.FLOOR:
        assert ws.floor_z_m is not None
        lower = np.where((a[:, 2] <= b[:, 2])[:, None], a, b)
        return ws.floor_z_m - lower[:, 2], lower
    assert box is not None
    sd, t = segment_box_distance(a, b, np.asarray(box.min_m), np.asarray(box.max_m))
    return -sd, a + t[:, None] * (b - a)


@dataclass
class _Entry:
    """The first obstacle a path enters, followed while that link stays in it."""

    link: int
    kind: Obstacle
    box: Box | None
    q: np.ndarray
    s: float
    point: np.ndarray
    depth: float

    def follow(self, P: np.ndarray, ws: Workspace) -> bool:
        """Take the deepest point of the run of configurations ``P`` (from the entry on) where the link stays in;
        True when it stays in to the end of ``P`` (the run may go on in the next chunk)."""
        depth, deepest = _depth(P, self.link, self.kind, self.box, ws)
        inside = depth > TOUCH_TOL_M
        run = len(depth) if inside.all() else max(1, int(np.argmin(inside)))
        j = int(np.argmax(depth[:run]))
        if depth[j] > self.depth:
            self.point, self.depth = deepest[j].copy(), float(depth[j])
        return run == len(depth)


def _deepest(ws: Workspace, P: np.ndarray, hit: np.ndarray, q: np.ndarray, s: float) -> _Entry:
    """Of the (link, obstacle) pairs ``hit`` (n+1, K) in one configuration (frame origins ``P`` (n+2, 3)), the one
    reaching deepest in (the first in chain order, floor before boxes, among equals)."""
    best = None
    for link, k in zip(*np.nonzero(hit)):
        kind, box = _obstacle(ws, int(k))
        depth, point = _depth(P[None], int(link), kind, box, ws)
        if best is None or float(depth[0]) > best.depth:
            best = _Entry(int(link), kind, box, q.copy(), s, point[0].copy(), float(depth[0]))
    assert best is not None
    return best


class _Grace:
    """Where a path starts inside obstacles (``allow_start_inside``): each (link, obstacle) pair in at the start
    may stay in, no deeper than there, until it first comes out; from then on, or deeper, it counts."""

    def __init__(self, ws: Workspace, P0: np.ndarray, hit0: np.ndarray) -> None:
        self.ws = ws
        self.pairs: list[tuple[int, int, float]] = []
        for link, k in zip(*np.nonzero(hit0)):
            kind, box = _obstacle(ws, int(k))
            self.pairs.append((int(link), int(k), float(_depth(P0[None], int(link), kind, box, ws)[0][0])))

    def mask(self, P: np.ndarray, hit: np.ndarray) -> None:
        """Clear ``hit`` (B, n+1, K) where a pair is still within its grace along configurations ``P``."""
        active = []
        for link, k, depth0 in self.pairs:
            kind, box = _obstacle(self.ws, k)
            out = ~hit[:, link, k] | (_depth(P, link, kind, box, self.ws)[0] > depth0 + TOUCH_TOL_M)
            end = int(np.argmax(out)) if out.any() else len(out)
            hit[:end, link, k] = False
            if end == len(out):
                active.append((link, k, depth0))
        self.pairs = active


def _entering(arm: Arm, chunks: Iterator[tuple[np.ndarray, np.ndarray]], ws: Workspace, allow_start_inside: bool
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int] | None:
    """The chunk where the path first enters an obstacle, as (frame origins P, hits (B, n+1, K), configurations,
    their fractional sample indices, the index b of the first entering configuration in it), or None; ``chunks``
    is consumed up to that chunk."""
    grace = None
    for Qc, sc in chunks:
        P = points_ws_m(arm, Qc, ws)
        hit = _hits(P, ws)
        if allow_start_inside:
            grace = grace or _Grace(ws, P[0], hit[0])
            grace.mask(P, hit)
        if hit.any():
            return P, hit, Qc, sc, int(np.argmax(hit.any(axis=(1, 2))))
    return None


def _first(arm: Arm, chunks: Iterator[tuple[np.ndarray, np.ndarray]], ws: Workspace,
           allow_start_inside: bool = False) -> _Entry | None:
    """The first configuration that enters an obstacle, in path order, and there the link reaching deepest in
    (:func:`_deepest`), with the deepest point of that link in that obstacle until it leaves."""
    found = _entering(arm, chunks, ws, allow_start_inside)
    if found is None:
        return None
    P, hit, Qc, sc, b = found
    entry = _deepest(ws, P[b], hit[b], Qc[b], float(sc[b]))
    if entry.follow(P[b:], ws):
        for Qc, _ in chunks:
            if not entry.follow(points_ws_m(arm, Qc, ws), ws):
                break
    return entry


def _violation(arm: Arm, entry: _Entry, ws: Workspace, fraction: float | None = None, sample: int | None = None,
               t_s: float | None = None) -> Violation:
    return Violation(link=link_names(arm)[entry.link], link_index=entry.link, obstacle=entry.kind, box=entry.box,
                     floor_z_m=ws.floor_z_m if entry.kind is Obstacle.FLOOR else None,
                     point_m=(float(entry.point[0]), float(entry.point[1]), float(entry.point[2])),
                     depth_m=entry.depth, q=tuple(float(v) for v in entry.q), fraction=fraction, sample=sample,
                     t_s=t_s)


def check_pose(arm: Arm, q: np.ndarray | list[float], workspace: Workspace | None) -> Violation | None:
    """The first link in an obstacle at joint values ``q`` (n,), or None when the pose is clear."""
    if workspace is None or workspace.empty:
        return None
    q1 = arm.check_q(q).reshape(1, -1)
    entry = _first(arm, iter([(q1, np.zeros(1))]), workspace)
    return None if entry is None else _violation(arm, entry, workspace)


def _path_chunks(arm: Arm, q_path_rad: np.ndarray, workspace: Workspace | None, max_step_m: float
                 ) -> tuple[np.ndarray, Iterator[tuple[np.ndarray, np.ndarray]], Workspace] | None:
    """The path (N, n), its configurations to check, in chunks (see :func:`check_path`), and the workspace;
    None when the workspace forbids nothing (nothing to check)."""
    if workspace is None or workspace.empty:
        return None
    Q = arm.check_q(q_path_rad).reshape(-1, arm.dof)
    if not max_step_m > 0:
        raise ValueError(f"max_step_m must be > 0, got {max_step_m!r}")
    return Q, _dense(Q, _steps(arm, Q, max_step_m)) if len(Q) > 1 else iter([(Q, np.zeros(1))]), workspace


@dataclass(frozen=True)
class Contact:
    """A link entering an obstacle, without where and how deep (:func:`first_contact`): ``link`` and
    ``link_index`` as :class:`Violation` has them, ``floor_z_m`` for the floor, ``box`` for a box."""

    link: str
    link_index: int
    obstacle: Obstacle
    box: Box | None
    floor_z_m: float | None

    def message(self, unit: LengthUnitLike) -> str:
        """``link 3 (elbow → wrist) would enter keep-out box 'shelf' (min [...], max [...] mm)`` or ``link 3
        (elbow → wrist) would go below the floor (z = 0 mm)``, in ``unit`` (the config's length unit)."""
        if self.obstacle is Obstacle.FLOOR:
            return f"{self.link} would go below the {Workspace(floor_z_m=self.floor_z_m).describe_floor(unit)}"
        assert self.box is not None
        return f"{self.link} would enter {self.box.describe(unit)}"


def first_contact(arm: Arm, q_path_rad: np.ndarray, workspace: Workspace | None, *,
                  max_step_m: float = DEFAULT_STEP_M, allow_start_inside: bool = False) -> Contact | None:
    """Where the joint path ``q_path_rad`` (N, n), checked as :func:`check_path` checks it, first takes a link
    into an obstacle (the first such link in chain order, the floor before the boxes), or None when it stays
    clear. Cheap: without the violation's point and depth, whose search costs ten times the check (a guard that
    asks every control cycle)."""
    path = _path_chunks(arm, q_path_rad, workspace, max_step_m)
    found = None if path is None else _entering(arm, path[1], path[2], allow_start_inside)
    if path is None or found is None:
        return None
    _, hit, _, _, b = found
    link, k = (int(i[0]) for i in np.nonzero(hit[b]))
    obstacle, box = _obstacle(path[2], k)
    return Contact(link_names(arm)[link], link, obstacle, box,
                   path[2].floor_z_m if obstacle is Obstacle.FLOOR else None)


def check_path(arm: Arm, q_path_rad: np.ndarray, workspace: Workspace | None, *, t_s: np.ndarray | None = None,
               max_step_m: float = DEFAULT_STEP_M, allow_start_inside: bool = False) -> Violation | None:
    """The first place the joint path ``q_path_rad`` (N, n), followed linearly between its samples, takes a link
    into the floor or a keep-out box, or None when it stays clear. ``t_s`` (N,): the samples' times, to say
    where in time; ``max_step_m``: how far any link point may move between two checks (see the module).

    ``allow_start_inside``: a path that starts with a link in an obstacle (the arm is there now) may take it out:
    that link may stay in, never deeper than at the start, until it first leaves that obstacle.
    """
    path = _path_chunks(arm, q_path_rad, workspace, max_step_m)
    entry = None if path is None else _first(arm, path[1], path[2], allow_start_inside)
    if path is None or entry is None:
        return None
    Q, s = path[0], entry.s
    sample = min(int(s), len(Q) - 1)
    fraction = s / (len(Q) - 1) if len(Q) > 1 else 0.0
    time = None
    if t_s is not None:
        t = np.asarray(t_s, dtype=float)
        if t.shape != (len(Q),):
            raise ValueError(f"t_s needs one time per sample ({len(Q)}), got shape {t.shape}")
        i = min(sample, len(t) - 2) if len(t) > 1 else 0
        time = float(t[i] + (s - i) * (t[i + 1] - t[i])) if len(t) > 1 else float(t[0])
        span = float(t[-1] - t[0])
        if span > 0:
            fraction = (time - float(t[0])) / span
    return _violation(arm, entry, path[2], fraction, sample, time)


def require_clear_path(arm: Arm, q_path_rad: np.ndarray, workspace: Workspace | None, *,
                       t_s: np.ndarray | None = None, max_step_m: float = DEFAULT_STEP_M,
                       allow_start_inside: bool = False) -> None:
    """:func:`check_path`, raising :class:`WorkspaceError` with the violation's one line (config units)."""
    v = check_path(arm, q_path_rad, workspace, t_s=t_s, max_step_m=max_step_m,
                   allow_start_inside=allow_start_inside)
    if v is not None:
        raise WorkspaceError(v.message(arm.spec.length_unit), v)
