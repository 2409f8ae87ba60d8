"""Trajectories in joint space (SI: rad, m, s): synchronised minimum-jerk moves and straight Cartesian lines.

A joint-space move uses the quintic (minimum-jerk) blend ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` for every joint over
one duration, so all joints start and arrive together. Its peak velocity is 1.875·Δ/T and its peak
acceleration 10/√3·Δ/T² ≈ 5.774·Δ/T², which gives the shortest duration that respects each joint's limits.
A Cartesian line solves IK along the straight path (each solution seeded with the previous one, on a path grid
that does not depend on the duration) on the same time law, and is stretched until its sampled joint
velocities and accelerations respect the limits; a duration too short is refused naming one that is enough.
Every waypoint is checked against the joint limits before a trajectory is returned.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from robokin.arm import Arm
from robokin.errors import RobokinError

MAX_STEP_RAD = 0.35
"""The largest joint change between two IK solutions along a straight line that is still one continuous motion
(rad or m); a larger step is split along the path (:data:`MIN_STEP_S`), and one that stays larger means IK
switched branch, which no duration can make smooth."""
MAX_DURATION_S = 300.0
"""A straight line that would need longer than this inside the joint limits is refused."""
QUINTIC_PEAK_VEL = 1.875
QUINTIC_PEAK_ACC = 10.0 / math.sqrt(3.0)


class PlanningError(RobokinError):
    """No trajectory within the limits (a waypoint outside them, a duration too short, IK failing on a line)."""


@dataclass(frozen=True)
class Trajectory:
    """Waypoints ``q`` (N, n) at times ``t_s`` (N,), starting at ``t_s[0] = 0``; SI units."""

    t_s: np.ndarray
    q: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def velocities(self) -> np.ndarray:
        """Finite-difference joint velocities between waypoints, (N-1, n)."""
        return np.diff(self.q, axis=0) / np.diff(self.t_s)[:, None]

    def accelerations(self) -> np.ndarray:
        """Finite-difference joint accelerations, (N-2, n)."""
        v = self.velocities()
        dt = 0.5 * (self.t_s[2:] - self.t_s[:-2])
        return np.diff(v, axis=0) / dt[:, None]


def quintic(tau: np.ndarray) -> np.ndarray:
    """The minimum-jerk blend 0 → 1 for τ in [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


def min_duration_s(delta: np.ndarray, v_max: np.ndarray, a_max: np.ndarray) -> float:
    """Shortest quintic duration for joint displacements ``delta`` under per-joint velocity / acceleration
    limits."""
    d = np.abs(np.asarray(delta, dtype=float))
    t_v = QUINTIC_PEAK_VEL * d / v_max
    t_a = np.sqrt(QUINTIC_PEAK_ACC * d / a_max)
    return float(max(np.max(t_v), np.max(t_a), 0.0))


def _times(duration_s: float, rate_hz: float) -> np.ndarray:
    n = max(2, math.ceil(duration_s * rate_hz) + 1)
    return np.linspace(0.0, duration_s, n)


def _check_limits(arm: Arm, q: np.ndarray) -> None:
    bad = ~arm.within_limits(q, tol=1e-9)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        j = int(np.flatnonzero((q[k] < arm.lower - 1e-9) | (q[k] > arm.upper + 1e-9))[0])
        raise PlanningError(f"waypoint {k} puts joint {arm.joint_names[j]!r} at {q[k, j]:.6g}, outside its limits "
                            f"[{arm.lower[j]:.6g}, {arm.upper[j]:.6g}] (SI units)")


def joint_move(arm: Arm, q_start: np.ndarray, q_goal: np.ndarray, v_max: np.ndarray, a_max: np.ndarray,
               rate_hz: float, duration_s: float | None = None) -> Trajectory:
    """A synchronised minimum-jerk move from ``q_start`` to ``q_goal`` sampled at ``rate_hz``.

    ``duration_s`` (if given) must not be shorter than the limits allow; by default the move is as fast as
    the limits allow.
    """
    q_start = np.asarray(q_start, dtype=float)
    q_goal = np.asarray(q_goal, dtype=float)
    delta = q_goal - q_start
    t_min = min_duration_s(delta, v_max, a_max)
    if duration_s is None:
        duration_s = max(t_min, 1.0 / rate_hz)
    elif duration_s < t_min - 1e-9:
        raise PlanningError(f"a {duration_s:.3g} s move would exceed the joint velocity/acceleration limits; "
                            f"it needs at least {t_min:.3g} s")
    t = _times(duration_s, rate_hz)
    q = q_start + quintic(t / duration_s)[:, None] * delta
    _check_limits(arm, q)
    return Trajectory(t, q)


def linear_move(arm: Arm, q_start: np.ndarray, T_goal: np.ndarray | None, p_goal: np.ndarray,
                v_max: np.ndarray, a_max: np.ndarray, rate_hz: float, duration_s: float | None = None,
                speed_m_s: float | None = None) -> Trajectory:
    """A straight line of the tool point from where ``q_start`` puts it to ``p_goal`` (orientation held, or
    blended to ``T_goal``'s by the same law when given): IK along the path, each solution seeded with the one
    before it (:class:`_Line`).

    ``duration_s`` too short for the limits is refused naming the duration that keeps them (the one this
    function finds without ``duration_s``, starting from the given one), not taken for a change of
    configuration: the path is followed continuously however few waypoints the duration leaves."""
    T0 = arm.fk(q_start)
    p0 = T0[:3, 3]
    p1 = np.asarray(p_goal, dtype=float)
    dist = float(np.linalg.norm(p1 - p0))
    slerp = None
    if T_goal is not None:
        from scipy.spatial.transform import Rotation, Slerp

        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T0[:3, :3], T_goal[:3, :3]])))

    def target_at(s: float) -> np.ndarray:
        p = p0 + s * (p1 - p0)
        if slerp is None:
            return p
        target = np.eye(4)
        target[:3, :3] = slerp([s]).as_matrix()[0]
        target[:3, 3] = p
        return target

    line = _Line(arm, np.asarray(q_start, dtype=float), target_at, v_max, a_max, rate_hz)
    if duration_s is None:
        return line.fit(max(dist / speed_m_s if speed_m_s else 0.0, 0.2))
    traj, stretch = line.sample(duration_s)
    if stretch <= 1.0 + 1e-9:
        _check_limits(arm, traj.q)
        return traj
    enough_s = _round_up(line.fit(duration_s * stretch).duration_s)
    factor = enough_s / duration_s
    by = f"{factor:.3g}" if factor < 1000 else f"{factor:.0f}"
    raise PlanningError(f"a {duration_s:.3g} s straight line would exceed the joint limits by {by}×; allow about "
                        f"{enough_s:.3g} s")


