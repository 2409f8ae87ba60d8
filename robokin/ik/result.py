"""Value objects of IK: what to solve for, how hard to try, and what came out (one target or a batch)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from robokin.errors import TargetError
from robokin.ik import compiled


class Solver(str, Enum):
    """Numerical method: damped least squares with error-scaled damping (Sugihara's Levenberg–Marquardt),
    or the lecture's Newton step with the Moore–Penrose pseudo-inverse (minimal-norm step)."""

    LM = "lm"
    NEWTON = "newton"


@dataclass(frozen=True)
class IKOptions:
    """How hard a solve tries. Tolerances in m and rad; every bound is checked in the constructor.

    ``max_iterations`` bounds one search (from one seed); ``max_searches`` bounds the restarts (the first
    search starts at ``q0``, the others at random joint vectors from a generator seeded with ``seed``, so
    the same call gives the same answer); ``timeout_s`` bounds the wall time of one solve.
    ``closed_form=False`` skips the closed forms: a numerical search from ``q0`` stays on ``q0``'s branch,
    which IK along a path needs; ``solver=NEWTON`` skips them in :meth:`Arm.ik` too (it asks for that
    method). The LM damping is ``λ = error_damping · ½‖e‖² + damping`` (Sugihara: ``error_damping = 1`` and
    a small constant ``damping`` = w̄_N). ``threads``: worker threads of an
    ``ik_batch`` on the compiled kernel (0: one per core).
    """

    tol_m: float = 1e-6
    tol_rad: float = 1e-6
    max_iterations: int = 60
    max_searches: int = 100
    timeout_s: float = 1.0
    damping: float = 1e-9
    error_damping: float = 0.1
    patience: int = 4
    progress: float = 0.7
    solver: Solver = Solver.LM
    seed: int = 0
    closed_form: bool = True
    threads: int = 0

    def __post_init__(self) -> None:
        if not 0 < self.progress <= 1:
            raise ValueError(f"IKOptions.progress must be in (0, 1], got {self.progress!r}")
        for name in ("tol_m", "tol_rad", "timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"IKOptions.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("damping", "error_damping"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"IKOptions.{name} must be >= 0, got {getattr(self, name)!r}")
        if int(self.threads) < 0:
            raise ValueError(f"IKOptions.threads must be >= 0, got {self.threads!r}")
        for name in ("max_iterations", "max_searches", "patience"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"IKOptions.{name} must be >= 1, got {getattr(self, name)!r}")
        if not isinstance(self.solver, Solver):
            try:
                object.__setattr__(self, "solver", Solver(self.solver))
            except ValueError:
                raise ValueError(f"IKOptions.solver must be one of: {', '.join(s.value for s in Solver)}; "
                                 f"got {self.solver!r}") from None


@dataclass(frozen=True)
class Target:
    """Where the tool should be: a point (position-only) or a full pose. World frame, metres."""

    position_m: np.ndarray
    rotation: np.ndarray | None = None

    @property
    def position_only(self) -> bool:
        return self.rotation is None

    @staticmethod
    def from_array(target: np.ndarray) -> Target:
        """A (3,) point or a (4, 4) homogeneous pose → :class:`Target`; anything else is a TargetError."""
        if type(target) is np.ndarray and target.shape == (4, 4) and target.dtype == np.float64:
            kernel = compiled.loaded()
            if kernel is not None and kernel.pose_is_valid(target):  # the same test, compiled
                return Target(target[:3, 3].copy(), target[:3, :3].copy())
        arr = np.asarray(target, dtype=float)
        if arr.shape == (3,):
            if not math.isfinite(arr[0] + arr[1] + arr[2]):
                raise TargetError(f"target position must be finite, got {arr.tolist()}")
            return Target(arr.copy())
        if arr.shape == (4, 4):
            rows = arr.tolist()
            if not all(math.isfinite(v) for row in rows for v in row):
                raise TargetError("target pose must be finite")
            (a, b, c), (d, e, f), (g, h, i) = (r[:3] for r in rows[:3])
            det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
            gram_err = max(abs(a * a + b * b + c * c - 1), abs(d * d + e * e + f * f - 1),
                           abs(g * g + h * h + i * i - 1), abs(a * d + b * e + c * f), abs(a * g + b * h + c * i),
                           abs(d * g + e * h + f * i))
            if gram_err > 1e-6 or det < 0:
                raise TargetError("target pose's rotation part is not a rotation matrix")
            return Target(arr[:3, 3].copy(), arr[:3, :3].copy())
        raise TargetError(f"target must be a point (3,) or a pose (4, 4), got shape {arr.shape}")


@dataclass(frozen=True)
class IKResult:
    """The outcome of one solve. ``q`` in rad / m (the best found, even when ``success`` is False).

    ``position_error`` is in m; ``orientation_error`` in rad (``None`` for a position-only target);
    ``iterations`` counts every iteration of every search; ``solutions`` holds every distinct solution
    found, nearest to ``q0`` first; ``reason`` says in words why it stopped.
    """

    q: np.ndarray
    success: bool
    position_error: float
    orientation_error: float | None
    iterations: int
    reason: str
    searches: int = 0
    method: str = "lm"
    solutions: tuple[np.ndarray, ...] = field(default_factory=tuple)


@dataclass(frozen=True)
class BatchIKResult:
    """Per-target arrays from :meth:`robokin.Arm.ik_batch`: ``q`` (N, n) in rad / m, ``success`` (N,),
    ``position_error`` (N,) m, ``orientation_error`` (N,) rad or None for points, ``iterations`` (N,),
    ``searches`` (N,)."""

    q: np.ndarray
    success: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray | None
    iterations: np.ndarray
    searches: np.ndarray
