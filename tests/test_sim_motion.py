"""The closed-form motion model: properties any time-optimal trapezoid must have, and catch-up after idle
periods (1-20 s of bus silence) answered at once, in-process on a manual clock and over the pty on the real
clock with the unchanged SDK."""

from __future__ import annotations

import math
import time

import dynamixel_sdk as sdk
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from drivers.sim import motion
from drivers.sim.bus import Clock
from tests.bus_helpers import PatientPacketHandler, make_servos, packet_handler, sdk_port, sim_url
from tests.test_cli_bus import read4, sim_bus_process

pos = st.floats(-1e5, 1e5)
vel = st.floats(-5e3, 5e3)
vmax = st.floats(1.0, 5e3)
amax = st.one_of(st.just(math.inf), st.floats(10.0, 1e5))
dt = st.floats(0.0, 30.0)


@settings(max_examples=300, deadline=None)
@given(pos, vel, pos, vmax, amax, dt, dt)
# a residual speed away from the goal (float residue of braking) used up every phase: the shaft never moved
@example(1.0, 3.735757392463211e-162, 0.0, 1.0, 51081.57102002616, 1.0, 1.0)
# the chunk boundary falls inside the arrival tolerance while the shaft still creeps: the split run stops there
@example(1e-9, 1e-9, 0.0, 1.0, 1001.0, 1e-9, 1e-9)
def test_two_steps_equal_one(p, v, x, v_max, a_max, dt1, dt2):
    """Advancing by dt1 then dt2 lands where advancing by dt1 + dt2 does (catch-up is exact, in any chunks).

    The model calls a shaft within 1e-9 ticks of its goal and slower than 1e-9 ticks/s arrived, and one that
    is within it but too fast to brake in time is stopped on the goal: a chunk boundary there can stop a shaft
    the unsplit run lets creep on, a velocity jump of at most sqrt(2 a_max 2e-9) (0.02 ticks/s at 1e5)."""
    one = motion.toward(p, v, x, v_max, a_max, dt1 + dt2)
    mid = motion.toward(p, v, x, v_max, a_max, dt1)
    two = motion.toward(mid[0], mid[1], x, v_max, a_max, dt2)
    scale = 1e-6 * (1 + abs(p) + abs(x) + abs(v) * (dt1 + dt2))
    snap = 0.0 if math.isinf(a_max) else math.sqrt(2 * a_max * 2e-9)
    assert two[0] == pytest.approx(one[0], abs=max(scale, 1e-6))
    assert two[1] == pytest.approx(one[1], abs=max(1e-6 * (1 + abs(v) + v_max), snap))


@settings(max_examples=300, deadline=None)
@given(pos, pos, vmax, amax, dt)
def test_from_rest_speed_acceleration_bounded_and_arrives(p, x, v_max, a_max, t):
    q, v, a = motion.toward(p, 0.0, x, v_max, a_max, t)
    assert abs(v) <= v_max * (1 + 1e-9) and (math.isinf(a_max) or abs(a) <= a_max)
    assert min(p, x) - 1e-6 <= q <= max(p, x) + 1e-6                  # never beyond the target from rest
    d = abs(x - p)
    t_arrive = d / v_max + (0 if math.isinf(a_max) else v_max / a_max)  # an upper bound of the move time
    q, v, _ = motion.toward(p, 0.0, x, v_max, a_max, t_arrive + 1e-6)
    assert q == x and v == 0.0


@pytest.mark.parametrize("idle_s", [1.0, 5.0, 20.0])
def test_first_read_after_idle_answers_on_a_manual_clock(idle_s):
    """After idle_s of silence the first read answers, with the closed-form state: arrived at rest, or, on
    a slow profile, exactly where a trapezoid from 2048 puts it."""
    servos = make_servos("XM430-W350", (1, 2))
    with sim_url(servos, clock=Clock(None)) as (sim, url), sdk_port(url) as port:
        ph = packet_handler()
        ph.write4ByteTxRx(port, 2, 112, 2)            # 2 × 0.229 rpm ≈ 31.3 ticks/s: minutes to arrive
        ph.write4ByteTxRx(port, 2, 108, 1)            # 214.577 rev/min² ≈ 244 ticks/s²
        for i in (1, 2):
            ph.write1ByteTxRx(port, i, 64, 1)
            ph.write4ByteTxRx(port, i, 116, 4000)
        sim.advance(idle_s)
        value, result, _ = ph.read4ByteTxRx(port, 1, 132)
        assert result == sdk.COMM_SUCCESS and value == 4000
        v, a = 2 * 0.229 / 60 * 4096, 214.577 / 3600 * 4096
        t_acc = v / a
        want = 2048 + v * v / (2 * a) + v * (idle_s - t_acc)
        value, result, _ = ph.read4ByteTxRx(port, 2, 132)
        assert result == sdk.COMM_SUCCESS and value == round(want)


@pytest.mark.parametrize("rate", ["1", "20"])
def test_first_read_after_idle_answers_over_the_pty(tmp_path, rate):
    """Over the pty on the real clock (rate 20: one second of silence is 20 s of bus time), torque on: the
    SDK's read after the silence answers at once. (Repeated for up to 0.5 s, as the driver retries: this VM
    freezes a process for up to ~0.3 s now and then; a catch-up proportional to idle time, 2.8 s for these
    20 s before, fails every try.)"""
    link = str(tmp_path / "omx")
    with sim_bus_process(link, "--rate", rate):
        port = sdk.PortHandler(link)
        assert port.openPort() and port.setBaudRate(1_000_000)
        ph = PatientPacketHandler(2.0)
        for i in (11, 12, 13, 14):
            assert ph.write1ByteTxRx(port, i, 64, 1) == (sdk.COMM_SUCCESS, 0)
        assert ph.write4ByteTxRx(port, 12, 116, 2600)[0] == sdk.COMM_SUCCESS
        time.sleep(1.0)  # silence on the bus (not an assertion on time)
        value = read4(ph, port, 12, 132)
        port.closePort()
    assert value == 2600
