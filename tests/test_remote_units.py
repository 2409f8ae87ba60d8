"""The pieces of robokin.remote that need no server: the target filter's limits, joint maps, the wire format."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import robokin
from drivers.errors import NoReplyError
from robokin.errors import ConfigError
from robokin.motion.planning import PlanningError
from robokin.motion.tracking import HOLD_MIDPOINT, FilterLimits, TrackingFilter
from robokin.remote.follow import JointMap, JointPair, default_map, load_map
from robokin.remote.protocol import (
    BadRequestError,
    check_key,
    default_key,
    endpoint_is_loopback,
    error_from_payload,
    error_payload,
    insecure_endpoints,
    zenoh_config,
)
from robokin.session.arm_session import MotionError
from tests.conftest import CONFIGS

pytest.importorskip("zenoh")

N = 3
LIMITS = FilterLimits(lower=np.array([-2.0, -1.0, 0.0]), upper=np.array([2.0, 1.5, 0.2]),
                      v_max=np.array([1.5, 0.8, 0.1]), a_max=np.array([4.0, 2.0, 0.4]),
                      step_max=np.array([0.01, 0.008, 0.001]))
DT = 0.01
finite = st.floats(-3, 3, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(finite, min_size=N, max_size=N), min_size=1, max_size=8),
       st.lists(finite, min_size=N, max_size=N), st.integers(5, 60))
def test_filter_never_exceeds_velocity_acceleration_step_or_joint_limits(targets, q0, hold):
    """Any target sequence, however it jumps: every step inside every limit (stops and starts included)."""
    f = TrackingFilter(LIMITS, np.array(q0))
    v_prev = np.zeros(N)
    q_prev = f.q.copy()
    for target in targets:
        for _ in range(hold):
            q = f.step(np.array(target), DT)
            step = q - q_prev
            v = step / DT
            assert np.all(np.abs(step) <= LIMITS.step_max + 1e-12)
            assert np.all(np.abs(v) <= LIMITS.v_max + 1e-9)
            assert np.all(np.abs(v - v_prev) <= LIMITS.a_max * DT + 1e-9)
            assert np.all(q >= LIMITS.lower - 1e-12) and np.all(q <= LIMITS.upper + 1e-12)
            q_prev, v_prev = q, v


@settings(max_examples=40, deadline=None)
@given(st.lists(finite, min_size=N, max_size=N), st.lists(finite, min_size=N, max_size=N))
def test_filter_reaches_a_still_target_and_rests_there(q0, target):
    f = TrackingFilter(LIMITS, np.array(q0))
    goal = np.clip(target, LIMITS.lower, LIMITS.upper)
    for _ in range(3000):
        f.step(np.array(target), DT)
        if f.at_rest and np.allclose(f.q, goal, atol=1e-9):
            break
    assert np.allclose(f.q, goal, atol=1e-9) and f.at_rest


def test_stopping_point_brakes_within_the_acceleration_limit():
    """A stream gone stale: the filter's target becomes its stopping point; it comes to rest without
    exceeding a_max, no further than v²/2a (plus one step of discretisation)."""
    f = TrackingFilter(LIMITS, np.zeros(N))
    for _ in range(200):
        f.step(np.array([2.0, 1.5, 0.2]), DT)
    v0 = f.v.copy()
    assert np.all(v0 > 0)
    stop = f.stopping_point()
    q_start = f.q.copy()
    v_prev = v0
    for _ in range(1000):
        q = f.step(stop, DT)
        assert np.all(np.abs(f.v - v_prev) <= LIMITS.a_max * DT + 1e-9)
        v_prev = f.v.copy()
        if f.at_rest:
            break
    assert f.at_rest
    assert np.all(q - q_start <= v0 ** 2 / (2 * LIMITS.a_max) + v0 * DT + 1e-9)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.lists(finite, min_size=N, max_size=N), st.integers(1, 30), st.floats(1.0, 3.0)),
                min_size=1, max_size=10), st.lists(finite, min_size=N, max_size=N))
def test_tracking_a_stream_never_exceeds_velocity_acceleration_step_or_joint_limits(stream, q0):
    """A live stream (targets that jump anywhere, arrive every cycle or seldom, cycles that come late): every goal
    inside every limit, on the time that really passed between goals (the first goal: one cycle after the start;
    the acceleration between two steps of different lengths: over the time between their middles)."""
    f = TrackingFilter(LIMITS, np.array(q0))
    v_prev, q_prev, t, dt_prev = np.zeros(N), f.q.copy(), 0.0, DT
    for target, cycles, late in stream:
        for k in range(cycles):
            dt = min(late, 2.0) * DT if t > 0 else DT
            t += dt
            if k % 3 == 0:
                f.observe(np.array(target), t, t - 0.002)
            q = f.track(DT, t)
            step, v = q - q_prev, (q - q_prev) / dt
            assert np.all(np.abs(step) <= LIMITS.step_max * dt / DT + 1e-12)  # step_max per nominal cycle
            assert np.all(np.abs(v) <= LIMITS.v_max + 1e-9)
            assert np.all(np.abs(v - v_prev) <= LIMITS.a_max * (dt + dt_prev) / 2 + 1e-9)
            assert np.all(q >= LIMITS.lower - 1e-12) and np.all(q <= LIMITS.upper + 1e-12)
            q_prev, v_prev, dt_prev = q, v, dt


@settings(max_examples=100, deadline=None)
@given(st.lists(finite, min_size=N, max_size=N), st.lists(finite, min_size=N, max_size=N), st.integers(1, 80),
       st.floats(0.25, 4.0))
def test_braking_writes_its_braking_path_inside_the_limits(q0, target, cycles, late):
    """Braking from wherever a stream left the filter (its last cycle late or early by ``late``): the goals
    :meth:`brake` writes are :meth:`braking_path`'s (which left the filter as it was), each speed change inside
    the acceleration limit, at rest at the end, no further than v²/(2·0.95·a_max) plus a cycle; a goal taken back
    with :meth:`restore` leaves the filter as :meth:`save` found it."""
    f = TrackingFilter(LIMITS, np.array(q0))
    for k in range(1, cycles + 1):
        f.observe(np.array(target), k * DT, k * DT)
        f.track(DT, k * DT if k < cycles else (k - 1 + late) * DT)
    saved = f.save()
    path = f.braking_path(DT)
    assert np.array_equal(f.q, saved.q) and np.array_equal(f.v, saved.v)
    f.track(DT, (cycles + 1) * DT)
    f.restore(saved)
    assert np.array_equal(f.q, saved.q) and np.array_equal(f.v, saved.v)
    v0, v_prev, written = f.v.copy(), f.v.copy(), [f.q]
    while not f.at_rest:
        written.append(f.brake(DT))
        assert np.all(np.abs(f.v) <= np.abs(v_prev) + 1e-12) and np.all(f.v * v0 >= 0)  # slower, never reversing
        assert np.all(np.abs(f.v - v_prev) <= LIMITS.a_max * DT * max(1.0, late) + 1e-9)
        v_prev = f.v.copy()
        assert len(written) < 10_000
    np.testing.assert_allclose(np.stack(written), path, rtol=0, atol=1e-12)
    assert np.all(np.abs(path[-1] - path[0]) <= v0 ** 2 / (2 * 0.95 * LIMITS.a_max) + np.abs(v0) * DT + 1e-9)


def test_tracking_a_moving_target_keeps_up_with_it_instead_of_trailing():
    """A target moving at a steady 0.05 m/s (half the prismatic joint's v_max), sampled every cycle: after a few
    tenths of a second the goal is on it, not v²/(2·a) behind as a filter that stops at every target would be."""
    f = TrackingFilter(LIMITS, np.array([0.0, 0.0, 0.02]))
    for k in range(1, 300):
        t = k * DT
        f.observe(np.array([0.3 * t, -0.2 * t, 0.02 + 0.05 * t]), t, t)
        q = f.track(DT, t)
    t_goal = t + HOLD_MIDPOINT * DT  # a goal stands for the cycle ahead: it is the target in its middle
    assert np.allclose(q, [0.3 * t_goal, -0.2 * t_goal, 0.02 + 0.05 * t_goal], atol=1e-6), q
    assert np.allclose(f.v, [0.3, -0.2, 0.05], atol=1e-6)


def test_filter_limits_checked():
    with pytest.raises(ValueError, match="a_max"):
        FilterLimits(np.zeros(2), np.ones(2), np.ones(2), np.array([1.0, 0.0]), np.ones(2))


# ------------------------------------------------------------------------------------------------ joint maps
OMX = robokin.load_arm(CONFIGS / "openmanipulator_x.yaml")
WX = robokin.load_arm(CONFIGS / "widowx_250_6dof.yaml")


def test_map_file_names_joints_scales_offsets_and_clips_into_the_followers_limits(tmp_path):
    f = tmp_path / "map.yaml"
    f.write_text("pairs:\n  - {leader: waist, follower: 0, scale: -1}\n  - {leader: 1, follower: 1, offset: 10}\n")
    m = load_map(f, OMX, WX)
    assert m.pairs == (JointPair(0, 0, -1.0, 0.0), JointPair(1, 1, 1.0, np.radians(10)))
    hold = np.full(WX.dof, 0.1)
    q = m.apply(np.array([0.5, 0.2, 0.3, 0.4]), hold, WX)
    assert q[0] == pytest.approx(-0.5) and q[1] == pytest.approx(0.2 + np.radians(10))
    assert np.all(q[2:] == 0.1)  # unmapped joints hold
    q = m.apply(np.array([100.0, 0, 0, 0]), hold, WX)
    assert q[0] == pytest.approx(WX.lower[0])


@pytest.mark.parametrize(("text", "needle"), [
    ("pairs: []", "expected 'pairs:'"),
    ("pairs:\n  - {leader: elbowz, follower: 0}", "not a joint of openmanipulator_x; choose from waist"),
    ("pairs:\n  - {leader: 0, follower: 0, scale: fast}", "scale must be a number"),
    ("pairs:\n  - {leader: 0, follower: 0}\n  - {leader: 1, follower: 0}", "mapped twice"),
    ("pairs:\n  - {leader: 0, follower: 0, gain: 2}", "expected {leader, follower"),
    ("pairs: [", "not YAML"),
])
def test_bad_map_files_are_one_line_config_errors(tmp_path, text, needle):
    f = tmp_path / "map.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=needle.replace("{", r"\{")) as exc:
        load_map(f, OMX, WX)
    assert "\n" not in str(exc.value) and str(f) in str(exc.value)


def test_default_map_pairs_joints_by_index():
    assert default_map(OMX, WX) == JointMap(tuple(JointPair(i, i) for i in range(4)))
    scara = robokin.load_arm(CONFIGS / "scara_cobra600.yaml")
    with pytest.raises(ConfigError, match="give --map"):
        default_map(scara, OMX)


# ------------------------------------------------------------------------------------------------ the wire
def test_keys():
    assert default_key("openmanipulator_x") == "robokin/openmanipulator_x"
    assert check_key("robokin/lab/arm-2") == "robokin/lab/arm-2"
    for bad in ("robokin/*", "robokin/", "arms/a", "robokin/a/**", "robokin/a b"):
        with pytest.raises(BadRequestError, match="bad key"):
            check_key(bad)


def test_endpoints_beyond_loopback_without_tls_are_flagged():
    assert endpoint_is_loopback("tcp/127.0.0.1:7447") and endpoint_is_loopback("tcp/[::1]:7447")
    assert endpoint_is_loopback("tcp/localhost:7447") and not endpoint_is_loopback("tcp/0.0.0.0:7447")
    assert insecure_endpoints(["tcp/127.0.0.1:7447", "tcp/0.0.0.0:7447", "tls/0.0.0.0:7448",
                               "udp/192.168.1.5:7447", "quic/10.0.0.2:7447"]) == \
        ["tcp/0.0.0.0:7447", "udp/192.168.1.5:7447"]


def test_zenoh_config_defaults_localhost_no_multicast_short_lease(tmp_path):
    cfg = zenoh_config(default_listen=["tcp/127.0.0.1:7447"])
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("transport/link/tx/lease")) == 1000
    f = tmp_path / "z.json5"
    f.write_text('{ listen: { endpoints: ["tcp/127.0.0.1:9000"] }, transport: { link: { tx: { lease: 3000 } } } }')
    cfg = zenoh_config(file=str(f), default_listen=["tcp/127.0.0.1:7447"])
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:9000"]  # the file's own
    assert json.loads(cfg.get_json("transport/link/tx/lease")) == 3000
    cfg = zenoh_config(file=str(f), listen=["tcp/127.0.0.1:9001"])
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:9001"]  # the flag wins
    f.write_text("{ mode: ")
    with pytest.raises(ConfigError, match="not a valid Zenoh config"):
        zenoh_config(file=str(f))


@pytest.mark.parametrize("exc", [MotionError("servo 12 stopped answering", np.array([0.1, 0.2, 0.3, 0.4])),
                                 PlanningError("duration too short"), NoReplyError("no status", 12),
                                 BadRequestError("xyz: expected 3 numbers"), ConfigError("bad", path="a.yaml")])
def test_refusals_come_back_as_the_same_typed_errors(exc):
    wire = json.loads(json.dumps(error_payload(exc, [1.0, 2.0, 3.0, 4.0])))
    assert wire["exit"] == (2 if isinstance(exc, BadRequestError | ConfigError) else 1)
    back = error_from_payload(wire, np.array([1.0, 2.0]))
    assert type(back) is type(exc) and str(back) == str(exc)
    assert back.joints.tolist() == [1.0, 2.0]