def _round_up(x: float) -> float:
    """``x`` rounded up to 3 significant digits (a duration said as enough is not shorter than what was found)."""
    step = 10.0 ** (math.floor(math.log10(x)) - 2)
    return math.ceil(x / step - 1e-9) * step


PATH_STEPS = 50
"""A straight line is first followed in this many equal steps of its path (each split further where a joint
would move more than :data:`MAX_STEP_RAD`), whatever its duration; its timed waypoints are solved from there."""
MIN_STEP_S = 1e-3
"""The finest fraction of a straight line over which a joint step larger than :data:`MAX_STEP_RAD` is split
before it counts as a change of configuration (or IK failing there as leaving the workspace)."""


class _Line:
    """A straight line in joint space: IK along the path fraction ``s`` (0 → 1) once, continuously and
    independently of any duration (:meth:`_walk`), then timed by the quintic law (:meth:`sample`), each timed
    waypoint solved from the path's solution just before it; so a duration only decides the timing, and a change
    of configuration, a singularity or the workspace's edge are found, and said, whatever the duration."""

    def __init__(self, arm: Arm, q_start: np.ndarray, target_at: Callable[[float], np.ndarray],
                 v_max: np.ndarray, a_max: np.ndarray, rate_hz: float) -> None:
        self.arm, self.target_at = arm, target_at
        self.v_max, self.a_max, self.rate_hz = v_max, a_max, rate_hz
        s_path, q_path = [0.0], [q_start]
        for s_b in np.linspace(0.0, 1.0, PATH_STEPS + 1)[1:]:
            self._walk(s_path, q_path, float(s_b))
        self.s_path, self.q_path = np.array(s_path), np.array(q_path)

    def fit(self, T: float) -> Trajectory:
        """The line over ``T`` seconds or longer, stretched until it keeps the velocity and acceleration
        limits, every waypoint checked against the joint limits."""
        for _ in range(12):
            traj, stretch = self.sample(T)
            if stretch <= 1.0 + 1e-9:
                _check_limits(self.arm, traj.q)
                return traj
            T *= stretch * 1.05
            if T > MAX_DURATION_S:
                break
        raise PlanningError("no duration keeps the straight line within the joint limits (a singularity on the "
                            "way?)")

    def sample(self, T: float) -> tuple[Trajectory, float]:
        """The line over ``T`` s at the rate, and by how much its sampled joint velocities and accelerations
        exceed the limits (≤ 1: they keep them)."""
        t = _times(T, self.rate_hz)
        s = quintic(t / T)
        q = np.empty((len(t), self.arm.dof))
        q[0], q[-1] = self.q_path[0], self.q_path[-1]
        for k in range(1, len(t) - 1):
            i = int(np.searchsorted(self.s_path, s[k], side="right")) - 1
            s_path, q_path = [float(self.s_path[i])], [self.q_path[i]]
            self._walk(s_path, q_path, float(s[k]))
            q[k] = q_path[-1]
        traj = Trajectory(t, q)
        v = np.max(np.abs(traj.velocities()), axis=0)
        a = np.max(np.abs(traj.accelerations()), axis=0) if len(t) > 2 else np.zeros(self.arm.dof)
        return traj, max(float(np.max(v / self.v_max)), math.sqrt(float(np.max(a / self.a_max))), 0.0)

    def _walk(self, s_path: list[float], q_path: list[np.ndarray], s_b: float) -> None:
        """Append IK at ``s_b`` continuing from the last of ``s_path``/``q_path``: a step larger than
        :data:`MAX_STEP_RAD` (or IK failing from that seed) is halved, the halves appended, until each piece is
        continuous, down to :data:`MIN_STEP_S` of the path; still too large there is a change of configuration,
        still failing leaves the workspace."""
        arm, s_a, q_a = self.arm, s_path[-1], q_path[-1]
        if s_b <= s_a:
            return
        res = arm.ik(self.target_at(s_b), q0=np.clip(q_a, arm.lower, arm.upper), max_searches=1, closed_form=False)
        jump = np.abs(res.q - q_a)
        if res.success and np.all(jump <= MAX_STEP_RAD):
            s_path.append(s_b)
            q_path.append(res.q)
        elif s_b - s_a > MIN_STEP_S:
            self._walk(s_path, q_path, 0.5 * (s_a + s_b))
            self._walk(s_path, q_path, s_b)
        elif not res.success:
            raise PlanningError(f"the straight line leaves the reachable workspace at {s_b:.0%} of the way "
                                f"({res.reason})")
        else:
            raise PlanningError(f"the straight line needs a change of configuration at {s_b:.0%} of the way "
                                f"(joint {arm.joint_names[int(np.argmax(jump))]!r} would jump); move in joint "
                                "space instead (without --linear)")


