"""The workspace an arm must stay in: the floor it stands on and keep-out boxes, read from a config's
``workspace:`` block. SI (m) inside; the YAML is in the config's length unit.

.. code-block:: yaml

    workspace:                      # optional; config length units
      frame: base                   # base (default): the DH chain's frame 0; world: the frame of targets and FK
      floor_z: 0                    # nothing of the arm below this plane
      keep_out:                     # boxes nothing of the arm may enter
        - {name: camera, min: [150, -40, 0], max: [250, 40, 120]}

``frame: world`` is for a config whose ``base:`` is not how the arm is mounted but how its chain's frame 0 sits in
the arm's own frame — an import of a URDF, whose base link is where the arm stands with z up, while frame 0 may
point z down (the SO-101's does). The floor is the plane the arm stands on, so it lies at or below the base origin
(``floor_z <= 0`` in the base frame; at or below the base origin's z in the world frame): the base origin is where
the arm is mounted, and the first link leaves it. A box may not contain the base origin (every pose would enter
it). Touching is allowed: the floor is entered strictly below ``floor_z`` and a box
strictly inside its faces, each by more than :data:`TOUCH_TOL_M`, so a base standing on ``floor_z = 0`` is clear.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any, Protocol

from robokin.errors import ConfigError
from robokin.model.yaml_check import line_of as yaml_line_of
from robokin.model.yaml_check import show

WORKSPACE_KEYS = ("frame", "floor_z", "keep_out")
BOX_KEYS = ("name", "min", "max")
TOUCH_TOL_M = 1e-6
"""How far (m) a link may reach past the floor or into a box before it counts: touching is not entering."""

LineOf = Callable[[Any, Any], "int | None"]


class WorkspaceFrame(str, Enum):
    """The frame a ``workspace:`` block is written in."""

    BASE = "base"    # the DH chain's frame 0 (the config's ``base:`` places it in the world)
    WORLD = "world"  # the frame targets are given in and FK reports (``base:`` applied)


class LengthUnitLike(Protocol):
    """A config's length unit as :class:`robokin.model.units.LengthUnit` gives it: its name and metres per unit."""

    @property
    def value(self) -> str: ...

    @property
    def to_si(self) -> float: ...


def _digits(unit: LengthUnitLike) -> int:
    """Decimals that show 0.1 mm in ``unit``: 1 for mm, 2 for cm, 4 for m."""
    return max(0, round(math.log10(unit.to_si / 1e-4)))


def fmt_length(v_m: float, unit: LengthUnitLike) -> str:
    """A length (m) in ``unit`` at 0.1 mm resolution, with the unit: ``-12.0 mm``, ``0.0350 m``."""
    return f"{v_m / unit.to_si + 0.0:.{_digits(unit)}f} {unit.value}"


def fmt_point(p_m: tuple[float, ...], unit: LengthUnitLike) -> str:
    """A point (m) in ``unit`` at 0.1 mm resolution: ``(200.0, 0.0, 65.5) mm``."""
    d = _digits(unit)
    return "(" + ", ".join(f"{v / unit.to_si + 0.0:.{d}f}" for v in p_m) + f") {unit.value}"


def fmt_config(v_m: float, unit: LengthUnitLike) -> str:
    """A configured length (m) as the config writes it (``150``, ``-40.5``), without the unit."""
    return f"{round(v_m / unit.to_si, 9) + 0.0:g}"


@dataclass(frozen=True)
class Box:
    """An axis-aligned keep-out box in the workspace's frame: corners ``min_m`` < ``max_m`` on every axis (m)."""

    name: str
    min_m: tuple[float, float, float]
    max_m: tuple[float, float, float]

    @property
    def centre_m(self) -> tuple[float, float, float]:
        return tuple((a + b) / 2 for a, b in zip(self.min_m, self.max_m))  # type: ignore[return-value]

    @property
    def size_m(self) -> tuple[float, float, float]:
        return tuple(b - a for a, b in zip(self.min_m, self.max_m))  # type: ignore[return-value]

    def describe(self, unit: LengthUnitLike) -> str:
        """``keep-out box 'camera' (min [150, -40, 0], max [250, 40, 120] mm)``."""
        lo = ", ".join(fmt_config(v, unit) for v in self.min_m)
        hi = ", ".join(fmt_config(v, unit) for v in self.max_m)
        return f"keep-out box {self.name!r} (min [{lo}], max [{hi}] {unit.value})"


