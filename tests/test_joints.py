"""Joint value ↔ ticks: centre default, direction, gear ratio, prismatic travel, clamping, signed 32-bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.control_table import model
from drivers.errors import DriverError
from drivers.joints import JointMapping
from robokin import load_arm_spec
from robokin.servos.mapping import as_written, joint_mappings
from tests.conftest import CONFIGS

XM = model("XM430-W350")


def test_uncalibrated_zero_is_the_centre_and_positive_increases_ticks():
    j = JointMapping(11, XM, -math.pi, math.pi)
    assert j.to_ticks(0.0) == 2048
    assert j.to_ticks(math.pi / 2) == 3072
    assert JointMapping(1, model("AX-12A"), -2.0, 2.0).to_ticks(0.0) == 512


def test_direction_gear_and_clamping():
    j = JointMapping(11, XM, -1.0, 1.0, zero_tick=1000, direction=-1, gear_ratio=2.0)
    assert j.to_ticks(0.5) == 1000 - round(0.5 * 2 * 4096 / (2 * math.pi))
    assert j.to_ticks(5.0) == j.to_ticks(1.0)  # clamped to the limits before ticks
    assert j.from_ticks(j.to_ticks(0.25)) == pytest.approx(0.25, abs=1e-3)


def test_prismatic_and_extended_mode():
    j = JointMapping(3, XM, 0.0, 0.21, travel_per_rev_m=0.008)
    assert j.prismatic and j.to_ticks(0.008) == 2048 + 4096
    assert j.needs_extended_mode
    assert not JointMapping(1, XM, -1.0, 1.0).needs_extended_mode


def test_prismatic_travel_is_per_servo_turn_so_the_gear_ratio_is_not_counted_again():
    """travel_per_rev is the joint's travel per SERVO turn: one servo turn (4096 ticks) is that travel,
    whatever gearing sits between (it is already in the figure)."""
    for gear in (1.0, 2.0, 7.5):
        j = JointMapping(3, XM, 0.0, 0.21, zero_tick=0, gear_ratio=gear, travel_per_rev_m=0.008)
        assert j.to_ticks(0.008) == 4096 and j.from_ticks(4096 * 3) == pytest.approx(0.024)


def test_bad_mappings_refused():
    with pytest.raises(DriverError, match="direction"):
        JointMapping(1, XM, -1, 1, direction=2)
    with pytest.raises(DriverError, match="lower < upper"):
        JointMapping(1, XM, 1, -1)
    with pytest.raises(DriverError, match="finite"):
        JointMapping(1, XM, -1, 1).to_ticks(float("nan"))
    with pytest.raises(DriverError, match="signed 32-bit"):
        JointMapping(1, XM, -1e9, 1e9, gear_ratio=1e3).to_ticks(1e9)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.floats(-3, 3), st.sampled_from([1, -1]), st.floats(0.5, 5), st.integers(0, 4095))
def test_round_trip_within_one_tick(value, direction, gear, zero):
    j = JointMapping(1, XM, -3.0, 3.0, zero_tick=zero, direction=direction, gear_ratio=gear)
    assert abs(j.from_ticks(j.to_ticks(value)) - value) <= 0.5 / j.ticks_per_unit + 1e-12


@pytest.mark.parametrize("config", ["openmanipulator_x.yaml", "so101.yaml", "koch_v1_1.yaml", "widowx_250_6dof.yaml"])
def test_a_path_as_written_is_each_value_through_its_mapping(config):
    """robokin.servos.mapping.as_written (whole paths at once, for the stream's workspace guard) gives exactly what
    to_ticks then from_ticks give value by value: clamped, rounded to the tick, read back; also beyond the limits."""
    ms = joint_mappings(load_arm_spec(CONFIGS / config))
    lo, hi = np.array([m.lower for m in ms]), np.array([m.upper for m in ms])
    q = np.random.default_rng(7).uniform(lo - 0.3, hi + 0.3, (200, len(ms)))
    expected = np.array([[m.from_ticks(m.to_ticks(v)) for m, v in zip(ms, row)] for row in q])
    np.testing.assert_array_equal(as_written(ms, q), expected)
