"""Arm configs: YAML files of DH parameters → :class:`robokin.model.spec.ArmSpec` in SI units.

Every problem is reported as a :class:`robokin.errors.ConfigError` that names the file, the line, the
key path (``joints[2].alpha``), the bad value and what was expected. The accepted keys are listed in
the ``*_KEYS`` tables below; anything else is refused with a "did you mean".
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from robokin.errors import ConfigError
from robokin.model.spec import (
    DIRECTION_MIN_MOVE_M,
    DIRECTION_MIN_MOVE_RAD,
    ArmSpec,
    BusSpec,
    CalibrationPose,
    CalibrationSpec,
    Convention,
    JointSpec,
    JointType,
    ServoSpec,
    SkinSpec,
)
from robokin.model.transforms import pose_from_xyz_rpy
from robokin.model.units import AngleUnit, LengthUnit
from robokin.model.workspace import parse_workspace
from robokin.model.yaml_check import (
    YamlContext,
    as_enum,
    as_integer,
    as_mapping,
    as_number,
    as_string,
    as_vector,
    check_keys,
    line_of,
    show,
)
from robokin.model.yaml_lines import LineList, load_with_lines

TOP_KEYS = ("name", "description", "source", "calibrated", "units", "convention", "base", "tool", "joints", "bus",
            "calibration", "skin", "workspace")
UNITS_KEYS = ("length", "angle")
FRAME_KEYS = ("xyz", "rpy")
JOINT_KEYS = ("name", "type", "a", "alpha", "d", "theta", "limits", "servo", "max_velocity",
              "max_acceleration", "source")
SERVO_KEYS = ("id", "model", "zero_tick", "direction", "gear_ratio", "travel_per_rev")
BUS_KEYS = ("port", "baudrate", "protocol")
CALIBRATED_KEYS = ("date", "file", "samples", "fit", "rms_before", "rms_after")  # written by calibrate-kinematics
CALIBRATION_KEYS = ("file", "poses")
POSE_KEYS = ("name", "joints", "say")
SKIN_KEYS = ("radius", "bulge", "mesh")
MESH_SUFFIXES = (".stl", ".obj")

_BAUDRATES = (9600, 38_400, 57600, 76_800, 115200, 128_000, 250_000, 500_000, 1_000_000, 2_000_000, 3_000_000,
              4_000_000, 4_500_000)
"""Dynamixel's and Feetech's rates (which the servos accept is checked when a bus opens)."""


def _frame(ctx: YamlContext, raw: Any, key: str, line: int | None, m_per: float, rad_per: float) -> np.ndarray:
    if raw is None:
        return np.eye(4)
    mapping = as_mapping(ctx, raw, key, line)
    check_keys(ctx, mapping, FRAME_KEYS, key)
    xyz = [0.0, 0.0, 0.0]
    rpy = [0.0, 0.0, 0.0]
    if "xyz" in mapping:
        xyz = as_vector(ctx, mapping["xyz"], f"{key}.xyz", line_of(mapping, "xyz"), 3)
    if "rpy" in mapping:
        rpy = as_vector(ctx, mapping["rpy"], f"{key}.rpy", line_of(mapping, "rpy"), 3)
    return pose_from_xyz_rpy(np.array(xyz) * m_per, np.array(rpy) * rad_per)


def _servo(ctx: YamlContext, raw: Any, key: str, line: int | None, m_per: float) -> ServoSpec:
    mapping = as_mapping(ctx, raw, key, line)
    check_keys(ctx, mapping, SERVO_KEYS, key)
    for required in ("id", "model"):
        if required not in mapping:
            raise ctx.fail(f"{key}.{required}", "missing; a servo needs an id (0-252) and a model "
                                                 "(e.g. XM430-W350)", mapping.line)
    servo_id = as_integer(ctx, mapping["id"], f"{key}.id", line_of(mapping, "id"), 0, 252)
    model = as_string(ctx, mapping["model"], f"{key}.model", line_of(mapping, "model")).strip()
    zero_tick = None
    if "zero_tick" in mapping:
        zero_tick = as_integer(ctx, mapping["zero_tick"], f"{key}.zero_tick", line_of(mapping, "zero_tick"),
                             -(2**31), 2**31 - 1)
    direction = 1
    if "direction" in mapping:
        direction = mapping["direction"]
        if isinstance(direction, bool) or direction not in (1, -1):
            raise ctx.fail(f"{key}.direction", f"expected 1 or -1, got {show(direction)}",
                           line_of(mapping, "direction"))
    gear = 1.0
    if "gear_ratio" in mapping:
        gear = as_number(ctx, mapping["gear_ratio"], f"{key}.gear_ratio", line_of(mapping, "gear_ratio"))
        if gear <= 0:
            raise ctx.fail(f"{key}.gear_ratio", f"expected a positive number, got {gear:g}",
                           line_of(mapping, "gear_ratio"))
    travel = None
    if "travel_per_rev" in mapping:
        travel = as_number(ctx, mapping["travel_per_rev"], f"{key}.travel_per_rev",
                         line_of(mapping, "travel_per_rev")) * m_per
        if travel <= 0:
            raise ctx.fail(f"{key}.travel_per_rev", "expected a positive length per servo turn, "
                                                    f"got {mapping['travel_per_rev']!r}",
                           line_of(mapping, "travel_per_rev"))
    return ServoSpec(id=servo_id, model=model, zero_tick=zero_tick, direction=int(direction),
                     gear_ratio=gear, travel_per_rev_m=travel)


def _joint(ctx: YamlContext, raw: Any, index: int, line: int | None, m_per: float, rad_per: float) -> JointSpec:
    key = f"joints[{index}]"
    mapping = as_mapping(ctx, raw, key, line)
    check_keys(ctx, mapping, JOINT_KEYS, key)

    def get(name: str, default: Any = None, required: bool = False) -> Any:
        if name not in mapping:
            if required:
                raise ctx.fail(f"{key}.{name}", "missing (required)", mapping.line)
            return default
        return mapping[name]

    def num(name: str, factor: float) -> float:
        if name not in mapping:
            return 0.0
        return as_number(ctx, mapping[name], f"{key}.{name}", line_of(mapping, name)) * factor

    name = as_string(ctx, get("name", required=True), f"{key}.name", line_of(mapping, "name")).strip()
    jtype = as_enum(ctx, JointType, get("type", required=True), f"{key}.type", line_of(mapping, "type"))
    value_factor = rad_per if jtype is JointType.REVOLUTE else m_per
    unit = "angle" if jtype is JointType.REVOLUTE else "length"
    raw_limits = get("limits", required=True)
    lo, hi = as_vector(ctx, raw_limits, f"{key}.limits", line_of(mapping, "limits"), 2)
    if not lo < hi:
        raise ctx.fail(f"{key}.limits", f"expected [lower, upper] with lower < upper, got [{lo:g}, {hi:g}]",
                       line_of(mapping, "limits"))
    servo = None
    if get("servo") is not None:
        servo = _servo(ctx, mapping["servo"], f"{key}.servo", line_of(mapping, "servo"), m_per)
    limits_out = {}
    for lim in ("max_velocity", "max_acceleration"):
        if lim in mapping:
            v = as_number(ctx, mapping[lim], f"{key}.{lim}", line_of(mapping, lim))
            if v <= 0:
                raise ctx.fail(f"{key}.{lim}", f"expected a positive number ({unit} units per second"
                                               f"{'' if lim == 'max_velocity' else ' squared'}), got {v:g}",
                               line_of(mapping, lim))
            limits_out[lim] = v * value_factor
    return JointSpec(
        name=name, type=jtype, a_m=num("a", m_per), alpha_rad=num("alpha", rad_per), d_m=num("d", m_per),
        theta_rad=num("theta", rad_per), limits=(lo * value_factor, hi * value_factor), servo=servo,
        max_velocity=limits_out.get("max_velocity"), max_acceleration=limits_out.get("max_acceleration"))


def _bus(ctx: YamlContext, raw: Any, line: int | None) -> BusSpec:
    if raw is None:
        return BusSpec()
    mapping = as_mapping(ctx, raw, "bus", line)
    check_keys(ctx, mapping, BUS_KEYS, "bus")
    port = None
    if "port" in mapping:
        port = as_string(ctx, mapping["port"], "bus.port", line_of(mapping, "port"))
    baud = None
    if "baudrate" in mapping:
        baud = mapping["baudrate"]
        if isinstance(baud, bool) or baud not in _BAUDRATES:
            raise ctx.fail("bus.baudrate", f"expected one of {', '.join(map(str, _BAUDRATES))}, "
                                           f"got {show(baud)}", line_of(mapping, "baudrate"))
    protocol = None
    if "protocol" in mapping:
        protocol = mapping["protocol"]
        if isinstance(protocol, bool) or protocol not in (1, 2, 1.0, 2.0):
            raise ctx.fail("bus.protocol", f"expected 1 or 2, got {show(protocol)}",
                           line_of(mapping, "protocol"))
        protocol = int(protocol)
    return BusSpec(port=port, baudrate=baud, protocol=protocol)


def _calibrated(ctx: YamlContext, raw: Any, line: int | None) -> None:
    """The note ``robokin calibrate-kinematics`` leaves; checked, not used by the kinematics."""
    if raw is None:
        return
    mapping = as_mapping(ctx, raw, "calibrated", line)
    check_keys(ctx, mapping, CALIBRATED_KEYS, "calibrated")
    for key in ("rms_before", "rms_after"):
        if key in mapping and as_number(ctx, mapping[key], f"calibrated.{key}", line_of(mapping, key)) < 0:
            raise ctx.fail(f"calibrated.{key}", f"expected a length >= 0, got {mapping[key]!r}",
                           line_of(mapping, key))


def _pose(ctx: YamlContext, raw: Any, key: str, line: int | None, joints: tuple[JointSpec, ...], m_per: float,
          rad_per: float) -> CalibrationPose:
    pose = as_mapping(ctx, raw, key, line)
    check_keys(ctx, pose, POSE_KEYS, key)
    for required in ("name", "joints"):
        if required not in pose:
            raise ctx.fail(f"{key}.{required}", "missing; a pose needs a name and joints (one value per joint, "
                                                "config units)", pose.line)
    name = as_string(ctx, pose["name"], f"{key}.name", line_of(pose, "name")).strip()
    values = as_vector(ctx, pose["joints"], f"{key}.joints", line_of(pose, "joints"), len(joints))
    q = []
    for i, (v, j) in enumerate(zip(values, joints)):
        f = rad_per if j.is_revolute else m_per
        lo, hi = j.limits
        if not lo - 1e-12 <= v * f <= hi + 1e-12:
            raise ctx.fail(f"{key}.joints[{i}]", f"{j.name} = {v:g} is outside its limits [{lo / f:g}, {hi / f:g}]",
                           line_of(pose, "joints"))
        q.append(v * f)
    say = "" if pose.get("say") is None else as_string(ctx, pose["say"], f"{key}.say", line_of(pose, "say"))
    return CalibrationPose(name=name, joints=tuple(q), say=say.strip())


def _calibration(ctx: YamlContext, raw: Any, line: int | None, joints: tuple[JointSpec, ...], raw_joints: list,
                 m_per: float, rad_per: float) -> CalibrationSpec:
    """The ``calibration:`` block: ``file`` (relative to the config) and ``poses`` (first: zeros; second, if
    declared: directions, so it must move every joint that does not declare ``servo.direction``)."""
    if raw is None:
        return CalibrationSpec()
    mapping = as_mapping(ctx, raw, "calibration", line)
    check_keys(ctx, mapping, CALIBRATION_KEYS, "calibration")
    file = None
    if mapping.get("file") is not None:
        file = as_string(ctx, mapping["file"], "calibration.file", line_of(mapping, "file")).strip()
        if ctx.path and not Path(file).is_absolute():
            file = str(Path(ctx.path).parent / file)
    raw_poses = mapping.get("poses")
    if raw_poses is None:
        return CalibrationSpec(file=file)
    if not isinstance(raw_poses, list) or not 1 <= len(raw_poses) <= 2:
        raise ctx.fail("calibration.poses", "expected a list of 1 or 2 poses ({name, joints, say}; the first "
                                            f"sets the zeros, the second the directions), got {show(raw_poses)}",
                       line_of(mapping, "poses"))
    poses: list[CalibrationPose] = []
    for k, raw_pose in enumerate(raw_poses):
        pose = _pose(ctx, raw_pose, f"calibration.poses[{k}]", line_of(raw_poses, k), joints, m_per, rad_per)
        if any(p.name == pose.name for p in poses):
            raise ctx.fail(f"calibration.poses[{k}].name", f"duplicate pose name {pose.name!r}",
                           line_of(raw_pose, "name"))
        poses.append(pose)
    if len(poses) == 2:
        for i, j in enumerate(joints):
            declared = isinstance(raw_joints[i].get("servo"), dict) and "direction" in raw_joints[i]["servo"]
            need = DIRECTION_MIN_MOVE_RAD if j.is_revolute else DIRECTION_MIN_MOVE_M
            moved = abs(poses[1].joints[i] - poses[0].joints[i])
            if j.servo is not None and not declared and moved < 2 * need:
                f = rad_per if j.is_revolute else m_per
                raise ctx.fail("calibration.poses[1].joints", f"{j.name} moves {moved / f:g} from pose "
                                                              f"{poses[0].name!r}; the direction pose must move "
                                                              f"every joint at least {2 * need / f:g}, or declare "
                                                              f"joints[{i}].servo.direction",
                               line_of(raw_poses[1], "joints"))
    return CalibrationSpec(file=file, poses=tuple(poses))


def _skin(ctx: YamlContext, raw: Any, line: int | None, m_per: float) -> SkinSpec | None:
    """``skin: {radius: R, bulge: B, mesh: FILE}``, every key optional; FILE relative to the config's folder."""
    if raw is None:
        return None
    mapping = as_mapping(ctx, raw, "skin", line)
    check_keys(ctx, mapping, SKIN_KEYS, "skin")
    radius = None
    if "radius" in mapping:
        radius = as_number(ctx, mapping["radius"], "skin.radius", line_of(mapping, "radius"))
        if radius <= 0:
            raise ctx.fail("skin.radius", f"expected a positive length, got {radius:g}", line_of(mapping, "radius"))
        radius *= m_per
    bulge = 0.15
    if "bulge" in mapping:
        bulge = as_number(ctx, mapping["bulge"], "skin.bulge", line_of(mapping, "bulge"))
        if not 0 <= bulge <= 2:
            raise ctx.fail("skin.bulge", f"expected a number from 0 to 2 (the swell at a full bend), got {bulge:g}",
                           line_of(mapping, "bulge"))
    mesh = None
    if "mesh" in mapping:
        text = as_string(ctx, mapping["mesh"], "skin.mesh", line_of(mapping, "mesh")).strip()
        p = Path(text)
        if not p.is_absolute() and ctx.path:
            p = Path(ctx.path).parent / p
        if p.suffix.lower() not in MESH_SUFFIXES:
            raise ctx.fail("skin.mesh", f"{text!r}: expected an STL or OBJ file ({', '.join(MESH_SUFFIXES)})",
                           line_of(mapping, "mesh"))
        if not p.is_file():
            raise ctx.fail("skin.mesh", f"{text!r}: no such file ({p})", line_of(mapping, "mesh"))
        mesh = str(p)
    return SkinSpec(radius_m=radius, bulge=bulge, mesh_path=mesh)