@dataclass(frozen=True)
class Workspace:
    """Where the arm may be, in ``frame``: above ``floor_z_m`` (None: no floor) and outside every box."""

    floor_z_m: float | None = None
    keep_out: tuple[Box, ...] = ()
    frame: WorkspaceFrame = WorkspaceFrame.BASE

    @property
    def empty(self) -> bool:
        """True when nothing is forbidden (no floor, no box): every check passes."""
        return self.floor_z_m is None and not self.keep_out

    def describe_floor(self, unit: LengthUnitLike) -> str:
        """``floor z = 0 mm`` (the obstacle as a message names it)."""
        return f"floor (z = {fmt_config(self.floor_z_m or 0.0, unit)} {unit.value})"

    def describe(self, unit: LengthUnitLike) -> list[str]:
        """One line per obstacle, for ``robokin check``; ``["none"]`` when empty."""
        lines = [] if self.floor_z_m is None else [self.describe_floor(unit)]
        return lines + [b.describe(unit) for b in self.keep_out] or ["none"]

    def as_dict(self, unit: LengthUnitLike) -> dict[str, Any]:
        """The block as ``robokin check --json`` shows it (config units), the YAML's own keys."""
        def out(v: float) -> float:
            return round(v / unit.to_si, 9) + 0.0
        return {"frame": self.frame.value, "floor_z": None if self.floor_z_m is None else out(self.floor_z_m),
                "keep_out": [{"name": b.name, "min": [out(v) for v in b.min_m], "max": [out(v) for v in b.max_m]}
                             for b in self.keep_out]}


