"""DynamixelBus (host side, on dynamixel-sdk) against the simulator: registers by name, typed errors naming
the servo and register, retries, connect-time checks, sync/bulk reads, fault injection."""

from __future__ import annotations

import pytest

from drivers.bus import DynamixelBus
from drivers.control_table import Register
from drivers.errors import (
    CorruptReplyError,
    HardwareAlertError,
    NoReplyError,
    PortError,
    RegisterError,
    ServoMismatchError,
    StatusError,
)
from drivers.sim import Faults, SimBus
from drivers.sim.bus import Clock
from drivers.sim.port import register, unregister
from drivers.sim.servo import HW_OVERHEATING, HW_OVERLOAD
from tests.bus_helpers import host_bus, make_servos, sim_url


@pytest.fixture
def arm():
    servos = make_servos("XM430-W350", (11, 12, 13))
    with host_bus(servos) as (sim, bus):
        bus.connect({11: "XM430-W350", 12: "XM430-W350", 13: "XM430-W350"})
        yield servos, sim, bus


def test_read_write_by_name_with_units(arm):
    servos, sim, bus = arm
    bus.write(11, "Goal Position", 3000)
    assert servos[0].get(Register.GOAL_POSITION) == 3000
    assert bus.read(11, Register.GOAL_POSITION) == 3000
    bus.write(12, Register.HOMING_OFFSET, -500)
    assert bus.read(12, Register.HOMING_OFFSET) == -500  # signed decoding
    assert bus.read(12, Register.PRESENT_POSITION) == 1548
    assert bus.read_si(13, Register.PRESENT_INPUT_VOLTAGE) == pytest.approx(12.0)
    bus.write_si(13, Register.PROFILE_VELOCITY, 1.0)  # rad/s
    assert servos[2].get(Register.PROFILE_VELOCITY) == round(1.0 / (0.229 * 2 * 3.141592653589793 / 60))


def test_host_side_register_checks_send_nothing(arm):
    servos, sim, bus = arm
    n = len(sim.wire)
    with pytest.raises(RegisterError, match="read-only"):
        bus.write(11, Register.PRESENT_POSITION, 1)
    with pytest.raises(RegisterError, match=r"outside \[0, 1\]"):
        bus.write(11, Register.TORQUE_ENABLE, 2)
    with pytest.raises(RegisterError, match="did you mean goal_position"):
        bus.read(11, "goal_positon")
    with pytest.raises(RegisterError, match="has no register 'cw_angle_limit'"):
        bus.read(11, Register.CW_ANGLE_LIMIT)
    assert len(sim.wire) == n


def test_status_errors_name_servo_register_and_code(arm):
    servos, sim, bus = arm
    bus.write(11, Register.TORQUE_ENABLE, 1)
    with pytest.raises(StatusError) as info:
        bus.write(11, Register.OPERATING_MODE, 4)
    assert info.value.name == "Access Error" and info.value.servo_id == 11
    assert "servo 11, operating_mode: Access Error" in str(info.value)
    with pytest.raises(StatusError, match="Data Limit Error") as info:
        bus.write(11, Register.GOAL_POSITION, 5000)
    assert info.value.code == 6


def test_no_reply_and_retries(arm):
    servos, sim, bus = arm
    sim.faults.silent.add(12)
    with pytest.raises(NoReplyError, match="servo 12, present_position: no status packet") as info:
        bus.read(12, Register.PRESENT_POSITION)
    assert info.value.servo_id == 12 and info.value.register == "present_position"
    sim.faults.silent.clear()
    sim.faults.drop = 0.5
    sim._rng.seed(3)
    bus.retries = 8
    for _ in range(10):  # each read may lose replies; retries get through
        assert bus.read(11, Register.PRESENT_POSITION) == 2048


def test_corrupt_reply(arm):
    servos, sim, bus = arm
    sim.faults.corrupt = 1.0
    with pytest.raises((CorruptReplyError, NoReplyError)):
        bus.read(11, Register.PRESENT_POSITION)


def test_hardware_alert_decoded(arm):
    servos, sim, bus = arm
    bus.write(13, Register.TORQUE_ENABLE, 1)
    servos[2].trip(HW_OVERLOAD | HW_OVERHEATING)
    with pytest.raises(HardwareAlertError) as info:
        bus.read(13, Register.PRESENT_POSITION)
    assert info.value.servo_id == 13 and info.value.conditions == ["overheating", "overload"]
    assert "reboot" in str(info.value)
    with pytest.raises(HardwareAlertError):
        bus.sync_read(Register.PRESENT_POSITION, [11, 12, 13])  # not lost in a sync read
    bus.reboot(13)
    assert bus.read(13, Register.HARDWARE_ERROR_STATUS) == 0
    assert bus.read(13, Register.TORQUE_ENABLE) == 0


