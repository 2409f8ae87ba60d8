"""Vectorised IK: one damped least-squares iteration advances every unsolved target at once.

The same method as :mod:`robokin.ik.numeric` (Sugihara's LM, projection onto the joint limits, restarts
from seeded random joint vectors), on the batched numpy kernel: FK, errors, Jacobians and the B small
linear systems are each one numpy call for the whole batch. Targets that converge leave the batch;
a target whose search stalls or runs out of iterations is re-seeded in place, so restarts run as a batch.
"""

from __future__ import annotations

import time

import numpy as np

from robokin.chain import Chain
from robokin.ik.result import IKOptions
from robokin.transforms import rotvec_from_matrix


def batch_error(T: np.ndarray, P_t: np.ndarray, R_t: np.ndarray | None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Error vectors (B, 3 or 6), position errors (B,) in m and rotation angles (B,) in rad."""
    ep = P_t - T[:, :3, 3]
    pos = np.sqrt(np.einsum("bi,bi->b", ep, ep))
    if R_t is None:
        return ep, pos, np.zeros(len(pos))
    R_err = R_t @ np.swapaxes(T[:, :3, :3], 1, 2)
    v = rotvec_from_matrix(R_err)
    ang = np.sqrt(np.einsum("bi,bi->b", v, v))
    return np.concatenate([ep, v], axis=1), pos, ang


def solve_batch(chain: Chain, P_t: np.ndarray, R_t: np.ndarray | None, Q0: np.ndarray, opts: IKOptions,
                rng: np.random.Generator, *, timeout_s: float | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Solve N targets (positions ``P_t`` (N, 3), rotations ``R_t`` (N, 3, 3) or None) from seeds ``Q0``.

    Returns ``(Q, success, position_error_m, orientation_error_rad, iterations, searches)``, each per
    target; ``Q`` is the converged vector, or the best attempt where ``success`` is False.
    """
    lower, upper = chain.lower, chain.upper
    N, n = Q0.shape
    Q = np.clip(Q0, lower, upper)
    best_Q = Q.copy()
    best_pos = np.full(N, np.inf)
    best_ang = np.full(N, np.inf)
    success = np.zeros(N, dtype=bool)
    iterations = np.zeros(N, dtype=int)
    searches = np.ones(N, dtype=int)
    it_in_search = np.zeros(N, dtype=int)
    best_E = np.full(N, np.inf)
    best_it = np.zeros(N, dtype=int)
    active = np.arange(N)
    position_only = R_t is None
    eye = np.eye(3 if position_only else 6)
    eye_n = np.eye(n)
    deadline = time.perf_counter() + (timeout_s if timeout_s is not None else opts.timeout_s * max(1, N))
    while active.size:
        q = Q[active]
        T, axes, origins, _ = chain.batch_state(q)
        e, pos, ang = batch_error(T, P_t[active], None if position_only else R_t[active])
        better = (pos < best_pos[active]) | ((pos == best_pos[active]) & (ang < best_ang[active]))
        if np.any(better):
            idx = active[better]
            best_Q[idx], best_pos[idx], best_ang[idx] = q[better], pos[better], ang[better]
        conv = (pos < opts.tol_m) & (ang < opts.tol_rad)
        E = 0.5 * np.einsum("bi,bi->b", e, e)
        improved = best_E[active] * 0.99 > E
        best_E[active[improved]] = E[improved]
        best_it[active[improved]] = it_in_search[active[improved]]
        stalled = ~improved & ((it_in_search[active] - best_it[active] >= opts.patience)
                               | (it_in_search[active] >= opts.max_iterations))
        if np.any(conv):
            success[active[conv]] = True
        restart = stalled & ~conv
        exhausted = np.zeros(active.size, dtype=bool)
        if np.any(restart):
            where = np.flatnonzero(restart)
            can = searches[active[where]] < opts.max_searches
            exhausted[where[~can]] = True
            re = active[where[can]]
            Q[re] = lower + rng.random((re.size, n)) * (upper - lower)
            searches[re] += 1
            it_in_search[re] = 0
            best_E[re] = np.inf
            best_it[re] = 0
        keep = ~conv & ~exhausted
        step = keep & ~restart
        if time.perf_counter() > deadline:
            break
        if np.any(step):
            sel = np.flatnonzero(step)
            Js = chain.batch_jacobian(T[sel], axes[sel], origins[sel], position_only)
            es = e[sel]
            lam = (E[sel] + opts.damping)[:, None, None]
            if n > Js.shape[1]:
                A = Js @ np.swapaxes(Js, 1, 2) + lam * eye
                y = np.linalg.solve(A, es[:, :, None])
                dq = (np.swapaxes(Js, 1, 2) @ y)[:, :, 0]
            else:
                Jt = np.swapaxes(Js, 1, 2)
                A = Jt @ Js + lam * eye_n
                dq = np.linalg.solve(A, (Jt @ es[:, :, None]))[:, :, 0]
            idx = active[sel]
            Q[idx] = np.clip(Q[idx] + dq, lower, upper)
            iterations[idx] += 1
            it_in_search[idx] += 1
        active = active[keep]
    Q_out = np.where(success[:, None], Q, best_Q)
    return Q_out, success, best_pos, best_ang, iterations, searches