class _Reader:
    """Checks one ``workspace:`` block; every error names the file, the line, the key path and the value."""

    def __init__(self, unit: LengthUnitLike, path: str | None, line_of: LineOf,
                 base_origin_world_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.unit, self.path, self.line_of = unit, path, line_of
        self.base_origin_world_m = base_origin_world_m
        self.origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the base origin in the block's frame

    def fail(self, key: str, message: str, line: int | None) -> ConfigError:
        return ConfigError(message, path=self.path, key=key, line=line)

    def mapping(self, raw: Any, key: str, line: int | None, allowed: tuple[str, ...], what: str) -> dict:
        if not isinstance(raw, dict):
            raise self.fail(key, f"expected a mapping ({what}), got {show(raw)}", line)
        for k in raw:
            if k not in allowed:
                close = difflib.get_close_matches(str(k), allowed, n=1, cutoff=0.6)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise self.fail(f"{key}.{k}", f"unknown key {k!r}; {hint}valid keys: {', '.join(allowed)}",
                                self.line_of(raw, k))
        return raw

    def length(self, raw: Any, key: str, line: int | None) -> float:
        """A finite number in config units → m."""
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise self.fail(key, f"expected a number ({self.unit.value}), got {show(raw)}", line)
        if not math.isfinite(raw):
            raise self.fail(key, f"expected a finite number ({self.unit.value}), got {raw!r}", line)
        return float(raw) * self.unit.to_si

    def point(self, raw: Any, key: str, line: int | None) -> tuple[float, float, float]:
        if not isinstance(raw, list) or len(raw) != 3:
            raise self.fail(key, f"expected a list of 3 numbers [x, y, z] ({self.unit.value}), got {show(raw)}",
                            line)
        x, y, z = (self.length(v, f"{key}[{i}]", self.line_of(raw, i) or line) for i, v in enumerate(raw))
        return x, y, z

    def box(self, raw: Any, key: str, line: int | None) -> Box:
        m = self.mapping(raw, key, line, BOX_KEYS, "{name: NAME, min: [x, y, z], max: [x, y, z]}")
        for required in BOX_KEYS:
            if required not in m:
                raise self.fail(f"{key}.{required}", "missing; a keep-out box needs a name, min: [x, y, z] and "
                                                     f"max: [x, y, z] ({self.unit.value}, base frame)", line)
        name = m["name"]
        if not isinstance(name, str) or not name.strip():
            raise self.fail(f"{key}.name", f"expected a non-empty text, got {show(name)}", self.line_of(m, "name"))
        lo = self.point(m["min"], f"{key}.min", self.line_of(m, "min"))
        hi = self.point(m["max"], f"{key}.max", self.line_of(m, "max"))
        for axis, a, b in zip("xyz", lo, hi):
            if not a < b:
                raise self.fail(f"{key}.min", f"box {name.strip()!r}: min {axis} = {fmt_config(a, self.unit)} is not "
                                              f"below max {axis} = {fmt_config(b, self.unit)}; a box needs min < "
                                              "max on every axis", self.line_of(m, "min"))
        if all(a + TOUCH_TOL_M < o < b - TOUCH_TOL_M for a, b, o in zip(lo, hi, self.origin_m)):
            where = ", ".join(fmt_config(v, self.unit) for v in self.origin_m)
            raise self.fail(key, f"box {name.strip()!r} contains the base origin ({where}), where the arm is "
                                 "mounted: every pose would enter it", line)
        return Box(name=name.strip(), min_m=lo, max_m=hi)

    def frame(self, m: dict) -> WorkspaceFrame:
        raw = m.get("frame", WorkspaceFrame.BASE.value)
        try:
            return WorkspaceFrame(raw)
        except ValueError:
            choices = ", ".join(f.value for f in WorkspaceFrame)
            raise self.fail("workspace.frame", f"expected one of {choices}, got {show(raw)}",
                            self.line_of(m, "frame")) from None

    def workspace(self, raw: Any, line: int | None) -> Workspace:
        m = self.mapping(raw, "workspace", line, WORKSPACE_KEYS,
                         "floor_z: Z and/or keep_out: a list of boxes, in config units; frame: base or world")
        frame = self.frame(m)
        self.origin_m = self.base_origin_world_m if frame is WorkspaceFrame.WORLD else (0.0, 0.0, 0.0)
        floor = None
        if m.get("floor_z") is not None:
            floor = self.length(m["floor_z"], "workspace.floor_z", self.line_of(m, "floor_z"))
            z0 = self.origin_m[2]
            if floor > z0 + TOUCH_TOL_M:
                raise self.fail("workspace.floor_z", f"{fmt_config(floor, self.unit)} {self.unit.value} is above "
                                                     f"the base origin (z = {fmt_config(z0, self.unit)}, where the "
                                                     "arm is mounted); the floor is the plane it stands on, at or "
                                                     f"below the base origin in the {frame.value} frame",
                                self.line_of(m, "floor_z"))
        boxes: list[Box] = []
        raw_boxes = m.get("keep_out")
        if raw_boxes is not None:
            if not isinstance(raw_boxes, list):
                raise self.fail("workspace.keep_out", "expected a list of boxes ({name, min: [x, y, z], "
                                                      f"max: [x, y, z]}}), got {show(raw_boxes)}",
                                self.line_of(m, "keep_out"))
            seen: dict[str, int] = {}
            for i, raw_box in enumerate(raw_boxes):
                key = f"workspace.keep_out[{i}]"
                b = self.box(raw_box, key, self.line_of(raw_boxes, i))
                if b.name in seen:
                    raise self.fail(f"{key}.name", f"duplicate box name {b.name!r} (also "
                                                   f"workspace.keep_out[{seen[b.name]}])",
                                    self.line_of(raw_box, "name"))
                seen[b.name] = i
                boxes.append(b)
        return Workspace(floor_z_m=floor, keep_out=tuple(boxes), frame=frame)


def parse_workspace(raw: Any, *, length_unit: LengthUnitLike, path: str | None = None, line: int | None = None,
                    line_of: LineOf | None = None,
                    base_origin_world_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Workspace | None:
    """The config's ``workspace:`` value (as :func:`robokin.model.yaml_lines.load_with_lines` parsed it) → a
    :class:`Workspace` in m, or None when absent (``raw`` None).

    ``length_unit``: the config's (``spec.length_unit``); ``path``: the file, for messages; ``line``: the line
    of the ``workspace:`` key; ``line_of(container, key)``: the line of an item (default: the ``lines`` maps
    :mod:`robokin.model.yaml_lines` attaches). Raises :class:`~robokin.errors.ConfigError` naming file, line, key path
    (``workspace.keep_out[0].min``) and value. ``base_origin_world_m``: where the config's ``base:`` puts frame 0
    in the world (m), the mounting point a ``frame: world`` block is checked against.
    """
    if raw is None:
        return None
    return _Reader(length_unit, path, line_of or yaml_line_of, base_origin_world_m).workspace(raw, line)