def test_connect_lists_every_missing_and_wrong_servo():
    servos = make_servos("XM430-W350", (1, 2)) + make_servos("XL430-W250", (3,))
    with host_bus(servos) as (sim, bus):
        with pytest.raises(ServoMismatchError) as info:
            bus.connect({1: "XM430-W350", 2: "XM540-W270", 3: "XL430-W250", 7: "XM430-W350", 8: "XM430-W350"})
        err = info.value
        assert err.missing == [7, 8] and err.wrong == {2: ("XM540-W270", "XM430-W350")}
        assert "no answer from ids 7, 8" in str(err) and "id 2 is a XM430-W350, configured as XM540-W270" in str(err)
        # the first silent id is asked for the whole retry window, the later ones `retries` times more
        bus.retries, bus.retry_window_s = 2, 1.0
        n = len(sim.log)
        with pytest.raises(ServoMismatchError):
            bus.connect({7: "XM430-W350", 8: "XM430-W350", 9: "XM430-W350"})
        pings = [ins.servo_id for ins in list(sim.log)[n:] if ins.inst == 0x01]
        assert pings.count(7) > 3 and pings.count(8) == pings.count(9) == 3, pings


def test_sync_write_sync_read_fast_and_bulk(arm):
    servos, sim, bus = arm
    bus.sync_write(Register.TORQUE_ENABLE, {11: 1, 12: 1, 13: 1})
    bus.sync_write(Register.GOAL_POSITION, {11: 1000, 12: 2000, 13: 3000})
    assert [s.get(Register.GOAL_POSITION) for s in servos] == [1000, 2000, 3000]
    sim.advance(5.0)
    assert bus.sync_read(Register.PRESENT_POSITION, [11, 12, 13]) == {11: 1000, 12: 2000, 13: 3000}
    assert bus.sync_read(Register.PRESENT_POSITION, [13, 11], fast=True) == {13: 3000, 11: 1000}
    got = bus.bulk_read([(11, Register.PRESENT_POSITION), (12, Register.LED), (13, Register.MOVING)])
    assert got == {(11, Register.PRESENT_POSITION): 1000, (12, Register.LED): 0, (13, Register.MOVING): 0}


def test_sync_read_names_the_silent_servo(arm):
    servos, sim, bus = arm
    sim.faults.silent.add(12)
    with pytest.raises(NoReplyError, match="servo 12"):
        bus.sync_read(Register.PRESENT_POSITION, [11, 12, 13])
    with pytest.raises((NoReplyError, CorruptReplyError)):
        bus.sync_read(Register.PRESENT_POSITION, [11, 12, 13], fast=True)


def sync_reads_asked(sim, since: int) -> list[list[int]]:
    """The ids each SYNC_READ the servos received after log entry ``since`` asked for (params: address, length,
    ids)."""
    return [list(i.params[4:]) for i in list(sim.log)[since:] if i.inst == 0x82]


def test_a_sync_read_retry_asks_only_the_servos_that_did_not_answer(arm):
    servos, sim, bus = arm
    for sid, ticks in ((11, 1000), (12, 2000), (13, 3000)):
        bus.write(sid, Register.HOMING_OFFSET, ticks - 2048)
    bus.retries, bus.retry_window_s = 2, 1.0  # ≥ 4 tries even if a loaded machine makes a timeout last 0.3 s
    sim.faults.silent.add(12)
    n = len(sim.log)
    with pytest.raises(NoReplyError, match="servo 12"):
        bus.sync_read(Register.PRESENT_POSITION, [11, 12, 13])
    asked = sync_reads_asked(sim, n)  # every retry asks the silent servo alone, for the whole retry window:
    assert asked[0] == [11, 12, 13] and asked[1:] == [[12]] * (len(asked) - 1)
    assert len(asked) - 1 > bus.retries  # more tries than `retries` (each waits one SDK timeout, ~35 ms)
    sim.faults.silent.clear()
    sim.faults.drop = 0.3  # (seeded) replies lost now and then: each retry re-asks only the lost ones
    sim._rng.seed(5)
    bus.retries = 8
    n = len(sim.log)
    for _ in range(20):
        assert bus.sync_read(Register.PRESENT_POSITION, [11, 12, 13]) == {11: 1000, 12: 2000, 13: 3000}
    asked = sync_reads_asked(sim, n)
    assert len(asked) > 20 and any(0 < len(a) < 3 for a in asked)  # some reads needed a retry, of fewer servos
    assert all(set(a) <= {11, 12, 13} and a == sorted(a) for a in asked)


def test_wrong_baud_rate_hears_nothing_and_scan_finds_all_rates():
    servos = make_servos("XM430-W350", (1,), baudrate=57600) + make_servos("XL330-M288", (5,))
    with sim_url(servos) as (sim, url), DynamixelBus(url, 1_000_000, retries=0) as bus:
        with pytest.raises(NoReplyError):
            bus.ping(1)
        assert bus.ping(5) == (1200, 46)
        hits = bus.scan(all_baudrates=True)
        assert {(h.id, h.baudrate, h.model) for h in hits} == {(5, 1_000_000, "XL330-M288"),
                                                                (1, 57600, "XM430-W350")}
        assert bus.baudrate == 1_000_000


