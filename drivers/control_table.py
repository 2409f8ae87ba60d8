"""Dynamixel control tables as plain data: register → address, size, signedness, access, area, default, range,
unit.

Sources. Addresses and sizes of the Protocol 2.0 models come from the model files that ROBOTIS ships in
``dynamixel_easy_sdk/control_table`` (installed with dynamixel-sdk ≥ 4.1), read at import time rather than
retyped. Everything those files lack — access (R/RW), EEPROM vs RAM, initial value, valid range, unit — and
the Protocol 1.0 AX tables are from the ROBOTIS e-manual control-table pages (X series: XM430-W350,
XM430-W210, XM540-W270, XL430-W250, XL330-M288, XL330-M077, XC430-W150; MX-28/64/106 (2.0); AX-12A, AX-18A).
Where a model's initial value differs from the X-series default it is listed in that model's overrides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

from drivers.errors import RegisterError


class Register(str, Enum):
    """Control-table items by name (``Register.GOAL_POSITION.value == "goal_position"``)."""

    MODEL_NUMBER = "model_number"
    MODEL_INFORMATION = "model_information"
    FIRMWARE_VERSION = "firmware_version"
    ID = "id"
    BAUD_RATE = "baud_rate"
    RETURN_DELAY_TIME = "return_delay_time"
    DRIVE_MODE = "drive_mode"
    OPERATING_MODE = "operating_mode"
    SECONDARY_ID = "secondary_id"
    PROTOCOL_TYPE = "protocol_type"
    HOMING_OFFSET = "homing_offset"
    MOVING_THRESHOLD = "moving_threshold"
    TEMPERATURE_LIMIT = "temperature_limit"
    MAX_VOLTAGE_LIMIT = "max_voltage_limit"
    MIN_VOLTAGE_LIMIT = "min_voltage_limit"
    PWM_LIMIT = "pwm_limit"
    CURRENT_LIMIT = "current_limit"
    VELOCITY_LIMIT = "velocity_limit"
    MAX_POSITION_LIMIT = "max_position_limit"
    MIN_POSITION_LIMIT = "min_position_limit"
    SHUTDOWN = "shutdown"
    TORQUE_ENABLE = "torque_enable"
    LED = "led"
    STATUS_RETURN_LEVEL = "status_return_level"
    REGISTERED_INSTRUCTION = "registered_instruction"
    HARDWARE_ERROR_STATUS = "hardware_error_status"
    VELOCITY_I_GAIN = "velocity_i_gain"
    VELOCITY_P_GAIN = "velocity_p_gain"
    POSITION_D_GAIN = "position_d_gain"
    POSITION_I_GAIN = "position_i_gain"
    POSITION_P_GAIN = "position_p_gain"
    FEEDFORWARD_2ND_GAIN = "feedforward_2nd_gain"
    FEEDFORWARD_1ST_GAIN = "feedforward_1st_gain"
    BUS_WATCHDOG = "bus_watchdog"
    GOAL_PWM = "goal_pwm"
    GOAL_CURRENT = "goal_current"
    GOAL_VELOCITY = "goal_velocity"
    PROFILE_ACCELERATION = "profile_acceleration"
    PROFILE_VELOCITY = "profile_velocity"
    GOAL_POSITION = "goal_position"
    REALTIME_TICK = "realtime_tick"
    MOVING = "moving"
    MOVING_STATUS = "moving_status"
    PRESENT_PWM = "present_pwm"
    PRESENT_CURRENT = "present_current"
    PRESENT_LOAD = "present_load"
    PRESENT_VELOCITY = "present_velocity"
    PRESENT_POSITION = "present_position"
    VELOCITY_TRAJECTORY = "velocity_trajectory"
    POSITION_TRAJECTORY = "position_trajectory"
    PRESENT_INPUT_VOLTAGE = "present_input_voltage"
    PRESENT_TEMPERATURE = "present_temperature"
    # Protocol 1.0 (AX) names
    CW_ANGLE_LIMIT = "cw_angle_limit"
    CCW_ANGLE_LIMIT = "ccw_angle_limit"
    MAX_TORQUE = "max_torque"
    ALARM_LED = "alarm_led"
    CW_COMPLIANCE_MARGIN = "cw_compliance_margin"
    CCW_COMPLIANCE_MARGIN = "ccw_compliance_margin"
    CW_COMPLIANCE_SLOPE = "cw_compliance_slope"
    CCW_COMPLIANCE_SLOPE = "ccw_compliance_slope"
    MOVING_SPEED = "moving_speed"
    TORQUE_LIMIT = "torque_limit"
    PRESENT_SPEED = "present_speed"
    PRESENT_VOLTAGE = "present_voltage"
    LOCK = "lock"
    PUNCH = "punch"
    MULTI_TURN_OFFSET = "multi_turn_offset"
    RESOLUTION_DIVIDER = "resolution_divider"
    # Feetech names without a Dynamixel counterpart
    GOAL_TIME = "goal_time"
    PHASE = "phase"

    @classmethod
    def find(cls, name: str | Register) -> Register | None:
        """A register from its name in any common spelling (``Goal Position``, ``goal_position``), or None."""
        if isinstance(name, Register):
            return name
        key = name.strip().lower().replace(" ", "_").replace("-", "_")
        key = {"secondary(shadow)_id": "secondary_id"}.get(key, key)
        try:
            return cls(key)
        except ValueError:
            return None

    @classmethod
    def parse(cls, name: str | Register) -> Register:
        """A register from its name in any common spelling; an unknown name is a :class:`RegisterError` that
        suggests the closest ones."""
        found = cls.find(name)
        if found is None:
            import difflib

            key = str(name).strip().lower().replace(" ", "_").replace("-", "_")
            close = difflib.get_close_matches(key, [r.value for r in cls], n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else \
                " (the registers are listed in 'robokin servo --help')"
            raise RegisterError(f"unknown register {name!r}{hint}")
        return found


class Access(str, Enum):
    READ = "R"
    READ_WRITE = "RW"


class Area(str, Enum):
    EEPROM = "EEPROM"
    RAM = "RAM"


@dataclass(frozen=True)
class RegisterSpec:
    """One control-table item. ``unit_si`` converts a raw value to SI (``si = raw · unit_si``) where the
    item has a physical unit (``unit`` names it); ``low``/``high`` bound what a write may store. Bounds that
    depend on other registers (Goal Position within the position limits) are checked by the servo itself."""

    register: Register
    address: int
    size: int
    access: Access
    area: Area
    default: int = 0
    low: int = 0
    high: int = 0
    signed: bool = False
    unit: str = ""
    unit_si: float = 1.0

    @property
    def writable(self) -> bool:
        return self.access is Access.READ_WRITE


@dataclass(frozen=True)
class ModelSpec:
    """A servo model: number, protocol, position resolution and its control table."""

    name: str
    number: int
    protocol: int
    ticks_per_rev: float
    center_tick: int
    max_tick: int
    registers: dict[Register, RegisterSpec] = field(repr=False)
    operating_modes: tuple[int, ...] = (3,)
    source: str = ""
    position_mode: int = 3
    """The Operating Mode value of position control within one turn (Dynamixel 3, Feetech 0)."""
    homing_sign: int = 1
    """How Homing Offset enters Present Position: Present = Actual + homing_sign · Offset (Dynamixel +1,
    Feetech −1)."""

    def reg(self, register: Register | str) -> RegisterSpec:
        """The spec of ``register`` on this model; a :class:`RegisterError` lists what the model has."""
        r = Register.parse(register)
        try:
            return self.registers[r]
        except KeyError:
            names = ", ".join(sorted(x.value for x in self.registers))
            raise RegisterError(f"{self.name} has no register {r.value!r}; it has: {names}") from None

    def has(self, register: Register | str) -> bool:
        return Register.parse(register) in self.registers

    def at_address(self, address: int) -> RegisterSpec | None:
        for spec in self.registers.values():
            if spec.address == address:
                return spec
        return None

    @property
    def rad_per_tick(self) -> float:
        return 2 * math.pi / self.ticks_per_rev


# ------------------------------------------------------------------------------------------------ X series
_RPM = 2 * math.pi / 60.0
_X_UNITS = {  # register: (unit, SI per raw)
    Register.HOMING_OFFSET: ("rad", 2 * math.pi / 4096),
    Register.MOVING_THRESHOLD: ("rad/s", 0.229 * _RPM),
    Register.TEMPERATURE_LIMIT: ("degC", 1.0),
    Register.MAX_VOLTAGE_LIMIT: ("V", 0.1),
    Register.MIN_VOLTAGE_LIMIT: ("V", 0.1),
    Register.PWM_LIMIT: ("%", 0.113),
    Register.CURRENT_LIMIT: ("A", 2.69e-3),
    Register.VELOCITY_LIMIT: ("rad/s", 0.229 * _RPM),
    Register.MAX_POSITION_LIMIT: ("rad", 2 * math.pi / 4096),
    Register.MIN_POSITION_LIMIT: ("rad", 2 * math.pi / 4096),
    Register.RETURN_DELAY_TIME: ("s", 2e-6),
    Register.GOAL_PWM: ("%", 0.113),
    Register.GOAL_CURRENT: ("A", 2.69e-3),
    Register.GOAL_VELOCITY: ("rad/s", 0.229 * _RPM),
    Register.PROFILE_ACCELERATION: ("rad/s^2", 214.577 * 2 * math.pi / 3600.0),
    Register.PROFILE_VELOCITY: ("rad/s", 0.229 * _RPM),
    Register.GOAL_POSITION: ("rad", 2 * math.pi / 4096),
    Register.REALTIME_TICK: ("s", 1e-3),
    Register.PRESENT_PWM: ("%", 0.113),
    Register.PRESENT_CURRENT: ("A", 2.69e-3),
    Register.PRESENT_LOAD: ("%", 0.1),
    Register.PRESENT_VELOCITY: ("rad/s", 0.229 * _RPM),
    Register.PRESENT_POSITION: ("rad", 2 * math.pi / 4096),
    Register.VELOCITY_TRAJECTORY: ("rad/s", 0.229 * _RPM),
    Register.POSITION_TRAJECTORY: ("rad", 2 * math.pi / 4096),
    Register.PRESENT_INPUT_VOLTAGE: ("V", 0.1),
    Register.PRESENT_TEMPERATURE: ("degC", 1.0),
}

# register: (access, area, default, low, high, signed) — X-series values from the e-manual (XM430-W350)
_X_META: dict[Register, tuple[Access, Area, int, int, int, bool]] = {
    Register.MODEL_NUMBER: (Access.READ, Area.EEPROM, 0, 0, 65535, False),
    Register.MODEL_INFORMATION: (Access.READ, Area.EEPROM, 0, 0, 2**32 - 1, False),
    Register.FIRMWARE_VERSION: (Access.READ, Area.EEPROM, 46, 0, 255, False),
    Register.ID: (Access.READ_WRITE, Area.EEPROM, 1, 0, 252, False),
    Register.BAUD_RATE: (Access.READ_WRITE, Area.EEPROM, 1, 0, 7, False),
    Register.RETURN_DELAY_TIME: (Access.READ_WRITE, Area.EEPROM, 250, 0, 254, False),
    Register.DRIVE_MODE: (Access.READ_WRITE, Area.EEPROM, 0, 0, 13, False),
    Register.OPERATING_MODE: (Access.READ_WRITE, Area.EEPROM, 3, 0, 16, False),
    Register.SECONDARY_ID: (Access.READ_WRITE, Area.EEPROM, 255, 0, 255, False),
    Register.PROTOCOL_TYPE: (Access.READ_WRITE, Area.EEPROM, 2, 1, 2, False),
    Register.HOMING_OFFSET: (Access.READ_WRITE, Area.EEPROM, 0, -1_044_479, 1_044_479, True),
    Register.MOVING_THRESHOLD: (Access.READ_WRITE, Area.EEPROM, 10, 0, 1023, False),
    Register.TEMPERATURE_LIMIT: (Access.READ_WRITE, Area.EEPROM, 80, 0, 100, False),
    Register.MAX_VOLTAGE_LIMIT: (Access.READ_WRITE, Area.EEPROM, 160, 95, 160, False),
    Register.MIN_VOLTAGE_LIMIT: (Access.READ_WRITE, Area.EEPROM, 95, 95, 160, False),
    Register.PWM_LIMIT: (Access.READ_WRITE, Area.EEPROM, 885, 0, 885, False),
    Register.CURRENT_LIMIT: (Access.READ_WRITE, Area.EEPROM, 1193, 0, 1193, False),
    Register.VELOCITY_LIMIT: (Access.READ_WRITE, Area.EEPROM, 200, 0, 1023, False),
    Register.MAX_POSITION_LIMIT: (Access.READ_WRITE, Area.EEPROM, 4095, 0, 4095, False),
    Register.MIN_POSITION_LIMIT: (Access.READ_WRITE, Area.EEPROM, 0, 0, 4095, False),
    Register.SHUTDOWN: (Access.READ_WRITE, Area.EEPROM, 52, 0, 255, False),
    Register.TORQUE_ENABLE: (Access.READ_WRITE, Area.RAM, 0, 0, 1, False),
    Register.LED: (Access.READ_WRITE, Area.RAM, 0, 0, 1, False),
    Register.STATUS_RETURN_LEVEL: (Access.READ_WRITE, Area.RAM, 2, 0, 2, False),
    Register.REGISTERED_INSTRUCTION: (Access.READ, Area.RAM, 0, 0, 1, False),
    Register.HARDWARE_ERROR_STATUS: (Access.READ, Area.RAM, 0, 0, 255, False),
    Register.VELOCITY_I_GAIN: (Access.READ_WRITE, Area.RAM, 1920, 0, 16383, False),
    Register.VELOCITY_P_GAIN: (Access.READ_WRITE, Area.RAM, 100, 0, 16383, False),
    Register.POSITION_D_GAIN: (Access.READ_WRITE, Area.RAM, 0, 0, 16383, False),
    Register.POSITION_I_GAIN: (Access.READ_WRITE, Area.RAM, 0, 0, 16383, False),
    Register.POSITION_P_GAIN: (Access.READ_WRITE, Area.RAM, 800, 0, 16383, False),
    Register.FEEDFORWARD_2ND_GAIN: (Access.READ_WRITE, Area.RAM, 0, 0, 16383, False),
    Register.FEEDFORWARD_1ST_GAIN: (Access.READ_WRITE, Area.RAM, 0, 0, 16383, False),
    Register.BUS_WATCHDOG: (Access.READ_WRITE, Area.RAM, 0, 0, 127, False),
    Register.GOAL_PWM: (Access.READ_WRITE, Area.RAM, 0, -885, 885, True),
    Register.GOAL_CURRENT: (Access.READ_WRITE, Area.RAM, 0, -1193, 1193, True),
    Register.GOAL_VELOCITY: (Access.READ_WRITE, Area.RAM, 0, -1023, 1023, True),
    Register.PROFILE_ACCELERATION: (Access.READ_WRITE, Area.RAM, 0, 0, 32767, False),
    Register.PROFILE_VELOCITY: (Access.READ_WRITE, Area.RAM, 0, 0, 32767, False),
    Register.GOAL_POSITION: (Access.READ_WRITE, Area.RAM, 0, -1_048_575, 1_048_575, True),
    Register.REALTIME_TICK: (Access.READ, Area.RAM, 0, 0, 32767, False),
    Register.MOVING: (Access.READ, Area.RAM, 0, 0, 1, False),
    Register.MOVING_STATUS: (Access.READ, Area.RAM, 0, 0, 255, False),
    Register.PRESENT_PWM: (Access.READ, Area.RAM, 0, -885, 885, True),
    Register.PRESENT_CURRENT: (Access.READ, Area.RAM, 0, -32768, 32767, True),
    Register.PRESENT_LOAD: (Access.READ, Area.RAM, 0, -1000, 1000, True),
    Register.PRESENT_VELOCITY: (Access.READ, Area.RAM, 0, -(2**31), 2**31 - 1, True),
    Register.PRESENT_POSITION: (Access.READ, Area.RAM, 0, -(2**31), 2**31 - 1, True),
    Register.VELOCITY_TRAJECTORY: (Access.READ, Area.RAM, 0, -(2**31), 2**31 - 1, True),
    Register.POSITION_TRAJECTORY: (Access.READ, Area.RAM, 0, -(2**31), 2**31 - 1, True),
    Register.PRESENT_INPUT_VOLTAGE: (Access.READ, Area.RAM, 120, 0, 1000, False),
    Register.PRESENT_TEMPERATURE: (Access.READ, Area.RAM, 30, 0, 255, False),
}

# model: (file, number, modes, {register: default} overrides, {register: (low, high)} overrides, {unit SI})
_X_MODELS: dict[str, tuple[str, int, tuple[int, ...], dict, dict, dict]] = {
    "XM430-W350": ("xm430_w350.model", 1020, (0, 1, 3, 4, 5, 16), {}, {}, {}),
    "XM430-W210": ("xm430_w210.model", 1030, (0, 1, 3, 4, 5, 16), {Register.VELOCITY_LIMIT: 330},
                   {}, {}),
    "XM540-W270": ("xm540_w270.model", 1120, (0, 1, 3, 4, 5, 16),
                   {Register.CURRENT_LIMIT: 2047, Register.VELOCITY_LIMIT: 128},
                   {Register.CURRENT_LIMIT: (0, 2047), Register.GOAL_CURRENT: (-2047, 2047)}, {}),
    "XL430-W250": ("xl430_w250.model", 1060, (1, 3, 4, 16),
                   {Register.TEMPERATURE_LIMIT: 72, Register.MAX_VOLTAGE_LIMIT: 140, Register.MIN_VOLTAGE_LIMIT: 60,
                    Register.VELOCITY_LIMIT: 265, Register.POSITION_P_GAIN: 640, Register.VELOCITY_I_GAIN: 1000},
                   {Register.MAX_VOLTAGE_LIMIT: (60, 140), Register.MIN_VOLTAGE_LIMIT: (60, 140)}, {}),
    "XC430-W150": ("xc430_w150.model", 1070, (1, 3, 4, 16),
                   {Register.MAX_VOLTAGE_LIMIT: 140, Register.MIN_VOLTAGE_LIMIT: 65, Register.VELOCITY_LIMIT: 230,
                    Register.POSITION_P_GAIN: 640, Register.VELOCITY_I_GAIN: 1000},
                   {Register.MAX_VOLTAGE_LIMIT: (65, 140), Register.MIN_VOLTAGE_LIMIT: (65, 140)}, {}),
    "XL330-M288": ("xl330_m288.model", 1200, (0, 1, 3, 4, 5, 16),
                   {Register.TEMPERATURE_LIMIT: 70, Register.MAX_VOLTAGE_LIMIT: 70, Register.MIN_VOLTAGE_LIMIT: 35,
                    Register.CURRENT_LIMIT: 1750, Register.VELOCITY_LIMIT: 445, Register.POSITION_P_GAIN: 400,
                    Register.VELOCITY_I_GAIN: 1000, Register.PRESENT_INPUT_VOLTAGE: 50},
                   {Register.MAX_VOLTAGE_LIMIT: (31, 70), Register.MIN_VOLTAGE_LIMIT: (31, 70),
                    Register.CURRENT_LIMIT: (0, 1750), Register.GOAL_CURRENT: (-1750, 1750),
                    Register.TEMPERATURE_LIMIT: (0, 100)},
                   {Register.CURRENT_LIMIT: 1e-3, Register.GOAL_CURRENT: 1e-3, Register.PRESENT_CURRENT: 1e-3}),
    "XL330-M077": ("xl330_m077.model", 1190, (0, 1, 3, 4, 5, 16),
                   {Register.TEMPERATURE_LIMIT: 70, Register.MAX_VOLTAGE_LIMIT: 70, Register.MIN_VOLTAGE_LIMIT: 35,
                    Register.CURRENT_LIMIT: 1750, Register.VELOCITY_LIMIT: 1023, Register.POSITION_P_GAIN: 400,
                    Register.VELOCITY_I_GAIN: 1000, Register.PRESENT_INPUT_VOLTAGE: 50},
                   {Register.MAX_VOLTAGE_LIMIT: (31, 70), Register.MIN_VOLTAGE_LIMIT: (31, 70),
                    Register.CURRENT_LIMIT: (0, 1750), Register.GOAL_CURRENT: (-1750, 1750)},
                   {Register.CURRENT_LIMIT: 1e-3, Register.GOAL_CURRENT: 1e-3, Register.PRESENT_CURRENT: 1e-3}),
    "MX-28": ("mx_28.model", 30, (1, 3, 4, 16),
              {Register.VELOCITY_LIMIT: 230, Register.POSITION_P_GAIN: 850, Register.VELOCITY_I_GAIN: 1920},
              {}, {}),
    "MX-64": ("mx_64.model", 311, (0, 1, 3, 4, 5, 16),
              {Register.CURRENT_LIMIT: 1941, Register.VELOCITY_LIMIT: 285, Register.POSITION_P_GAIN: 850},
              {Register.CURRENT_LIMIT: (0, 1941), Register.GOAL_CURRENT: (-1941, 1941)},
              {Register.CURRENT_LIMIT: 3.36e-3, Register.GOAL_CURRENT: 3.36e-3, Register.PRESENT_CURRENT: 3.36e-3}),
    "MX-106": ("mx_106.model", 321, (0, 1, 3, 4, 5, 16),
               {Register.CURRENT_LIMIT: 2047, Register.VELOCITY_LIMIT: 210, Register.POSITION_P_GAIN: 850},
               {Register.CURRENT_LIMIT: (0, 2047), Register.GOAL_CURRENT: (-2047, 2047)},
               {Register.CURRENT_LIMIT: 3.36e-3, Register.GOAL_CURRENT: 3.36e-3, Register.PRESENT_CURRENT: 3.36e-3}),
}


def _easy_sdk_table(filename: str) -> list[tuple[int, int, str]]:
    """(address, size, name) rows of one ROBOTIS model file (the indirect-address block is left out)."""
    import dynamixel_easy_sdk

    path = Path(dynamixel_easy_sdk.__file__).parent / "control_table" / filename
    rows = []
    in_table = False
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip() == "[control table]":
            in_table = True
            continue
        if not in_table or not line.strip() or line.startswith("Address"):
            continue
        addr, size, name = line.split("\t")[:3]
        if name.startswith("Indirect"):
            continue
        rows.append((int(addr), int(size), name))
    return rows


def _build_x(name: str) -> ModelSpec:
    filename, number, modes, defaults, ranges, units = _X_MODELS[name]
    regs: dict[Register, RegisterSpec] = {}
    for addr, size, item in _easy_sdk_table(filename):
        r = Register.find(item)
        if r is None or r not in _X_META:
            continue  # items this project does not use (e.g. Startup Configuration)
        access, area, default, low, high, signed = _X_META[r]
        default = defaults.get(r, default)
        low, high = ranges.get(r, (low, high))
        unit, si = _X_UNITS.get(r, ("", 1.0))
        si = units.get(r, si)
        regs[r] = RegisterSpec(r, addr, size, access, area, default, low, high, signed, unit, si)
    # the ROBOTIS file names address 126 "Present Load" on models without current sensing
    if Register.PRESENT_LOAD in regs:
        regs.pop(Register.PRESENT_CURRENT, None)
    model_reg = regs[Register.MODEL_NUMBER]
    regs[Register.MODEL_NUMBER] = RegisterSpec(Register.MODEL_NUMBER, model_reg.address, model_reg.size,
                                               Access.READ, Area.EEPROM, number, number, number)
    return ModelSpec(name=name, number=number, protocol=2, ticks_per_rev=4096, center_tick=2048, max_tick=4095,
                     registers=regs, operating_modes=modes,
                     source=f"dynamixel_easy_sdk/control_table/{filename} + ROBOTIS e-manual ({name})")


# ------------------------------------------------------------------------------------------------ AX (P1.0)
_AX_DEG = math.radians(300.0 / 1024.0)
_AX_SPEED = 0.111 * _RPM


def _build_ax(name: str, number: int, max_speed: int) -> ModelSpec:
    R, E, RA, RW, RO = Register, Area.EEPROM, Area.RAM, Access.READ_WRITE, Access.READ
    rows = [  # register, address, size, access, area, default, low, high, unit, si
        (R.MODEL_NUMBER, 0, 2, RO, E, number, number, number, "", 1.0),
        (R.FIRMWARE_VERSION, 2, 1, RO, E, 24, 0, 255, "", 1.0),
        (R.ID, 3, 1, RW, E, 1, 0, 253, "", 1.0),
        (R.BAUD_RATE, 4, 1, RW, E, 1, 0, 254, "", 1.0),
        (R.RETURN_DELAY_TIME, 5, 1, RW, E, 250, 0, 254, "s", 2e-6),
        (R.CW_ANGLE_LIMIT, 6, 2, RW, E, 0, 0, 1023, "rad", _AX_DEG),
        (R.CCW_ANGLE_LIMIT, 8, 2, RW, E, 1023, 0, 1023, "rad", _AX_DEG),
        (R.TEMPERATURE_LIMIT, 11, 1, RW, E, 70, 0, 99, "degC", 1.0),
        (R.MIN_VOLTAGE_LIMIT, 12, 1, RW, E, 60, 50, 160, "V", 0.1),
        (R.MAX_VOLTAGE_LIMIT, 13, 1, RW, E, 140, 50, 160, "V", 0.1),
        (R.MAX_TORQUE, 14, 2, RW, E, 1023, 0, 1023, "%", 0.1),
        (R.STATUS_RETURN_LEVEL, 16, 1, RW, E, 2, 0, 2, "", 1.0),
        (R.ALARM_LED, 17, 1, RW, E, 36, 0, 127, "", 1.0),
        (R.SHUTDOWN, 18, 1, RW, E, 36, 0, 127, "", 1.0),
        (R.TORQUE_ENABLE, 24, 1, RW, RA, 0, 0, 1, "", 1.0),
        (R.LED, 25, 1, RW, RA, 0, 0, 1, "", 1.0),
        (R.CW_COMPLIANCE_MARGIN, 26, 1, RW, RA, 1, 0, 255, "", 1.0),
        (R.CCW_COMPLIANCE_MARGIN, 27, 1, RW, RA, 1, 0, 255, "", 1.0),
        (R.CW_COMPLIANCE_SLOPE, 28, 1, RW, RA, 32, 0, 254, "", 1.0),
        (R.CCW_COMPLIANCE_SLOPE, 29, 1, RW, RA, 32, 0, 254, "", 1.0),
        (R.GOAL_POSITION, 30, 2, RW, RA, 0, 0, 1023, "rad", _AX_DEG),
        (R.MOVING_SPEED, 32, 2, RW, RA, 0, 0, 2047, "rad/s", _AX_SPEED),
        (R.TORQUE_LIMIT, 34, 2, RW, RA, 1023, 0, 1023, "%", 0.1),
        (R.PRESENT_POSITION, 36, 2, RO, RA, 0, 0, 1023, "rad", _AX_DEG),
        (R.PRESENT_SPEED, 38, 2, RO, RA, 0, 0, 2047, "", 1.0),
        (R.PRESENT_LOAD, 40, 2, RO, RA, 0, 0, 2047, "", 1.0),
        (R.PRESENT_VOLTAGE, 42, 1, RO, RA, 120, 0, 255, "V", 0.1),
        (R.PRESENT_TEMPERATURE, 43, 1, RO, RA, 30, 0, 255, "degC", 1.0),
        (R.REGISTERED_INSTRUCTION, 44, 1, RO, RA, 0, 0, 1, "", 1.0),
        (R.MOVING, 46, 1, RO, RA, 0, 0, 1, "", 1.0),
        (R.LOCK, 47, 1, RW, RA, 0, 0, 1, "", 1.0),
        (R.PUNCH, 48, 2, RW, RA, 32, 0, 1023, "", 1.0),
    ]
    regs = {r: RegisterSpec(r, a, s, acc, area, d, lo, hi, False, u, si)
            for r, a, s, acc, area, d, lo, hi, u, si in rows}
    return ModelSpec(name=name, number=number, protocol=1, ticks_per_rev=1024 * 360 / 300,
                     center_tick=512, max_tick=1023, registers=regs, operating_modes=(3,),
                     source=f"ROBOTIS e-manual, {name} control table (max speed {max_speed} raw)")


def _build_mx_p1(name: str, number: int) -> ModelSpec:
    """MX series on Protocol 1.0: the AX layout with a 12-bit position, Multi Turn Offset (20, −24,576…24,576)
    and Resolution Divider (22, 1–4) for multi-turn mode, PID gains instead of compliance (26 D, 27 I, 28 P)
    and Goal Acceleration at 73 (ROBOTIS e-manual, MX-28 (Protocol 1.0))."""
    ax = _build_ax(name, number, 1023)
    R = Register
    regs = dict(ax.registers)
    for r in (R.CW_COMPLIANCE_MARGIN, R.CCW_COMPLIANCE_MARGIN, R.CW_COMPLIANCE_SLOPE, R.CCW_COMPLIANCE_SLOPE):
        regs.pop(r)
    deg = 2 * math.pi / 4096
    regs[R.MULTI_TURN_OFFSET] = RegisterSpec(R.MULTI_TURN_OFFSET, 20, 2, Access.READ_WRITE, Area.EEPROM, 0,
                                             -24576, 24576, True, "rad", deg)
    regs[R.RESOLUTION_DIVIDER] = RegisterSpec(R.RESOLUTION_DIVIDER, 22, 1, Access.READ_WRITE, Area.EEPROM, 1, 1, 4)
    regs[R.POSITION_D_GAIN] = RegisterSpec(R.POSITION_D_GAIN, 26, 1, Access.READ_WRITE, Area.RAM, 0, 0, 254)
    regs[R.POSITION_I_GAIN] = RegisterSpec(R.POSITION_I_GAIN, 27, 1, Access.READ_WRITE, Area.RAM, 0, 0, 254)
    regs[R.POSITION_P_GAIN] = RegisterSpec(R.POSITION_P_GAIN, 28, 1, Access.READ_WRITE, Area.RAM, 32, 0, 254)
    regs[R.PROFILE_ACCELERATION] = RegisterSpec(R.PROFILE_ACCELERATION, 73, 1, Access.READ_WRITE, Area.RAM,
                                                0, 0, 254, False, "rad/s^2", math.radians(8.583))
    for r, a in ((R.CW_ANGLE_LIMIT, 6), (R.CCW_ANGLE_LIMIT, 8), (R.GOAL_POSITION, 30), (R.PRESENT_POSITION, 36)):
        old = regs[r]
        default = 4095 if r is R.CCW_ANGLE_LIMIT else old.default
        regs[r] = RegisterSpec(r, a, 2, old.access, old.area, default, 0, 4095, False, "rad", deg)
    return ModelSpec(name=name, number=number, protocol=1, ticks_per_rev=4096, center_tick=2048, max_tick=4095,
                     registers=regs, operating_modes=(3,), source=f"ROBOTIS e-manual, {name} control table")


def _build_all() -> dict[str, ModelSpec]:
    models = {name: _build_x(name) for name in _X_MODELS}
    models["AX-12A"] = _build_ax("AX-12A", 12, 1023)
    models["AX-18A"] = _build_ax("AX-18A", 18, 1023)
    models["MX-28-P1"] = _build_mx_p1("MX-28-P1", 29)
    return models


MODELS: dict[str, ModelSpec] = _build_all()
"""Every supported model by name."""

MODELS_BY_NUMBER: dict[int, ModelSpec] = {m.number: m for m in MODELS.values()}


def model(name_or_number: str | int) -> ModelSpec:
    """A model by name (``"XM430-W350"``, case and the ``-T``/``-R`` suffix ignored) or by model number."""
    if isinstance(name_or_number, int):
        try:
            return MODELS_BY_NUMBER[name_or_number]
        except KeyError:
            raise RegisterError(f"unknown model number {name_or_number}; known: "
                                f"{', '.join(f'{m.number} ({m.name})' for m in MODELS.values())}") from None
    key = name_or_number.strip().upper()
    for suffix in ("-T", "-R"):
        if key.endswith(suffix) and key[:-2] in MODELS:
            key = key[:-2]
    if key in MODELS:
        return MODELS[key]
    import difflib

    close = difflib.get_close_matches(key, list(MODELS), n=2)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    raise RegisterError(f"unknown servo model {name_or_number!r}{hint} (known: {', '.join(MODELS)})")
