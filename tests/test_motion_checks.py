"""The goal-stream checker itself (tests/motion_checks.py) on synthetic streams: it must see a burst and an
acceleration step, and must not read goals queued on the way (bunched arrivals) as either."""

from __future__ import annotations

import numpy as np

from tests.motion_checks import windowed

V_MAX, A_MAX = 1.0, 4.0  # rad/s, rad/s²


def trapezoid(t: np.ndarray) -> np.ndarray:
    """A 1-joint rest-to-rest move at V_MAX and A_MAX (0.25 s ramps, 1 s cruise), (N, 1) rad."""
    ramp = V_MAX / A_MAX
    q = np.where(t < ramp, 0.5 * A_MAX * t ** 2, 0.5 * A_MAX * ramp ** 2 + V_MAX * (t - ramp))
    end = 2 * ramp + 1.0
    tail = np.clip(t - (end - ramp), 0.0, ramp)
    return (q - 0.5 * A_MAX * tail ** 2)[:, None]


def stream(period_s: float = 0.012, duration_s: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, duration_s, period_s)
    return t, trapezoid(t)


def test_a_smooth_stream_is_inside_and_near_its_limits():
    v, a = windowed(*stream())
    assert 0.9 * V_MAX < v[0] <= V_MAX * 1.01 and 0.5 * A_MAX < a[0] <= A_MAX * 1.1


def test_goals_queued_after_a_stall_and_delivered_bunched_are_not_a_burst():
    """Goals sent a period apart, held 50 ms on the way, then delivered 0.8 ms apart: arrival times compressed,
    positions on the plan (what a starved pty kernel worker does)."""
    t, q = stream()
    k = 60
    t_arr = t.copy()
    t_arr[k:k + 4] = t[k + 3] + 0.0008 * np.arange(4)  # four goals held back, then arriving at once
    v, a = windowed(t_arr, q)
    # (cut at gaps only, the bunch read as 1.05 V_MAX, and as A_MAX in the cruise, where the plan has none)
    assert v[0] <= V_MAX * 1.05 and a[0] <= A_MAX * 1.1, (v, a)


def test_a_host_that_jumps_ahead_after_a_stall_is_a_burst():
    """After a 50 ms stall the host sends goals far ahead on the path (catching up at once)."""
    t, q = stream()
    k = 60
    q_bad = q.copy()
    q_bad[k:] += 0.08  # 80 mrad ahead: 1.6 rad/s across the stall
    t_bad = t.copy()
    t_bad[k:] += 0.05
    v, _ = windowed(t_bad, q_bad)
    assert v[0] > V_MAX * 1.05


def test_a_burst_delivered_bunched_is_still_a_burst():
    """The host's catch-up goals 80 mrad ahead, arriving bunched: leaving the bunch out must not hide the jump."""
    t, q = stream()
    k = 60
    q_bad, t_bad = q.copy(), t.copy()
    q_bad[k:] += 0.08
    t_bad[k:k + 3] = t[k] + 0.05 + 0.0008 * np.arange(3)
    t_bad[k + 3:] += 0.05
    v, _ = windowed(t_bad, q_bad)
    assert v[0] > V_MAX * 1.05


def test_a_velocity_step_inside_a_segment_is_an_acceleration_violation():
    t, q = stream()
    q_bad = q.copy()
    q_bad[70:, 0] -= 0.8 * (t[70:] - t[70])  # from cruise at 1 rad/s to 0.2 at once
    v, a = windowed(t, q_bad)
    assert v[0] <= V_MAX * 1.05 and a[0] > A_MAX * 1.1
