"""The arm's servos as its config describes them: each joint's value ↔ tick mapping, the velocity and
acceleration limits moves are planned within, the bus's baud rate and protocol, and joint values ↔ ticks of the
whole arm."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from drivers.buses import servo_model, vendor_of
from drivers.contract import Vendor
from drivers.control_table import Register
from drivers.errors import DriverError
from drivers.joints import JointMapping
from robokin.errors import ConfigError
from robokin.model.spec import ArmSpec

if TYPE_CHECKING:
    from robokin.arm import Arm

DEFAULT_MAX_ACCEL_RAD_S2 = 4.0
"""Acceleration limit of a revolute joint whose config names none (m/s² for prismatic: a tenth of it)."""
DEFAULT_VELOCITY_FRACTION = 0.5
"""Without a configured max_velocity a joint moves at most at this fraction of its servo's Velocity Limit."""


def joint_mapping(spec: ArmSpec, i: int, purpose: str = "to move the arm") -> JointMapping:
    """Joint ``i``'s value ↔ servo tick mapping as the config says (it needs a servo ``purpose``)."""
    j = spec.joints[i]
    if j.servo is None:
        raise ConfigError(f"every joint needs a servo {purpose}", path=spec.path, key=f"joints[{i}].servo")
    try:
        m = servo_model(j.servo.model)
    except DriverError as exc:
        raise ConfigError(str(exc), path=spec.path, key=f"joints[{i}].servo.model") from None
    travel = j.servo.travel_per_rev_m
    if not j.is_revolute and travel is None:
        raise ConfigError("a prismatic joint's servo needs travel_per_rev (length per servo turn)",
                          path=spec.path, key=f"joints[{i}].servo.travel_per_rev")
    return JointMapping(j.servo.id, m, j.limits[0], j.limits[1], zero_tick=j.servo.zero_tick,
                        direction=j.servo.direction, gear_ratio=j.servo.gear_ratio,
                        travel_per_rev_m=None if j.is_revolute else travel)


def joint_mappings(spec: ArmSpec, *, every_joint: bool = True) -> list[JointMapping]:
    """The joint value ↔ servo tick mapping of every joint, from the config; a joint without a servo is an
    error (moving needs them all), or skipped with ``every_joint=False``."""
    return [joint_mapping(spec, i) for i, j in enumerate(spec.joints) if every_joint or j.servo is not None]


def joint_limits(spec: ArmSpec, mappings: list[JointMapping]) -> tuple[np.ndarray, np.ndarray]:
    """(velocity, acceleration) limits per joint (rad/s, rad/s² or m/s, m/s²) the moves are planned within:
    the config's, else defaults from the servo's Velocity Limit and :data:`DEFAULT_MAX_ACCEL_RAD_S2`."""
    v, a = [], []
    for j, m in zip(spec.joints, mappings):
        vl = m.model.registers.get(Register.VELOCITY_LIMIT)
        servo_v = vl.default * vl.unit_si if vl else 5.0  # rad/s of the servo
        # a prismatic joint's travel is per servo turn; a revolute joint turns gear_ratio times slower
        servo_v = servo_v * m.travel_per_rev_m / (2 * math.pi) if m.prismatic else servo_v / m.gear_ratio
        v.append(j.max_velocity or DEFAULT_VELOCITY_FRACTION * servo_v)
        a_default = DEFAULT_MAX_ACCEL_RAD_S2 if j.is_revolute else DEFAULT_MAX_ACCEL_RAD_S2 / 10
        a.append(j.max_acceleration or a_default)
    return np.array(v), np.array(a)


DEFAULT_BAUDRATE = 1_000_000


