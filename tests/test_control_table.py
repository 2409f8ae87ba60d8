"""Control tables: consistent with ROBOTIS' model files, no overlaps, defaults in range, e-manual spot checks."""

from __future__ import annotations

import itertools

import pytest

from drivers.control_table import _X_MODELS, MODELS, Access, Area, Register, _easy_sdk_table, model
from drivers.errors import RegisterError


@pytest.mark.parametrize("name", list(MODELS))
def test_items_do_not_overlap_and_defaults_fit(name):
    m = MODELS[name]
    spans = sorted((s.address, s.address + s.size, s.register) for s in m.registers.values())
    for (_a0, a1, r0), (b0, _, r1) in itertools.pairwise(spans):
        assert a1 <= b0, f"{name}: {r0.value} overlaps {r1.value}"
    for spec in m.registers.values():
        if spec.access is Access.READ_WRITE:
            assert spec.low <= spec.default <= spec.high, f"{name}: {spec.register.value}"
        assert spec.size in (1, 2, 4)
        if spec.area is Area.EEPROM:
            assert spec.address < (64 if m.protocol == 2 else 24)


@pytest.mark.parametrize("name", list(_X_MODELS))
def test_addresses_come_from_the_robotis_model_file(name):
    m = MODELS[name]
    rows = {Register.parse(item): (addr, size) for addr, size, item in _easy_sdk_table(_X_MODELS[name][0])
            if item.lower().replace(" ", "_") in {r.value for r in m.registers} or item == "Secondary(Shadow) ID"}
    for reg, (addr, size) in rows.items():
        if reg in m.registers:
            assert (m.registers[reg].address, m.registers[reg].size) == (addr, size)


def test_e_manual_spot_checks():
    xm = model("XM430-W350")
    assert (xm.number, xm.reg("goal_position").address, xm.reg("present_position").address) == (1020, 116, 132)
    assert xm.reg("torque_enable").area is Area.RAM and xm.reg("operating_mode").area is Area.EEPROM
    assert xm.reg("present_position").signed and xm.reg("homing_offset").signed
    assert xm.reg("return_delay_time").default == 250
    assert model("XL430-W250").has("present_load") and not model("XL430-W250").has("goal_current")
    ax = model("AX-12A")
    assert (ax.protocol, ax.center_tick, ax.reg("goal_position").address, ax.reg("present_position").size) == \
        (1, 512, 30, 2)
    assert model(1200).name == "XL330-M288" and model("xm430-w350-t").name == "XM430-W350"


def test_unknown_names_list_choices():
    with pytest.raises(RegisterError, match="did you mean XM430-W350"):
        model("XM430-W35")
    with pytest.raises(RegisterError, match=r"known: .*XM430-W350"):
        model(9999)
