"""Post-processing of recorded motions: smoothing without a time shift, reduction to keyframes, blending.

Pure array code in whatever units the caller's arrays are in (a motion file's, or SI): nothing here knows
ports, ticks or limits.

- :func:`smooth_samples`: a Savitzky–Golay filter (``scipy.signal.savgol_filter``): a local cubic fit in a
  symmetric window, so it removes jitter without delaying the motion (a moving average of past samples lags).
- :func:`rdp`: Ramer–Douglas–Peucker in n dimensions, time-synchronous: a sample is covered when it lies within
  the tolerance of the straight interpolation *at its own time* between the kept neighbours (stricter than
  the distance to the chord, so timing survives the reduction too).
- :func:`blend_curves`: A's end into B's start over an overlap, with a C1 weight: position and velocity stay
  continuous through the seam (and the arm does not stop between the two).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
from scipy.signal import savgol_filter

DEFAULT_WINDOW_S = 0.3
"""Savitzky–Golay window (s): long enough to average a 50 Hz capture's jitter, short next to a hand's motion."""


def smooth_samples(t_s: np.ndarray, q: np.ndarray, window_s: float = DEFAULT_WINDOW_S, polyorder: int = 3
                   ) -> np.ndarray:
    """Savitzky–Golay-filtered copy of ``q`` (N, n) sampled at ``t_s`` (N,), near-uniform; no time shift.
    Captures too short for the window are returned unchanged."""
    t_s, q = np.asarray(t_s, dtype=float), np.asarray(q, dtype=float)
    if len(t_s) < 3:
        return q.copy()
    dt = float(np.median(np.diff(t_s)))
    n = round(window_s / dt) | 1  # odd
    n = min(n, len(t_s) if len(t_s) % 2 else len(t_s) - 1)
    if n <= polyorder:
        return q.copy()
    return savgol_filter(q, n, polyorder, axis=0, mode="interp")


def rdp(t_s: np.ndarray, points: np.ndarray, tolerance: float | np.ndarray, *, keep: list[int] | None = None,
        metric: str = "max") -> list[int]:
    """Indices of the samples to keep so that every sample lies within ``tolerance`` of the time-synchronous
    linear interpolation of the kept ones (first and last always kept, and every index in ``keep``).

    ``points`` (N, d); ``metric`` "max": per coordinate, ``tolerance`` a number or (d,) (joint values, each in
    its own unit); "euclid": the distance (e.g. tool points in 3D)."""
    t_s, P = np.asarray(t_s, dtype=float), np.asarray(points, dtype=float)
    N = len(t_s)
    if N <= 2:
        return list(range(N))
    tol = np.broadcast_to(np.asarray(tolerance, dtype=float), P.shape[1:])
    anchors = sorted({0, N - 1, *(keep or [])})
    kept = set(anchors)
    stack = list(itertools.pairwise(anchors))
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        s = (t_s[i + 1:j] - t_s[i]) / (t_s[j] - t_s[i])
        line = P[i] + s[:, None] * (P[j] - P[i])
        dev = P[i + 1:j] - line
        err = np.max(np.abs(dev) / tol, axis=1) if metric == "max" else np.linalg.norm(dev, axis=1) / tol[0]
        k = int(np.argmax(err))
        if err[k] > 1.0:
            m = i + 1 + k
            kept.add(m)
            stack += [(i, m), (m, j)]
    return sorted(kept)


def reduce_capture(t_s: np.ndarray, q: np.ndarray, tolerance: float | np.ndarray, *,
                   window_s: float = DEFAULT_WINDOW_S, tool: Callable[[np.ndarray], np.ndarray] | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth a capture and reduce it to keyframes: (keyframe times (K,), keyframe joints (K, n), the smoothed
    samples (N, n)). With ``tool`` (joints (N, n) → tool points (N, 3)), ``tolerance`` is a tool distance."""
    qs = smooth_samples(t_s, q, window_s)
    idx = rdp(t_s, qs, tolerance) if tool is None else rdp(t_s, tool(qs), tolerance, metric="euclid")
    t_rel = np.asarray(t_s, dtype=float) - float(t_s[0])
    return t_rel[idx], qs[idx], qs


def smoothstep(x: np.ndarray) -> np.ndarray:
    """The quintic 0 → 1 blend weight (zero first and second derivative at both ends)."""
    x = np.clip(x, 0.0, 1.0)
    return x ** 3 * (10.0 - 15.0 * x + 6.0 * x * x)


def blend_curves(curve_a: Callable[[np.ndarray], np.ndarray], duration_a_s: float,
                 curve_b: Callable[[np.ndarray], np.ndarray], duration_b_s: float, overlap_s: float,
                 dt_s: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Cross-fade A's last ``overlap_s`` into B's first: (t (M,), q (M, n)) sampled every ``dt_s``.

    ``curve_x(t)`` evaluates a motion at times t (held at its ends outside [0, duration]); B starts at
    ``duration_a_s - overlap_s``. Both are at rest at their ends and the weight is C2, so the result is
    continuous in position, velocity and acceleration wherever A and B are."""
    if not 0 < overlap_s <= min(duration_a_s, duration_b_s):
        shorter = min(duration_a_s, duration_b_s)
        raise ValueError(f"the overlap must be > 0 and at most the shorter motion ({shorter:.3g} s), "
                         f"got {overlap_s:g} s")
    start_b = duration_a_s - overlap_s
    total = start_b + duration_b_s
    t = np.unique(np.concatenate([np.arange(0.0, total, dt_s), [start_b, duration_a_s, total]]))
    w = smoothstep((t - start_b) / overlap_s)[:, None]
    q = (1.0 - w) * curve_a(np.minimum(t, duration_a_s)) + w * curve_b(np.clip(t - start_b, 0.0, duration_b_s))
    return t, q