def servo_vendor(spec: ArmSpec) -> Vendor | None:
    """The vendor of the config's servos (None: it names none). Refuses, in one line naming the key, an unknown
    model, a bus that mixes vendors and a ``bus.protocol`` on a Feetech bus (the protocol is Dynamixel's)."""
    first: dict[Vendor, int] = {}
    for i, j in enumerate(spec.joints):
        if j.servo is None:
            continue
        try:
            first.setdefault(vendor_of([j.servo.model]), i)
        except DriverError as exc:
            raise ConfigError(str(exc), path=spec.path, key=f"joints[{i}].servo.model") from None
    if len(first) > 1:
        (va, ia), (vb, ib) = sorted(first.items(), key=lambda kv: kv[1])[:2]
        a, b = spec.joints[ia], spec.joints[ib]
        raise ConfigError(f"one bus cannot mix vendors: {a.name} has a {va.value} {a.servo.model}, {b.name} a "
                          f"{vb.value} {b.servo.model}; put each vendor's servos on its own bus (one config each)",
                          path=spec.path, key=f"joints[{ib}].servo.model")
    vendor = next(iter(first), None)
    if vendor is Vendor.FEETECH and spec.bus.protocol is not None:
        raise ConfigError(f"bus.protocol ({spec.bus.protocol}) is Dynamixel's; a Feetech bus has none: leave it out",
                          path=spec.path, key="bus.protocol")
    return vendor


def bus_settings(spec: ArmSpec) -> tuple[int, int | None]:
    """(baud rate, protocol) of the arm's bus: the config's, else 1 Mbps and the servos' own protocol; the
    protocol is None on a Feetech bus (it has one frame; :func:`servo_vendor` checks the config)."""
    if servo_vendor(spec) is Vendor.FEETECH:
        return spec.bus.baudrate or DEFAULT_BAUDRATE, None
    servos = [j.servo for j in spec.joints if j.servo is not None]
    protocol = spec.bus.protocol or (servo_model(servos[0].model).protocol if servos else 2)
    return spec.bus.baudrate or DEFAULT_BAUDRATE, protocol


def servo_models(spec: ArmSpec) -> dict[int, str]:
    """Servo id → model name, as the config says."""
    return {j.servo.id: j.servo.model for j in spec.joints if j.servo is not None}


def joints_from_ticks(mappings: list[JointMapping], ticks: Mapping[int, int]) -> np.ndarray:
    """Joint values (rad / m) of servo ticks by servo id, in the order of ``mappings``."""
    return np.array([m.from_ticks(ticks[m.servo_id]) for m in mappings])


def goal_ticks(mappings: list[JointMapping], q: np.ndarray, q_start: np.ndarray) -> dict[int, int]:
    """Joint values (rad / m) → Goal Position ticks by servo id, clamped to the limits widened to include
    ``q_start`` (a move that starts outside the limits comes inside along its plan, never in one jump)."""
    out = {}
    for m, v, v0 in zip(mappings, q, q_start):
        out[m.servo_id] = m.to_ticks(min(max(v, min(m.lower, v0)), max(m.upper, v0)), clamp=False)
    return out


def as_written(mappings: list[JointMapping], q: np.ndarray) -> np.ndarray:
    """The joint values (…, n), rad / m, the servos receive for goals ``q`` (…, n): clamped to the limits and
    rounded to ticks as :meth:`~drivers.joints.JointMapping.to_ticks` does it, read back as
    :meth:`~drivers.joints.JointMapping.from_ticks` does, for whole paths at once (a guard checks every cycle
    what is sent, to the tick; per value through the mappings that costs ~0.8 ms a cycle for a 40-goal path)."""
    lower, upper = np.array([m.lower for m in mappings]), np.array([m.upper for m in mappings])
    zero_tick = np.array([m.zero for m in mappings], dtype=float)
    direction = np.array([m.direction for m in mappings], dtype=float)
    ticks_per_unit = np.array([m.ticks_per_unit for m in mappings], dtype=float)
    ticks = np.round(zero_tick + direction * np.clip(q, lower, upper) * ticks_per_unit)
    return (ticks - zero_tick) * direction / ticks_per_unit


def arm_limits(arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    """(v_max, a_max) per joint, SI, exactly as a session on this arm plans within them (no bus opened)."""
    return joint_limits(arm.spec, joint_mappings(arm.spec))