def into_limits(arm: Arm, q_start: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, rate_hz: float,
                margin: float = 1e-6) -> Trajectory | None:
    """A move that brings joints which start outside their limits just inside them, at each joint's own
    velocity and acceleration limits (a synchronised minimum-jerk move, every joint monotone from where it
    is), or None when every joint is already inside. The waypoints lie between the start and the limits, so
    they are not checked against the limits as other plans are."""
    q_start = np.asarray(q_start, dtype=float)
    q_in = np.clip(q_start, arm.lower + margin, arm.upper - margin)
    outside = (q_start < arm.lower) | (q_start > arm.upper)
    if not np.any(outside):
        return None
    q_in = np.where(outside, q_in, q_start)
    duration = max(min_duration_s(q_in - q_start, v_max, a_max), 1.0 / rate_hz)
    t = _times(duration, rate_hz)
    return Trajectory(t, q_start + quintic(t / duration)[:, None] * (q_in - q_start))


def concat(first: Trajectory, second: Trajectory) -> Trajectory:
    """``second`` after ``first`` (it must start where ``first`` ends; both start and end at rest)."""
    if not np.allclose(first.q[-1], second.q[0], atol=1e-9):
        raise PlanningError("trajectories to join must meet: the second starts where the first ends")
    t = np.concatenate([first.t_s, first.t_s[-1] + second.t_s[1:]])
    return Trajectory(t, np.concatenate([first.q, second.q[1:]]))
