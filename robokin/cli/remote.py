"""CLI verbs for arms across machines on Zenoh: ``serve``, ``fleet``, ``follow`` (and ``--remote KEY`` on the
verbs that talk to an arm, through :func:`remote_session`)."""

from __future__ import annotations

import argparse
import contextlib
import inspect
import json
import signal
import sys
import threading
from pathlib import Path
from typing import Any

from robokin.cli.arm_args import add_arm_args, need_zenoh
from robokin.cli.common import CliError, compile_kernel_in_background

DEFAULT_FOLLOW_RATE_HZ = 50.0


def _stop_on_signals() -> threading.Event:
    ev = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: ev.set())
    return ev


# ------------------------------------------------------------------------------------------------------ serve
def cmd_serve(args: argparse.Namespace) -> int:
    need_zenoh()
    from robokin.remote.protocol import (
        DEFAULT_LISTEN,
        check_key,
        config_endpoints,
        default_key,
        insecure_endpoints,
        open_session,
        zenoh_config,
    )
    from robokin.remote.server import ArmServer
    from robokin.session.arm_session import connect

    if args.sim and args.port:
        raise CliError("give either --port PATH or --sim, not both", 2)
    if not args.stale_ms > 0 or not args.rate >= 20:
        raise CliError(f"--stale-ms must be > 0 and --rate >= 20, got {args.stale_ms:g}, {args.rate:g}", 2)
    kwargs: dict[str, Any] = {}
    if args.calibration:
        if "calibration" not in inspect.signature(connect).parameters:
            raise CliError("--calibration: this robokin's sessions take no calibration yet", 2)
        kwargs["calibration"] = args.calibration
    cfg = zenoh_config(listen=args.listen, connect=args.connect, file=args.zenoh_config, multicast=args.multicast,
                       default_listen=[DEFAULT_LISTEN])
    listen = config_endpoints(cfg, "listen")
    key = check_key(args.key) if args.key else None
    session = connect(args.config, port=args.port, sim=args.sim, baudrate=args.baudrate, **kwargs)
    compile_kernel_in_background()
    try:
        key = key or default_key(session.arm.name)
        for ep in insecure_endpoints(listen):
            print(f"robokin serve: warning: serving on {ep} without TLS: anyone who reaches it can move the arm; "
                  "use a tls/ endpoint with mTLS and access control (--zenoh-config; see docs/guides/remote.md, "
                  "'Security')",
                  file=sys.stderr)
        z = open_session(cfg, ", ".join(listen) or "no endpoint")
        try:
            others = [r for r in z.liveliness().get(f"{key}/alive", timeout=0.5) if r.ok]
            if others:
                raise CliError(f"{key} is already served here; give this arm its own --key robokin/NAME", 1)
            server = ArmServer(session, z, key, stale_s=args.stale_ms / 1000.0, publish_hz=args.rate,
                               sim_hand=args.sim)
            stop = _stop_on_signals()
            server.start()
            print(f"serving {session.arm.name} as {key} on {', '.join(listen) or '(no listen endpoint)'} "
                  f"(servos {', '.join(map(str, session.ids))} on {session.bus.port_name}); Ctrl-C stops",
                  file=sys.stderr, flush=True)
            try:
                while not stop.wait(0.5):
                    pass
            finally:
                server.close()
        finally:
            z.close()
    finally:
        session.close()
    print("robokin serve: stopped", file=sys.stderr)
    return 0