def parse_arm(data: Any, path: str | None = None) -> ArmSpec:
    """Validate a parsed YAML document (as from :func:`robokin.model.yaml_lines.load_with_lines`) into a spec."""
    ctx = YamlContext(path)
    top = as_mapping(ctx, data, "", getattr(data, "line", 1))
    check_keys(ctx, top, TOP_KEYS, "")
    for required in ("name", "joints"):
        if required not in top:
            raise ctx.fail(required, "missing (required); a config needs at least 'name' and 'joints'", 1)
    name = as_string(ctx, top["name"], "name", line_of(top, "name")).strip()

    length_unit, angle_unit = LengthUnit.M, AngleUnit.DEG
    if top.get("units") is not None:
        units = as_mapping(ctx, top["units"], "units", line_of(top, "units"))
        check_keys(ctx, units, UNITS_KEYS, "units")
        if "length" in units:
            length_unit = as_enum(ctx, LengthUnit, units["length"], "units.length", line_of(units, "length"))
        if "angle" in units:
            angle_unit = as_enum(ctx, AngleUnit, units["angle"], "units.angle", line_of(units, "angle"))
    m_per, rad_per = length_unit.to_si, angle_unit.to_si

    convention = Convention.STANDARD
    if "convention" in top:
        convention = as_enum(ctx, Convention, top["convention"], "convention", line_of(top, "convention"))

    raw_joints = top["joints"]
    if not isinstance(raw_joints, list) or not raw_joints:
        raise ctx.fail("joints", f"expected a non-empty list of joints, got {show(raw_joints)}",
                       line_of(top, "joints"))
    joints = tuple(_joint(ctx, j, i, line_of(raw_joints, i), m_per, rad_per)
                   for i, j in enumerate(raw_joints))

    seen_names: dict[str, int] = {}
    seen_ids: dict[int, int] = {}
    for i, joint in enumerate(joints):
        if joint.name in seen_names:
            raise ctx.fail(f"joints[{i}].name", f"duplicate joint name {joint.name!r} "
                                                f"(also joints[{seen_names[joint.name]}])",
                           line_of(raw_joints[i], "name"))
        seen_names[joint.name] = i
        if joint.servo is not None:
            if joint.servo.id in seen_ids:
                raise ctx.fail(f"joints[{i}].servo.id", f"duplicate servo id {joint.servo.id} "
                                                        f"(also joints[{seen_ids[joint.servo.id]}])",
                               line_of(raw_joints[i], "servo"))
            seen_ids[joint.servo.id] = i

    T_world_base = _frame(ctx, top.get("base"), "base", line_of(top, "base"), m_per, rad_per)
    T_flange_tool = _frame(ctx, top.get("tool"), "tool", line_of(top, "tool"), m_per, rad_per)
    bus = _bus(ctx, top.get("bus"), line_of(top, "bus"))
    skin = _skin(ctx, top.get("skin"), line_of(top, "skin"), m_per)
    workspace = parse_workspace(top.get("workspace"), length_unit=length_unit, path=path,
                                line=line_of(top, "workspace"),
                                base_origin_world_m=tuple(float(v) for v in np.asarray(T_world_base)[:3, 3]))
    _calibrated(ctx, top.get("calibrated"), line_of(top, "calibrated"))
    calibration = _calibration(ctx, top.get("calibration"), line_of(top, "calibration"), joints, raw_joints,
                               m_per, rad_per)
    source = top.get("source")
    description = top.get("description")
    return ArmSpec(name=name, convention=convention, joints=joints, T_world_base=T_world_base,
                   T_flange_tool=T_flange_tool, length_unit=length_unit, angle_unit=angle_unit, bus=bus,
                   source=_source_text(source),
                   description=None if description is None else str(description), path=path,
                   calibration=calibration, skin=skin, workspace=workspace)