def test_protocol1_bus():
    servos = make_servos("AX-12A", (1, 4))
    with host_bus(servos, protocol=1) as (sim, bus):
        bus.connect({1: "AX-12A", 4: "AX-12A"})
        bus.write(4, Register.GOAL_POSITION, 800)
        assert servos[1].get(Register.GOAL_POSITION) == 800
        with pytest.raises(StatusError, match="angle limit"):
            bus.write(4, Register.CW_ANGLE_LIMIT, 900) or bus.write(4, Register.GOAL_POSITION, 100)
        hits = bus.scan(ids=range(0, 8))
        assert [h.id for h in hits] == [1, 4] and hits[0].protocol == 1
        with pytest.raises(Exception, match=r"Protocol 2\.0"):
            bus.sync_read(Register.PRESENT_POSITION, [1, 4])


def test_protocol1_mx_bulk_read_through_the_bus():
    servos = make_servos("MX-28-P1", (1, 2))
    with host_bus(servos, protocol=1) as (sim, bus):
        bus.connect({1: "MX-28-P1", 2: "MX-28-P1"})
        assert bus.bulk_read([(1, Register.PRESENT_POSITION), (2, Register.ID)]) == {
            (1, Register.PRESENT_POSITION): 2048, (2, Register.ID): 2}


def test_lifecycle_idempotent_close_and_port_errors(tmp_path):
    servos = make_servos("XM430-W350", (1,))
    with sim_url(servos) as (sim, url):
        bus = DynamixelBus(url)
        with bus:
            assert bus.is_open and bus.ping(1)[0] == 1020
        assert not bus.is_open
        bus.close()
        bus.close()
        with pytest.raises(PortError, match="not open"):
            bus.ping(1)
    with pytest.raises(PortError, match="cannot open"):
        DynamixelBus(str(tmp_path / "no-such-tty")).open()
    with pytest.raises(PortError, match="cannot open"):
        DynamixelBus("robokinsim://nobody").open()


def test_faults_garbage_and_delay_are_survivable():
    servos = make_servos("XM430-W350", (1, 2))
    with host_bus(servos, faults=Faults(garbage=0.5, seed=7)) as (sim, bus):
        bus.retries = 3
        for _ in range(20):
            assert bus.sync_read(Register.PRESENT_POSITION, [1, 2]) == {1: 2048, 2: 2048}



class _LateRepliesBus(SimBus):
    """Simulated servos on a manual clock whose replies come ``late_s`` after the request; the clock moves on
    by ``late_s`` when the next packet arrives (so a late reply arrives while the host waits for that one)."""

    late_s = 0.0
    _move_on = 0.0

    def feed(self, data, baudrate):
        self.clock.advance(self._move_on)
        self._move_on = self.faults.delay_s = self.late_s
        return super().feed(data, baudrate)


@pytest.mark.parametrize("protocol", [2, 1])
def test_a_reply_that_comes_after_its_timeout_never_answers_a_later_request(protocol):
    """A loaded host or a slow pty delivers a status packet after the SDK stopped waiting for it: it must not be
    taken as the reply to the next request (another register's value, or a write acknowledged by an earlier
    write's status). Here a late reply arrives while the host waits for the next packet's reply."""
    name = "XM430-W350" if protocol == 2 else "AX-12A"
    servos = make_servos(name, (11,))
    sim = _LateRepliesBus(servos, protocol=protocol, clock=Clock(None))
    url = register("late-replies", sim)
    try:
        with DynamixelBus(url, 1_000_000, protocol, retries=0) as bus:
            bus.set_model(11, name)
            firmware = servos[0].get(Register.FIRMWARE_VERSION)
            delay = servos[0].get(Register.RETURN_DELAY_TIME)
            assert firmware != delay
            sim.late_s = 1.0
            with pytest.raises(NoReplyError):
                bus.read(11, Register.FIRMWARE_VERSION)  # its reply arrives with the next packet's
            sim.late_s = 0.0
            assert bus.read(11, Register.RETURN_DELAY_TIME) == delay  # not the Firmware Version coming in late
            sim.late_s = 1.0
            with pytest.raises(NoReplyError):
                bus.write(11, Register.LED, 1)
            sim.late_s = 0.0
            bus.write(11, Register.RETURN_DELAY_TIME, 7)  # acknowledged by its own status packet
            assert servos[0].get(Register.RETURN_DELAY_TIME) == 7
            assert bus.read(11, Register.FIRMWARE_VERSION) == firmware
            if protocol == 2:
                servos[0].set(Register.GOAL_POSITION, 3000)  # torque off: the shaft stays where it is
                sim.late_s = 1.0
                with pytest.raises(NoReplyError):
                    bus.read(11, Register.GOAL_POSITION)
                sim.late_s = 0.0
                present = bus.sync_read(Register.PRESENT_POSITION, [11])  # not Goal Position's 4 bytes
                assert present == {11: servos[0].get(Register.PRESENT_POSITION)} and present[11] != 3000
    finally:
        unregister("late-replies")
