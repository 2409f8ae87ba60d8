"""A simulated bus built from an arm config: one simulated servo per configured joint servo, listening at
the config's baud rate and protocol (a real arm's servos are set up that way before use)."""

from __future__ import annotations

from collections.abc import Callable

from drivers.control_table import Register, model
from drivers.sim import Faults, SimBus, SimServo
from drivers.sim.bus import Clock, baud_register_value
from robokin.errors import ConfigError
from robokin.session import bus_settings
from robokin.spec import ArmSpec


def sim_bus_for(spec: ArmSpec, faults: Faults | None = None, clock: Clock | None = None,
                wire_timing: bool = False) -> SimBus:
    """A :class:`SimBus` with the arm's servos (ids and models from the config), shafts at their zero ticks."""
    baudrate, protocol = bus_settings(spec)
    servos = []
    for i, joint in enumerate(spec.joints):
        if joint.servo is None:
            continue
        try:
            m = model(joint.servo.model)
        except Exception as exc:
            raise ConfigError(str(exc), path=spec.path, key=f"joints[{i}].servo.model") from None
        if m.protocol != protocol:
            raise ConfigError(f"{m.name} speaks Protocol {m.protocol}.0, the bus is set to {protocol}",
                              path=spec.path, key=f"joints[{i}].servo.model")
        s = SimServo(m, joint.servo.id, position_ticks=joint.servo.zero_tick)
        s.set(Register.BAUD_RATE, baud_register_value(s, baudrate))
        servos.append(s)
    if not servos:
        raise ConfigError("no joint has a servo: nothing to simulate", path=spec.path, key="joints")
    return SimBus(servos, protocol=protocol, clock=clock, faults=faults, wire_timing=wire_timing)


def open_sim(spec: ArmSpec, faults: Faults | None = None, wire_timing: bool = False
             ) -> tuple[str, SimBus, Callable[[], None]]:
    """An in-process simulated bus for ``spec`` on a real-time clock, reachable as a ``robokinsim://`` URL:
    (url, bus, unregister)."""
    from drivers.sim.port import register, unregister

    bus = sim_bus_for(spec, faults=faults, clock=Clock(1.0), wire_timing=wire_timing)
    name = f"{spec.name}-{id(bus)}"
    url = register(name, bus)
    return url, bus, lambda: unregister(name)


def parse_faults(text: str | None) -> Faults:
    """``silent=12+13,drop=0.1,corrupt=0.05,garbage=0.02,delay=0.005,overload=12@2.5,seed=1`` → :class:`Faults`
    (``overload=ID@SECONDS``: that servo overloads that long after the bus starts)."""
    f = Faults()
    if not text:
        return f
    for item in text.split(","):
        key, _, value = item.partition("=")
        key = key.strip()
        try:
            if key == "silent":
                f.silent = {int(v) for v in value.split("+") if v}
            elif key in ("drop", "corrupt", "garbage"):
                p = float(value)
                if not 0 <= p <= 1:
                    raise ValueError
                setattr(f, key, p)
            elif key == "delay":
                f.delay_s = float(value)
            elif key == "seed":
                f.seed = int(value)
            elif key == "overload":
                for part in value.split("+"):
                    sid, _, at = part.partition("@")
                    f.overload[int(sid)] = float(at or 0.0)
            else:
                raise KeyError(key)
        except KeyError:
            raise ValueError(f"unknown fault {key!r}; choose from silent, drop, corrupt, garbage, delay, "
                             "overload, seed") from None
        except ValueError:
            raise ValueError(f"bad value in fault {item!r} (silent=ID+ID, drop/corrupt/garbage=0..1, "
                             "delay=SECONDS, overload=ID@SECONDS, seed=N)") from None
    return f