# ------------------------------------------------------------------------------------------------------ fleet
def fleet(connect: list[str] | None, zenoh_config: str | None, wait_s: float = 1.0) -> list[dict[str, Any]]:
    """Every arm alive at the endpoints: key, config name, joints, position, moving, torque, units, port."""
    from robokin.remote.protocol import DEFAULT_CONNECT, loads, open_session
    from robokin.remote.protocol import zenoh_config as make_config

    endpoints = connect or (None if zenoh_config else [DEFAULT_CONNECT])
    z = open_session(make_config(listen=None, connect=endpoints, file=zenoh_config), ", ".join(endpoints or []))
    try:
        keys = sorted({str(r.ok.key_expr).rsplit("/alive", 1)[0]
                       for r in z.liveliness().get("robokin/**/alive", timeout=wait_s) if r.ok})
        samples: dict[str, dict[str, Any]] = {}
        got = threading.Event()

        def on_joints(sample: Any) -> None:
            samples.setdefault(str(sample.key_expr).rsplit("/joints", 1)[0], loads(sample.payload.to_bytes(), "j"))
            if all(k in samples for k in keys):
                got.set()

        sub = z.declare_subscriber("robokin/**/joints", on_joints)
        out = []
        for key in keys:
            info: dict[str, Any] = {}
            for r in z.get(f"{key}/info", timeout=wait_s):
                if r.ok:
                    info = loads(r.ok.payload.to_bytes(), "info")
            out.append({"key": key, "name": info.get("name"), "joint_names": info.get("joint_names"),
                        "units": info.get("units"), "port": info.get("port")})
        got.wait(wait_s if keys else 0)
        sub.undeclare()
        for row in out:
            s = samples.get(row["key"], {})
            row.update({k: s.get(k) for k in ("joints", "position", "moving", "torque")})
        return out
    finally:
        z.close()


def cmd_fleet(args: argparse.Namespace) -> int:
    need_zenoh()
    rows = fleet(args.connect, args.zenoh_config)
    if args.json:
        sys.stdout.write(json.dumps(rows, indent=2) + "\n")
        return 0
    if not rows:
        print(f"no arms alive at {', '.join(args.connect or ['tcp/127.0.0.1:7447'])}")
        return 0
    from rich.table import Table

    from robokin.cli.console import console

    table = Table(title_justify="left")
    for col in ("key", "config", "joints", "tool position", "state", "port"):
        table.add_column(col)
    for r in rows:
        units = r.get("units") or {}
        state = "no data" if r["moving"] is None else ("moving" if r["moving"] else "idle") + \
            (", torque on" if r["torque"] else ", torque off")
        joints = "-" if r["joints"] is None else "[" + ", ".join(f"{v:.4g}" for v in r["joints"]) + "]"
        pos = "-" if r["position"] is None else \
            "[" + ", ".join(f"{v:.4g}" for v in r["position"]) + f"] {units.get('length', '')}"
        table.add_row(r["key"], str(r["name"]), joints, pos, state, str(r["port"]))
    console().print(table)
    return 0


# ------------------------------------------------------------------------------------------------------ follow
def _is_config(name: str) -> bool:
    return Path(name).suffix in (".yaml", ".yml") or Path(name).is_file()


def cmd_follow(args: argparse.Namespace) -> int:
    """``follow LEADER_KEY|LEADER_CONFIG FOLLOWER_KEY|FOLLOWER_CONFIG``: a leader served over Zenoh, or on this
    machine's bus (``--leader-port``/``--leader-sim``); a follower served, or here (``--port``/``--sim``)."""
    if not args.rate > 0 or not args.stale_ms > 0:
        raise CliError(f"--rate and --stale-ms must be > 0, got {args.rate:g}, {args.stale_ms:g}", 2)
    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration must be > 0, got {args.duration:g}", 2)
    local_leader = bool(args.leader_port or args.leader_sim)
    if not local_leader and _is_config(args.leader):
        raise CliError(f"{args.leader} is a config: give --leader-port PATH (its bus) or --leader-sim", 2)
    local_follower = bool(args.port or args.sim) or _is_config(args.follower)
    if not (local_leader and local_follower):
        need_zenoh()
    with contextlib.ExitStack() as stack:
        leader = _open_leader(args, stack) if local_leader else _open_remote(args.leader, args, stack)
        if local_follower:  # the map judged against the follower's config before its port opens
            from robokin.session.open import session_arm

            _joint_map(args, leader.arm, session_arm(args.follower)[0])
        follower = _open_follower(args, stack) if local_follower else _open_remote_follower(args, stack)
        res = _follow(args, leader, follower, stack, local_leader)
    f = res.follower
    out = {"sent": res.sent, "leader_samples": res.leader_samples, "ended": res.ended,
           "lag_median_ms": f.get("lag_median_ms"), "lag_p99_ms": f.get("lag_p99_ms"),
           "send_lag_median_ms": res.send_lag_median_ms, "follower": f}
    if res.ended == "follower failed":
        _say(f"the follower failed: {f.get('error')}")
    if args.json:
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
    else:
        print(f"follow ended ({res.ended}): {res.sent} targets from {res.leader_samples} leader samples; lag from "
              f"the leader's read to the follower's goal: median {f.get('lag_median_ms')} ms, p99 "
              f"{f.get('lag_p99_ms')} ms")
    return 0 if res.ended in ("duration", "stopped") else 1


