"""The arm model: a validated DH table with FK, link frames, Jacobians and IK. SI units (m, rad).

    >>> import robokin
    >>> arm = robokin.load_arm("configs/openmanipulator_x.yaml")
    >>> T_world_tool = arm.fk([0, 0, 0, 0])
    >>> result = arm.ik([0.2, 0.0, 0.1])          # a point: position-only
    >>> result.success, result.q
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from robokin.chain import Chain
from robokin.config import load_arm_spec
from robokin.errors import JointValueError, TargetError
from robokin.ik import compiled
from robokin.ik.analytic import ClosedForm, Planar2R, SphericalWrist, WaistPlanar, fit_to_limits_batch
from robokin.ik.batch import solve_batch
from robokin.ik.numeric import WRIST_SEEDS, search, search_compiled, wrist_centre_search
from robokin.ik.result import IKOptions, IKResult, Solver, Target
from robokin.spec import ArmSpec

if TYPE_CHECKING:
    from robokin.ik.parallel import ParallelAxes, WaistTwoLink

_DEFAULT_OPTIONS = IKOptions()
_F64 = np.dtype(np.float64)
_SHAPE_T = (4, 4)


def _fit_to_limits(q: list[float], revolute: list[bool], lower: list[float], upper: list[float],
                   q_near: list[float]) -> list[float] | None:
    """One joint vector equal to ``q`` modulo 2π on revolute joints, inside the limits and nearest
    ``q_near`` (plain floats; :func:`fit_to_limits_batch` does arrays); None if none exists."""
    two_pi = 2 * math.pi
    out = []
    for v, rev, lo, hi, near in zip(q, revolute, lower, upper, q_near):
        if rev:
            k_lo = math.ceil((lo - v) / two_pi - 1e-12)
            k_hi = math.floor((hi - v) / two_pi + 1e-12)
            if k_lo > k_hi:
                return None
            v += min(max(round((near - v) / two_pi), k_lo), k_hi) * two_pi
        elif not lo - 1e-12 <= v <= hi + 1e-12:
            return None
        out.append(min(max(v, lo), hi))
    return out


@dataclass(frozen=True)
class BatchIKResult:
    """Per-target arrays from :meth:`Arm.ik_batch`: ``q`` (N, n) in rad / m, ``success`` (N,),
    ``position_error`` (N,) m, ``orientation_error`` (N,) rad or None for points, ``iterations`` (N,)."""

    q: np.ndarray
    success: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray | None
    iterations: np.ndarray
    searches: np.ndarray


class Arm:
    """A serial arm built from an :class:`~robokin.spec.ArmSpec`; every method works in SI units."""

    def __init__(self, spec: ArmSpec) -> None:
        self.spec = spec
        self.chain = Chain(spec)
        self.planar2r = Planar2R.detect(self.chain)
        self.waist_planar = WaistPlanar.detect(self.chain)
        self.spherical_wrist = SphericalWrist.detect(self.chain)
        self._reach_centre, self._reach = self.chain.reach_bound()
        self._rev = self.chain.revolute.tolist()
        self._lo = self.chain.lower.tolist()
        self._hi = self.chain.upper.tolist()
        self._seed = (self.chain.lower + self.chain.upper) / 2
        self._centre_list = self._reach_centre.tolist()
        self._kparams_for: IKOptions | None = None
        self._kparams: tuple = ()
        self._wp_packed: np.ndarray | None = None
        self._packed_forms: dict[str, tuple] = {}
        self._shape_q = (self.dof,)
        self._packed_flat = self.chain.packed_flat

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
        return _two_link().wrist_centre_at_zero(self.chain, self.spherical_wrist)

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
            T = _fast().fk(self, kernel, q)
            if T is not None:
                return T
        arr = self.check_q(q)
        T, _, _, _ = self.chain.batch_state(np.atleast_2d(arr))
        return T[0] if arr.ndim == 1 else T

    def frames(self, q: np.ndarray | list[float]) -> np.ndarray:
        """Every frame of the chain in the world: base, the n DH link frames, tool → (n+2, 4, 4).

        ``frames[i]`` for 1 ≤ i ≤ n is DH frame i (after link i); for (B, n) input the result is
        (B, n+2, 4, 4).
        """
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
        arr = self.check_q(q)
        T, axes, origins, _ = self.chain.batch_state(np.atleast_2d(arr))
        J = self.chain.batch_jacobian(T, axes, origins)
        return J[0] if arr.ndim == 1 else J

    # ------------------------------------------------------------------ inverse kinematics
    def _options(self, options: IKOptions | None, overrides: dict) -> IKOptions:
        opts = options or _DEFAULT_OPTIONS
        return replace(opts, **overrides) if overrides else opts

    def _unreachable(self, position_m: np.ndarray, tol_m: float) -> str | None:
        dist = math.dist(position_m.tolist(), self._centre_list)
        if dist > self._reach + tol_m:
            return (f"unreachable: the target is {dist:.6g} m from the first joint, beyond the arm's "
                    f"reach of {self._reach:.6g} m")
        return None

    def ik(self, target: np.ndarray | list, q0: np.ndarray | list[float] | None = None, *,
           options: IKOptions | None = None, all_solutions: bool = False, **overrides: object) -> IKResult:
        """Joint values that put the tool at ``target``: a point (3,) (position-only) or a 4×4 pose.

        The search starts at ``q0`` (default: :attr:`ik_seed`; must be inside the limits) and the result
        is the solution nearest it. ``options`` / keyword ``overrides`` set :class:`IKOptions` fields
        (e.g. ``tol_m=1e-5``, ``solver="newton"``). With ``all_solutions`` the search runs its whole
        budget and ``result.solutions`` lists every distinct solution found. Never raises for a target
        it cannot reach: ``success`` is False and ``reason`` says why.
        """
        opts = self._options(options, overrides)
        tgt = Target.from_array(target)
        q_seed = self._seed if q0 is None else self.check_q(q0, within_limits=True, what="q0")
        if q_seed.ndim != 1:
            raise JointValueError(f"q0 must be one joint vector of {self.dof} values")
        why = self._unreachable(tgt.position_m, opts.tol_m)
        if why:
            return IKResult(q=q_seed.copy(), success=False, position_error=float("nan"),
                            orientation_error=None if tgt.position_only else float("nan"),
                            iterations=0, reason=why, searches=0, method="reach bound")
        # the Newton solver is asked for by name (the lecture's method): it runs even where a closed form exists
        use_closed = opts.closed_form and opts.solver is Solver.LM
        closed = self._ik_closed_form(tgt, q_seed, opts, all_solutions) if use_closed else None
        if closed is not None:
            return closed
        kernel = compiled.for_solve() if opts.solver is Solver.LM else None
        if kernel is not None and not all_solutions:
            return _fast().ik(self, kernel, tgt, q_seed, opts)
        if kernel is not None:
            out = search_compiled(kernel, self.chain, tgt, q_seed, opts, want_all=all_solutions)
        else:
            t0 = time.perf_counter()
            out = search(self.chain, tgt, q_seed, opts, want_all=all_solutions)
            compiled.note_python_time(t0)
        sols = self._nearest_first([q for q, _, _ in out.solutions], q_seed)
        if sols:
            q, success, reason = sols[0], True, "converged"
            if len(out.solutions) == 1:  # wrapping by 2π moves no link: the search's own errors stand
                pos, ang = out.solutions[0][1], out.solutions[0][2]
            else:  # the nearest of several need not be the one found first
                pos, ang = self._errors(q, tgt)
        else:  # every search evaluates its seed, so there is always a best attempt
            q, pos, ang = out.best_q, out.best_pos, out.best_angle
            success, reason = False, out.reason
        return IKResult(q=q, success=success, position_error=pos,
                        orientation_error=None if tgt.position_only else ang,
                        iterations=out.iterations, reason=reason, searches=out.searches,
                        method=opts.solver.value, solutions=tuple(sols))

    def _errors(self, q: np.ndarray, tgt: Target) -> tuple[float, float | None]:
        """Position error (m) and, for a pose, rotation angle (rad) of the tool at ``q``."""
        st = self.chain.scalar_state(np.asarray(q, dtype=float).tolist())
        pos = math.dist(st.p, tgt.position_m.tolist())
        if tgt.rotation is None:
            return pos, None
        R = np.array([st.x, st.y, st.z]).T
        c = (float(np.einsum("ij,ij->", tgt.rotation, R)) - 1.0) * 0.5
        return pos, math.acos(min(1.0, max(-1.0, c)))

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

    def _nearest_first(self, qs: list[np.ndarray], q_near: np.ndarray, tol: float = 1e-4
                       ) -> list[np.ndarray]:
        """Wrap each solution (mod 2π) toward ``q_near`` inside the limits, sort by distance to ``q_near``,
        drop duplicates (within ``tol`` on every joint)."""
        if not qs:
            return []
        if len(qs) <= 4:  # the usual case: a numpy pass over a few rows costs more than plain floats
            fitted = [f for f in (_fit_to_limits(q.tolist(), self._rev, self._lo, self._hi, q_near.tolist())
                                  for q in qs) if f is not None]
            cand = np.array(fitted) if fitted else np.zeros((0, self.dof))
        else:
            cand, ok = fit_to_limits_batch(np.array(qs), self.chain.revolute, self.chain.lower,
                                           self.chain.upper, q_near)
            cand = cand[ok]
        if len(cand) <= 1:
            return list(cand)
        order = np.argsort(np.linalg.norm(cand - q_near, axis=1), kind="stable")
        out: list[np.ndarray] = []
        for f in cand[order]:
            if not any(float(np.max(np.abs(f - g))) < tol for g in out):
                out.append(f)
        return out

    def _ik_closed_form(self, tgt: Target, q_seed: np.ndarray, opts: IKOptions, all_solutions: bool = False
                        ) -> IKResult | None:
        """The closed-form answer where one applies; None to go on numerically.

        Every branch is fitted into the limits (mod 2π) and checked by FK before it counts (for a
        waist + planar arm's point, a pick among infinitely many, only until the nearest one passes). A planar
        two-link arm has nothing else to try, so its failure is final; for the waist + planar arm a pose
        with no valid branch falls through to the numerical search.
        """
        cf: ClosedForm
        if self.spherical_wrist is not None and tgt.rotation is not None and not all_solutions:
            return self._ik_spherical_wrist(tgt, q_seed, opts)
        if self.waist_planar is not None and not (all_solutions and tgt.position_only):
            kc = compiled.closed_forms() if compiled.for_solve() is not None else None
            if kc is not None:
                return _fast().waist_planar(self, kc, tgt, q_seed, opts)
        if self.planar2r is not None and tgt.position_only:
            cf, final, pick_one = self.planar2r.solve(tgt.position_m), True, False
        elif self.waist_planar is not None and not tgt.position_only:
            assert tgt.rotation is not None
            cf, final, pick_one = self.waist_planar.solve(tgt.position_m, tgt.rotation), False, False
        elif self.waist_planar is not None and not all_solutions:
            # a point: one joint to spare, so the closed form picks the pitch (--all searches numerically)
            wp = self.waist_planar
            cf, final, pick_one = wp.solve_position(tgt.position_m, float(wp.pitch_of(q_seed))), False, True
        elif (pa := self.parallel_axes) is not None and (pa.handles_pose() if tgt.rotation is not None
                                                          else not all_solutions):
            kc = compiled.closed_forms() if compiled.for_solve() is not None else None
            if kc is not None:
                return _fast().two_link_solve(self, "parallel", tgt, q_seed, opts)
            cands = pa.solve(tgt.position_m, tgt.rotation, q_seed)
            cf, final, pick_one = ClosedForm(tuple(cands)), False, tgt.position_only
        elif self.waist_two_link is not None and tgt.position_only and not all_solutions:
            return _two_link().solve_point(self, tgt, q_seed, opts, _fast if compiled.for_solve() is not None else None)
        else:
            return None
        sols = []
        for q in self._nearest_first(list(cf.solutions), q_seed):  # FK-check nearest first
            pos_q, ang_q = self._errors(q, tgt)
            if pos_q < opts.tol_m and (ang_q is None or ang_q < opts.tol_rad):
                if not sols:
                    pos, ang = pos_q, ang_q
                sols.append(q)
                if pick_one:
                    break
        if sols:
            return IKResult(q=sols[0], success=True, position_error=pos, orientation_error=ang, iterations=0,
                            reason=f"closed form ({self.closed_form_name()})", searches=0, method="analytic",
                            solutions=tuple(sols))
        if not final:
            return None
        reason = cf.reason or "every closed-form branch lies outside the joint limits"
        return IKResult(q=q_seed.copy(), success=False, position_error=float("nan"),
                        orientation_error=None if tgt.position_only else float("nan"), iterations=0,
                        reason=reason, searches=0, method="analytic")

    def _ik_spherical_wrist(self, tgt: Target, q_seed: np.ndarray, opts: IKOptions) -> IKResult | None:
        """A pose by Pieper's split (:class:`SphericalWrist`): from ``q0``, then from the first restarts (up
        to :data:`WRIST_SEEDS` seeds), the wrist centre by LM on three joints and the wrist in closed form;
        the branches that fit the limits and pass FK, nearest ``q0`` first. None: go on numerically."""
        sw = self.spherical_wrist
        assert sw is not None and tgt.rotation is not None
        kc = compiled.closed_forms() if compiled.for_solve() is not None else None
        if self.waist_two_link is not None:
            closed = (_fast().two_link_solve(self, "wrist", tgt, q_seed, opts) if kc is not None
                      else _two_link().solve_wrist(self, tgt, q_seed, opts))
            if closed is not None:
                return closed
        restarts = self.chain.restart_seeds(opts.seed, opts.max_searches - 1)
        n_seeds = min(WRIST_SEEDS, 1 + len(restarts))
        if kc is not None:
            return _fast().spherical_wrist(self, kc, tgt, q_seed, opts, restarts, n_seeds)
        R_t = tgt.rotation
        W_t = tuple((tgt.position_m + R_t @ np.array(sw.w_tool)).tolist())
        iterations = 0
        for k in range(n_seeds):
            seed = q_seed if k == 0 else restarts[k - 1]
            q0 = np.clip(seed, self.chain.lower, self.chain.upper).tolist()
            q, ok, it = wrist_centre_search(self.chain, sw.t_m, W_t, q0, opts)
            iterations += it
            if not ok:
                continue
            cands = [np.array(q[:3] + w) for w in sw.wrist(self.chain, q[:3], R_t)]
            sols, errs = self._passing(cands, tgt, q_seed, opts)
            if sols:
                return IKResult(q=sols[0], success=True, position_error=errs[0][0], orientation_error=errs[0][1],
                                iterations=iterations, reason="closed-form wrist on the solved wrist centre",
                                searches=k + 1, method="spherical wrist", solutions=tuple(sols))
        return None

    def _passing(self, cands: list[np.ndarray], tgt: Target, q_seed: np.ndarray, opts: IKOptions
                 ) -> tuple[list[np.ndarray], list[tuple[float, float]]]:
        """The pose candidates that fit the limits and pass FK, nearest ``q_seed`` first, with their (position m,
        angle rad) errors."""
        sols, errs = [], []
        for cand in self._nearest_first(cands, q_seed):
            pos_q, ang_q = self._errors(cand, tgt)
            if pos_q < opts.tol_m and ang_q is not None and ang_q < opts.tol_rad:
                sols.append(cand)
                errs.append((pos_q, ang_q))
        return sols, errs

    def ik_batch(self, targets: np.ndarray, q0: np.ndarray | list[float] | None = None, *,
                 options: IKOptions | None = None, **overrides: object) -> BatchIKResult:
        """Solve many targets together: points (N, 3) or poses (N, 4, 4), vectorised over N.

        ``q0`` is one seed for all (n,), one per target (N, n), or None (:attr:`ik_seed`). Unreachable
        targets (by the reach bound) fail at once; the rest iterate as one batch with in-place restarts.
        """
        opts = self._options(options, overrides)
        arr = np.asarray(targets, dtype=float)
        if arr.ndim == 2 and arr.shape[1] == 3:
            P_t, R_t = arr, None
        elif arr.ndim == 3 and arr.shape[1:] == (4, 4):
            P_t, R_t = arr[:, :3, 3], arr[:, :3, :3]
        else:
            raise TargetError(f"targets must be points (N, 3) or poses (N, 4, 4), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise TargetError("targets must be finite")
        N = arr.shape[0]
        if q0 is None:
            Q0 = np.tile(self.ik_seed, (N, 1))
        else:
            q0a = self.check_q(q0, within_limits=True, what="q0")
            Q0 = np.tile(q0a, (N, 1)) if q0a.ndim == 1 else q0a
            if Q0.shape[0] != N:
                raise JointValueError(f"q0 has {Q0.shape[0]} rows for {N} targets")
        Q = Q0.copy()
        success = np.zeros(N, dtype=bool)
        pos = np.full(N, np.nan)
        ang = None if R_t is None else np.full(N, np.nan)
        iters = np.zeros(N, dtype=int)
        searches = np.zeros(N, dtype=int)
        dist = np.linalg.norm(P_t - self._reach_centre, axis=1)
        todo = np.flatnonzero(dist <= self._reach + opts.tol_m)
        kc = compiled.closed_forms() if todo.size and compiled.for_batch(int(todo.size)) is not None else None
        if self.waist_planar is not None and todo.size and kc is not None:
            todo = _fast().batch_waist_planar(self, kc, P_t, R_t, Q0, todo, opts, Q, success, pos, ang)
        elif self.waist_planar is not None and todo.size:
            todo = self._ik_batch_waist_planar(P_t, R_t, Q0, todo, opts, Q, success, pos, ang)
        elif self.planar2r is not None and R_t is None:
            for i in todo:
                r = self._ik_closed_form(Target(P_t[i]), Q0[i], opts)
                assert r is not None
                Q[i], success[i], pos[i] = r.q, r.success, r.position_error
            todo = todo[:0]
        elif kc is not None and opts.closed_form and todo.size and _two_link().form(self, R_t is not None):
            # compiled only: in plain Python these forms row by row are slower than the vectorised LM below
            todo = _fast().batch_two_link(self, P_t, R_t, Q0, todo, opts, Q, success, pos, ang)
        if kc is not None and self.spherical_wrist is not None and R_t is not None and opts.closed_form:
            todo = _fast().batch_spherical_wrist(self, kc, P_t, R_t, Q0, todo, opts, Q, success, pos, ang, iters,
                                                 searches)
        kernel = compiled.for_batch(int(todo.size)) if todo.size and opts.solver is Solver.LM else None
        if kernel is not None:
            _fast().batch(self, kernel, P_t, R_t, Q0, todo, opts, Q, success, pos, ang, iters, searches)
        elif todo.size:
            t0 = time.perf_counter()
            rng = np.random.default_rng(opts.seed)
            q_s, ok, p_e, a_e, it, se = solve_batch(
                self.chain, P_t[todo], None if R_t is None else R_t[todo], Q0[todo], opts, rng)
            Q[todo], success[todo], pos[todo], iters[todo], searches[todo] = q_s, ok, p_e, it, se
            if ang is not None:
                ang[todo] = a_e
            compiled.note_python_time(t0)
        return BatchIKResult(Q, success, pos, ang, iters, searches)

    def _ik_batch_waist_planar(self, P_t: np.ndarray, R_t: np.ndarray | None, Q0: np.ndarray,
                               todo: np.ndarray, opts: IKOptions, Q: np.ndarray, success: np.ndarray,
                               pos: np.ndarray, ang: np.ndarray | None) -> np.ndarray:
        """Closed forms for the rows ``todo`` of an ``ik_batch``, vectorised: candidates, 2π fitting into the
        limits, the one nearest the seed, an FK check (for points the free tool pitch is chosen on the arcs of
        feasible pitches, near the seed's). Returns the rows left for the numerical search."""
        wp = self.waist_planar
        assert wp is not None
        if R_t is not None:
            cands, exists = wp.solve_batch(P_t[todo], R_t[todo])
            return self._take_closed_form(todo, cands, exists, P_t, R_t, Q0, opts, Q, success, pos, ang)
        cands = wp.solve_position_batch(P_t[todo], wp.pitch_of(Q0[todo]))
        exists = ~np.isnan(cands[..., 0])
        return self._take_closed_form(todo, np.nan_to_num(cands), exists, P_t, None, Q0, opts, Q, success, pos, ang)

    def _take_closed_form(self, rows: np.ndarray, cands: np.ndarray, exists: np.ndarray, P_t: np.ndarray,
                          R_t: np.ndarray | None, Q0: np.ndarray, opts: IKOptions, Q: np.ndarray,
                          success: np.ndarray, pos: np.ndarray, ang: np.ndarray | None) -> np.ndarray:
        """Of each row's candidates (N, k, n) keep those that exist, fit the limits (mod 2π) and pass FK; store
        the one nearest the row's seed. Returns the rows that got none."""
        near = Q0[rows][:, None, :]
        fitted, fits = fit_to_limits_batch(cands, self.chain.revolute, self.chain.lower, self.chain.upper, near)
        T = self.fk(fitted.reshape(-1, self.dof)).reshape(*cands.shape[:2], 4, 4)
        p_err = np.linalg.norm(T[:, :, :3, 3] - P_t[rows][:, None], axis=-1)
        good = exists & fits & (p_err < opts.tol_m)
        a_err = None
        if R_t is not None:
            c = (np.einsum("nkij,nij->nk", T[:, :, :3, :3], R_t[rows]) - 1.0) * 0.5
            a_err = np.arccos(np.clip(c, -1.0, 1.0))
            good &= a_err < opts.tol_rad
        dist = np.where(good, np.linalg.norm(fitted - near, axis=-1), np.inf)
        best = np.argmin(dist, axis=1)
        idx = np.arange(len(rows))
        hit = good[idx, best]
        r, b = rows[hit], best[hit]
        Q[r] = fitted[idx[hit], b]
        success[r] = True
        pos[r] = p_err[idx[hit], b]
        if ang is not None and a_err is not None:
            ang[r] = a_err[idx[hit], b]
        return rows[~hit]

_FAST: list[ModuleType] = []


def _fast() -> ModuleType:
    """:mod:`robokin.ik.fast`, imported once the compiled kernel is in use (never at ``import robokin``)."""
    if not _FAST:
        from robokin.ik import fast

        _FAST.append(fast)
    return _FAST[0]


def _two_link() -> ModuleType:
    """:mod:`robokin.ik.two_link`, imported at the first IK that may use it (never at ``import robokin``)."""
    from robokin.ik import two_link

    return two_link


def load_arm(path: str | Path) -> Arm:
    """Load and validate an arm config (YAML) into an :class:`Arm`. Raises :class:`ConfigError`."""
    return Arm(load_arm_spec(path))
