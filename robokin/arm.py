"""The arm model: a validated DH table with FK, link frames, Jacobians and joint limits; IK is asked of it
(:meth:`Arm.ik`, :meth:`Arm.ik_batch`) and solved in :mod:`robokin.ik.dispatch` / :mod:`robokin.ik.dispatch_batch`.
SI units (m, rad).

    >>> import robokin
    >>> arm = robokin.load_arm("configs/openmanipulator_x.yaml")
    >>> T_world_tool = arm.fk([0, 0, 0, 0])
    >>> result = arm.ik([0.2, 0.0, 0.1])          # a point: position-only
    >>> result.success, result.q
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robokin.chain import Chain
from robokin.config import load_arm_spec
from robokin.errors import JointValueError
from robokin.ik import compiled, dispatch, dispatch_batch
from robokin.ik.analytic import Planar2R, SphericalWrist, WaistPlanar
from robokin.ik.result import BatchIKResult, IKOptions, IKResult
from robokin.spec import ArmSpec

if TYPE_CHECKING:
    from robokin.ik.parallel import ParallelAxes, WaistTwoLink

__all__ = ["Arm", "BatchIKResult", "load_arm"]  # BatchIKResult lives in robokin.ik.result; kept importable here

_F64 = np.dtype(np.float64)
_SHAPE_T = (4, 4)


class Arm:
    """A serial arm built from an :class:`~robokin.spec.ArmSpec`; every method works in SI units."""

    def __init__(self, spec: ArmSpec) -> None:
        self.spec = spec
        self.chain = Chain(spec)
        self.planar2r = Planar2R.detect(self.chain)
        self.waist_planar = WaistPlanar.detect(self.chain)
        self.spherical_wrist = SphericalWrist.detect(self.chain)
        self._reach_centre, self._reach = self.chain.reach_bound()
        self._shape_q = (self.dof,)  # what fk / jacobian / frames test before calling the compiled kernel
        self._packed_flat = self.chain.packed_flat
        # what IK reads on every solve, ready-made (robokin.ik.dispatch, robokin.ik.fast): limits as floats, the
        # seed, the reach centre, the kernel's parameters and packed closed forms once computed
        self._rev = self.chain.revolute.tolist()
        self._lo = self.chain.lower.tolist()
        self._hi = self.chain.upper.tolist()
        self._seed = (self.chain.lower + self.chain.upper) / 2
        self._centre_list = self._reach_centre.tolist()
        self._kparams_for: IKOptions | None = None
        self._kparams: tuple = ()
        self._wp_packed: np.ndarray | None = None
        self._packed_forms: dict[str, tuple] = {}

    @cached_property
    def parallel_axes(self) -> ParallelAxes | None:
        """The :class:`~robokin.ik.parallel.ParallelAxes` closed form when every axis is parallel (found at
        first use: importing it costs ``import robokin`` a millisecond)."""
        from robokin.ik.parallel import ParallelAxes

        return ParallelAxes.detect(self.chain) if self.planar2r is None else None

    @cached_property
    def waist_two_link(self) -> WaistTwoLink | None:
        """The :class:`~robokin.ik.parallel.WaistTwoLink` closed form for the first three joints (at first use)."""
        from robokin.ik.parallel import WaistTwoLink

        if self.waist_planar is not None or self.parallel_axes is not None:
            return None
        return WaistTwoLink.detect(self.chain)

    @cached_property
    def _wrist_centre0(self) -> np.ndarray | None:
        return dispatch.two_link().wrist_centre_at_zero(self.chain, self.spherical_wrist)

    # ------------------------------------------------------------------ description
    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def dof(self) -> int:
        return self.spec.dof

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.spec.joints]

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits (rad / m)."""
        return self.chain.lower.copy()

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits (rad / m)."""
        return self.chain.upper.copy()

    @property
    def reach_m(self) -> float:
        """Radius (m) of a ball about the first joint's origin that holds every reachable tool position."""
        return self._reach

    @property
    def reach_centre_m(self) -> np.ndarray:
        """Centre of the reach ball (world frame, m): the first joint's origin."""
        return self._reach_centre.copy()

    def __repr__(self) -> str:
        return f"Arm({self.name!r}, dof={self.dof}, convention={self.spec.convention.value})"

    # ------------------------------------------------------------------ joint values
    def check_q(self, q: np.ndarray | list[float], *, within_limits: bool = False, what: str = "q"
                ) -> np.ndarray:
        """``q`` as a float array of shape (n,) or (B, n); raises :class:`JointValueError` otherwise."""
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise JointValueError(f"{what} must be numbers, got {q!r}") from None
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.dof:
            raise JointValueError(f"{what} needs {self.dof} joint values ({', '.join(self.joint_names)}), "
                                  f"got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise JointValueError(f"{what} must be finite, got {arr.tolist()}")
        if within_limits:
            bad = (arr < self.chain.lower - 1e-12) | (arr > self.chain.upper + 1e-12)
            if np.any(bad):
                i = int(np.flatnonzero(bad.reshape(-1, self.dof).any(axis=0))[0])
                raise JointValueError(f"{what}: joint {self.joint_names[i]!r} outside its limits "
                                      f"[{self.chain.lower[i]:.6g}, {self.chain.upper[i]:.6g}]")
        return arr

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray | bool:
        """True where ``q`` (n,) or (B, n) lies inside the joint limits."""
        arr = np.asarray(q, dtype=float)
        ok = np.all((arr >= self.chain.lower - tol) & (arr <= self.chain.upper + tol), axis=-1)
        return bool(ok) if arr.ndim == 1 else ok

    def home_q(self) -> np.ndarray:
        """Zero joint values, clamped into the limits."""
        return np.clip(np.zeros(self.dof), self.chain.lower, self.chain.upper)

    @property
    def ik_seed(self) -> np.ndarray:
        """Where IK starts when no ``q0`` is given: the middle of every joint's range.

        Zero joints are often a singular, stretched-out pose (the Panda's is) from which numerical IK
        needs more restarts; mid-range measured best on the benchmark arms (BENCHMARKS.md).
        """
        return self._seed.copy()

    # ------------------------------------------------------------------ kinematics
    def fk(self, q: np.ndarray | list[float]) -> np.ndarray:
        """World pose of the tool, 4×4 (m): ``T_world_base · links(q) · T_flange_tool``.

        ``q`` of shape (n,) gives (4, 4); (B, n) gives (B, 4, 4).
        """
        kernel = compiled.loaded()  # FK never loads the kernel (a one-shot `robokin fk` must not pay for it)
        if kernel is not None:
            if type(q) is np.ndarray and q.dtype == _F64 and q.shape == self._shape_q:
                T = np.empty(_SHAPE_T)  # the common case, inline: ~0.2 µs of wrapper less than fast.fk
                if kernel.fk_into(self._packed_flat, q, T):
                    return T
            T = dispatch.fast().fk(self, kernel, q)
            if T is not None:
                return T
        arr = self.check_q(q)
        T, _, _, _ = self.chain.batch_state(np.atleast_2d(arr))
        return T[0] if arr.ndim == 1 else T

    def _one_q(self, q: np.ndarray | list[float]) -> np.ndarray | None:
        """``q`` as a float array of shape (n,) for the compiled kernel (which checks it is finite); None for
        anything else, which the checked path takes (and raises for)."""
        if type(q) is not np.ndarray or q.dtype != _F64:
            try:
                q = np.asarray(q, dtype=float)
            except (TypeError, ValueError):
                return None
        return q if q.shape == self._shape_q else None

    def frames(self, q: np.ndarray | list[float]) -> np.ndarray:
        """Every frame of the chain in the world: base, the n DH link frames, tool → (n+2, 4, 4).

        ``frames[i]`` for 1 ≤ i ≤ n is DH frame i (after link i); for (B, n) input the result is
        (B, n+2, 4, 4).
        """
        kernel = compiled.loaded()  # as fk: never loads the kernel
        if kernel is not None and (q1 := self._one_q(q)) is not None:
            F = np.empty((self.dof + 2, 4, 4))
            if kernel.frames_into(self._packed_flat, q1, F):
                return F
        arr = self.check_q(q)
        _, _, _, F = self.chain.batch_state(np.atleast_2d(arr), want_frames=True)
        assert F is not None
        return F[0] if arr.ndim == 1 else F

    def frame_names(self) -> list[str]:
        """Names of :meth:`frames`' entries: ``base``, each joint's name, ``tool``."""
        return ["base", *self.joint_names, "tool"]

    def jacobian(self, q: np.ndarray | list[float]) -> np.ndarray:
        """Geometric Jacobian of the tool point in the world frame: (6, n), linear velocity rows first.

        Column i is ``[z_i × (p_tool − o_i); z_i]`` for a revolute joint and ``[z_i; 0]`` for a prismatic
        one (z_i, o_i: joint i's axis and origin). (B, n) input gives (B, 6, n).
        """
        kernel = compiled.loaded()  # as fk: never loads the kernel
        if kernel is not None and (q1 := self._one_q(q)) is not None:
            J = np.empty((6, self.dof))
            if kernel.geometric_jacobian_into(self._packed_flat, q1, J):
                return J
        arr = self.check_q(q)
        T, axes, origins, _ = self.chain.batch_state(np.atleast_2d(arr))
        J = self.chain.batch_jacobian(T, axes, origins)
        return J[0] if arr.ndim == 1 else J

    # ------------------------------------------------------------------ inverse kinematics
    def ik(self, target: np.ndarray | list, q0: np.ndarray | list[float] | None = None, *,
           options: IKOptions | None = None, all_solutions: bool = False, **overrides: object) -> IKResult:
        """Joint values that put the tool at ``target``: a point (3,) (position-only) or a 4×4 pose.

        The search starts at ``q0`` (default: :attr:`ik_seed`; must be inside the limits) and the result
        is the solution nearest it. ``options`` / keyword ``overrides`` set :class:`IKOptions` fields
        (e.g. ``tol_m=1e-5``, ``solver="newton"``). With ``all_solutions`` the search runs its whole
        budget and ``result.solutions`` lists every distinct solution found. Never raises for a target
        it cannot reach: ``success`` is False and ``reason`` says why.
        """
        return dispatch.solve(self, target, q0, dispatch.options(options, overrides), all_solutions)

    def ik_batch(self, targets: np.ndarray, q0: np.ndarray | list[float] | None = None, *,
                 options: IKOptions | None = None, **overrides: object) -> BatchIKResult:
        """Solve many targets together: points (N, 3) or poses (N, 4, 4), vectorised over N.

        ``q0`` is one seed for all (n,), one per target (N, n), or None (:attr:`ik_seed`). Unreachable
        targets (by the reach bound) fail at once; the rest iterate as one batch with in-place restarts.
        """
        return dispatch_batch.solve_many(self, targets, q0, dispatch.options(options, overrides))

    def closed_form_name(self) -> str | None:
        """Which closed form this arm's geometry admits (None: numerical IK only)."""
        if self.planar2r is not None:
            return "planar two-link (points)"
        if self.spherical_wrist is not None and self.waist_two_link is not None:
            return ("spherical wrist on a waist + two-link arm (poses: the wrist centre, then the wrist, in closed "
                    "form; points with joints 4… held)")
        if self.spherical_wrist is not None:
            return "spherical wrist (poses: wrist centre by LM on three joints, then the wrist in closed form)"
        if self.waist_planar is not None:
            return "waist + planar three-link (poses; points with the free pitch nearest the seed's)"
        if self.parallel_axes is not None:
            pa = self.parallel_axes
            what = "points and poses" if pa.handles_pose() else "points"
            return f"parallel axes, {pa.m} links in the plane ({what}; joints that move nothing held)"
        if self.waist_two_link is not None:
            return "waist + two-link (points, with joints 4… held)"
        return None


def load_arm(path: str | Path) -> Arm:
    """Load and validate an arm config (YAML) into an :class:`Arm`. Raises :class:`ConfigError`."""
    return Arm(load_arm_spec(path))
