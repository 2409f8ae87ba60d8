"""Joint value (rad, or m for a prismatic joint) ↔ servo ticks, for one joint.

``ticks = zero_tick + direction · value · ticks_per_unit`` with ``ticks_per_unit`` = ticks per servo turn ×
gear ratio / 2π (revolute), or ticks per servo turn / travel per servo turn (prismatic: the travel is
already per servo turn, so the gear ratio between them is in it and is not applied again). The zero tick
defaults to the model's centre (2048 for 4096-tick servos, 512 for AX), so an uncalibrated joint at 0 sits at
the centre tick and positive values mean increasing ticks. Values are clamped to the joint limits before they
become ticks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drivers.control_table import ModelSpec
from drivers.errors import DriverError

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


@dataclass(frozen=True)
class JointMapping:
    """How one joint's value maps to its servo's Goal/Present Position ticks. Limits in rad or m."""

    servo_id: int
    model: ModelSpec
    lower: float
    upper: float
    zero_tick: int | None = None
    direction: int = 1
    gear_ratio: float = 1.0
    travel_per_rev_m: float | None = None

    def __post_init__(self) -> None:
        if self.direction not in (1, -1):
            raise DriverError(f"servo {self.servo_id}: direction must be 1 or -1, got {self.direction!r}")
        if not self.gear_ratio > 0:
            raise DriverError(f"servo {self.servo_id}: gear_ratio must be > 0, got {self.gear_ratio!r}")
        if self.travel_per_rev_m is not None and not self.travel_per_rev_m > 0:
            raise DriverError(f"servo {self.servo_id}: travel_per_rev must be > 0, got {self.travel_per_rev_m!r}")
        if not (math.isfinite(self.lower) and math.isfinite(self.upper) and self.lower < self.upper):
            raise DriverError(f"servo {self.servo_id}: limits must be finite with lower < upper, got "
                              f"[{self.lower}, {self.upper}]")

    @property
    def prismatic(self) -> bool:
        return self.travel_per_rev_m is not None

    @property
    def zero(self) -> int:
        return self.model.center_tick if self.zero_tick is None else self.zero_tick

    @property
    def ticks_per_unit(self) -> float:
        """Ticks per rad (revolute) or per m (prismatic)."""
        if self.travel_per_rev_m is not None:
            return self.model.ticks_per_rev / self.travel_per_rev_m
        return self.model.ticks_per_rev * self.gear_ratio / (2 * math.pi)

    def clamp(self, value: float) -> float:
        return min(max(float(value), self.lower), self.upper)

    def to_ticks(self, value: float, clamp: bool = True) -> int:
        """Goal ticks for a joint value (clamped to the limits first, unless ``clamp`` is False: a move that
        brings a joint from outside its limits inside must not jump to the limit)."""
        if not math.isfinite(value):
            raise DriverError(f"servo {self.servo_id}: joint value must be finite, got {value!r}")
        value = self.clamp(value) if clamp else float(value)
        ticks = round(self.zero + self.direction * value * self.ticks_per_unit)
        if not INT32_MIN <= ticks <= INT32_MAX:
            raise DriverError(f"servo {self.servo_id}: {ticks} ticks do not fit a signed 32-bit register")
        return ticks

    def from_ticks(self, ticks: int) -> float:
        """Joint value (rad or m) of a Present Position."""
        return (int(ticks) - self.zero) * self.direction / self.ticks_per_unit

    def tick_range(self) -> tuple[int, int]:
        a, b = self.to_ticks(self.lower), self.to_ticks(self.upper)
        return min(a, b), max(a, b)

    @property
    def needs_extended_mode(self) -> bool:
        """True when the joint's range leaves the single-turn tick range (use Operating Mode 4)."""
        lo, hi = self.tick_range()
        return lo < 0 or hi > self.model.max_tick