def parse_arm_text(text: str, path: str | None = None) -> ArmSpec:
    """Parse YAML text into an :class:`ArmSpec`; YAML syntax errors become :class:`ConfigError` with a line."""
    try:
        data = load_with_lines(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        line = mark.line + 1 if mark is not None else None
        raise ConfigError(f"YAML syntax error: {problem}", path=path, line=line) from None
    if data is None:
        raise ConfigError("the file is empty; a config needs at least 'name' and 'joints'", path=path)
    return parse_arm(data, path)


def _source_text(source: object) -> str | None:
    """The config's ``source:`` as one readable line: a string as it stands; a mapping (as ``robokin
    import-urdf`` writes: file, sha256, repo, commit, path, base, tip, …) as ``key: value; …`` in its order."""
    if source is None:
        return None
    if isinstance(source, dict):
        return "; ".join(f"{k}: {v}" for k, v in source.items() if k != "lines")
    return str(source)


def load_arm_spec(path: str | Path) -> ArmSpec:
    """Read and validate the arm config at ``path``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("no such file", path=str(path)) from None
    except IsADirectoryError:
        raise ConfigError("is a directory, not a config file", path=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", path=str(path)) from None
    return parse_arm_text(text, str(path))


__all__ = ["LineList", "load_arm_spec", "parse_arm", "parse_arm_text"]