def _say(line: str) -> None:
    print(f"robokin follow: {line}", file=sys.stderr, flush=True)


def _ids_text(ids: list[int]) -> str:
    """``11-14`` for consecutive servo IDs, else ``1, 3, 5``."""
    if len(ids) > 2 and list(ids) == list(range(ids[0], ids[0] + len(ids))):
        return f"{ids[0]}-{ids[-1]}"
    return ", ".join(map(str, ids))


def _joint_map(args: argparse.Namespace, leader_arm: Any, follower_arm: Any) -> Any:
    from robokin.remote.follow import default_map, load_map

    return load_map(args.map, leader_arm, follower_arm) if args.map else default_map(leader_arm, follower_arm)


def _open_remote(key: str, args: argparse.Namespace, stack: contextlib.ExitStack) -> Any:
    from robokin.remote import connect

    arm = connect(key, connect=args.connect, zenoh_config=args.zenoh_config)
    stack.callback(arm.close)
    return arm


def _open_leader(args: argparse.Namespace, stack: contextlib.ExitStack) -> Any:
    """The leader on this machine: a session on ``--leader-port`` (or simulated), torque off, read at --rate."""
    from robokin.remote.leader import LocalLeader
    from robokin.session.arm_session import connect

    session = connect(args.leader, port=args.leader_port, sim=args.leader_sim)
    stack.callback(session.close)
    leader = LocalLeader(session, rate_hz=args.rate, on_event=_say)
    stack.callback(leader.close)
    return leader


def _open_follower(args: argparse.Namespace, stack: contextlib.ExitStack) -> Any:
    from robokin.remote.follow import LocalFollower
    from robokin.session.arm_session import connect

    session = connect(args.follower, port=args.port, sim=args.sim)
    stack.callback(session.close)
    compile_kernel_in_background()  # the local follower solves IK at the stream's rate
    return LocalFollower(session, stale_s=args.stale_ms / 1000.0, rate_hz=max(args.rate, 50.0), on_event=_say)


def _open_remote_follower(args: argparse.Namespace, stack: contextlib.ExitStack) -> Any:
    from robokin.remote.follow import RemoteFollower

    return RemoteFollower(_open_remote(args.follower, args, stack))


def _follow(args: argparse.Namespace, leader: Any, follower: Any, stack: contextlib.ExitStack,
            local_leader: bool) -> Any:
    from robokin.remote.follow import run_follow

    jmap = _joint_map(args, leader.arm, follower.arm)
    stop = _stop_on_signals()
    if local_leader:  # said before the torque goes: a leader left standing with torque on falls when it does
        _say(f"turning leader {leader.arm.name}'s torque off (servos {_ids_text(leader.session.ids)}): hold the "
             f"leader arm, it goes limp now; then it is moved by hand and read at {args.rate:g} Hz")
        leader.start()  # torque off: from here on the hand moves it
    elif leader.latest is not None and leader.latest.get("torque"):
        _say(f"warning: {args.leader} has torque on: it cannot be moved by hand "
             f"(robokin torque off --remote {args.leader})")
    print(f"following {args.leader} with {follower.arm.name} at up to {args.rate:g} Hz; Ctrl-C stops",
          file=sys.stderr, flush=True)
    return run_follow(leader, follower, jmap, rate_hz=args.rate, duration_s=args.duration, stop_event=stop,
                      min_gap_s=0.0 if local_leader else None)


# ------------------------------------------------------------------------------------------------------ parser
def _zenoh_args(p: argparse.ArgumentParser, connect_help: str) -> None:
    p.add_argument("--connect", metavar="ENDPOINT", action="append", help=connect_help)
    p.add_argument("--zenoh-config", metavar="FILE", help="a Zenoh JSON5 config (TLS, access control, routers)")


def add_remote_verbs(sub: Any) -> None:
    s = sub.add_parser("serve", help="serve an arm over Zenoh (state, moves, teleoperation targets)",
                       description="Serve the arm over Eclipse Zenoh under --key (default robokin/<config name>): "
                                   "'joints' published at the read-back rate, an 'alive' liveliness token, and "
                                   "queryables move, pose, home, torque, stop, play (JSON in the config's units; "
                                   "replies as the CLI's --json). Listens on localhost unless told otherwise; "
                                   "multicast scouting off unless --multicast. A jog/follow target stream that "
                                   "goes stale for --stale-ms decelerates and holds.")
    add_arm_args(s)
    s.add_argument("--key", metavar="robokin/NAME", help="key to serve under (default robokin/<config name>)")
    s.add_argument("--listen", metavar="ENDPOINT", action="append",
                   help="where to listen (default tcp/127.0.0.1:7447; repeatable; tls/HOST:PORT with --zenoh-config)")
    _zenoh_args(s, "peers or a zenohd router to connect to (repeatable)")
    s.add_argument("--stale-ms", type=float, default=200.0, metavar="MS",
                   help="hold when jog/follow targets stop for this long (default 200)")
    s.add_argument("--rate", type=float, default=50.0, metavar="HZ",
                   help="read-back and publish rate while idle (default 50; moves publish every read-back)")
    s.add_argument("--multicast", action="store_true", help="enable Zenoh multicast scouting (off by default)")
    s.set_defaults(func=cmd_serve)

    f = sub.add_parser("fleet", help="list the arms served at the endpoints",
                       description="Every arm alive (its liveliness token) at the endpoints: key, config name, "
                                   "joints and state.")
    _zenoh_args(f, "where to look (default tcp/127.0.0.1:7447; repeatable)")
    f.add_argument("--json", action="store_true", help="machine-readable output only")
    f.set_defaults(func=cmd_fleet)

    w = sub.add_parser("follow", help="teleoperation: a leader arm's joints streamed to a follower",
                       description="Stream a leader's joints (torque off, moved by hand) to a follower, joint by "
                                   "joint in SI (--map FILE: pairs, scale, offset) inside the follower's joint "
                                   "limits, velocity and acceleration limits (velocity feed-forward from successive "
                                   "leader readings). The leader is served over Zenoh (LEADER_KEY) or on this "
                                   "machine (LEADER_CONFIG with --leader-port/--leader-sim: its torque is turned "
                                   "off and stays off); the follower is served (FOLLOWER_KEY) or here "
                                   "(FOLLOWER_CONFIG with --port/--sim). The follower decelerates and holds when "
                                   "the leader's readings stop (a silent bus, Ctrl-C). Prints the measured lag.")
    w.add_argument("leader", metavar="LEADER_KEY|LEADER_CONFIG")
    w.add_argument("follower", metavar="FOLLOWER_KEY|FOLLOWER_CONFIG")
    lead = w.add_mutually_exclusive_group()
    lead.add_argument("--leader-port", metavar="PATH", help="the local leader's serial device or sim-bus link")
    lead.add_argument("--leader-sim", action="store_true", help="a simulated local leader (it stands still)")
    where = w.add_mutually_exclusive_group()
    where.add_argument("--port", metavar="PATH", help="the local follower's serial device or sim-bus link")
    where.add_argument("--sim", action="store_true", help="a simulated local follower")
    w.add_argument("--rate", type=float, default=DEFAULT_FOLLOW_RATE_HZ, metavar="HZ",
                   help="leader readings / targets per second at most (default 50)")
    w.add_argument("--map", metavar="FILE", help="joint map (YAML pairs: leader, follower, scale, offset)")
    w.add_argument("--stale-ms", type=float, default=200.0, metavar="MS", help="local follower: hold after (200)")
    w.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    _zenoh_args(w, "where the arms are served (default tcp/127.0.0.1:7447; repeatable)")
    w.add_argument("--json", action="store_true", help="print the lag report as JSON")
    w.set_defaults(func=cmd_follow)
