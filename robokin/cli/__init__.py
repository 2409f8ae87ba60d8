"""The ``robokin`` command line: a leaf no library module imports. :func:`build_parser` assembles every verb
(one module per verb group: :mod:`.kinematics`, :mod:`.move`, :mod:`.bus`, :mod:`.kincal`, :mod:`.calibrate`,
:mod:`.sim`, :mod:`.plot`, :mod:`.doctor`, :mod:`.remote`, :mod:`.panel`, :mod:`.teach`); a verb parses, calls
the library and prints. Values are in the config's units (its ``units:``); ``--json`` for scripts.

Exit codes (:func:`robokin.errors.exit_code`, the one mapping): 0 done; 1 the request was valid but could not
be met (e.g. an unreachable target); 2 bad input (arguments, config, joint values); 130 interrupted. Errors are
one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from collections.abc import Sequence

from drivers.errors import DriverError, PortMissingError
from drivers.port_lock import set_holder_name
from robokin.cli.common import EXIT_OK, EXIT_USAGE, Parser, VerbParser
from robokin.errors import RobokinError, exit_code
from robokin.version import __version__

__all__ = ["VERB_GROUPS", "build_parser", "main", "run"]

#: The verb groups in ``robokin --help`` order: ``robokin.cli.<group>`` builds its verbs with
#: ``add_<group>_verbs``. A command loads only its own verb's group (and the libraries that one needs): a
#: script or a test suite running hundreds of short commands saves the import of all the others in each.
VERB_GROUPS: dict[str, tuple[str, ...]] = {
    "kinematics": ("check", "fk", "ik"),
    "move": ("move", "pose", "home", "torque"),
    "bus": ("scan", "servo"),
    "kincal": ("calibrate-kinematics", "sample-kinematics"),
    "calibrate": ("calibrate",),
    "sim": ("sim-bus", "sim-hand"),
    "plot": ("plot",),
    "doctor": ("doctor",),
    "remote": ("serve", "fleet", "follow"),
    "panel": ("panel",),
    "teach": ("record", "play", "smooth", "blend", "plot-motion"),
    "urdf": ("import-urdf", "export-urdf"),
}


def _group_of(verb: str | None) -> str | None:
    return next((g for g, verbs in VERB_GROUPS.items() if verb in verbs), None)


def build_parser(verb: str | None = None) -> Parser:
    """The parser of every verb (the CLI reference is generated from it); given a known ``verb``, a parser
    with only that verb's group (for running one command without importing every verb's libraries)."""
    p = Parser(prog="robokin", description=(
        "Kinematics and motion for real robot arms described by DH parameters in a YAML config. "
        "All values on the command line and in the output are in the config's units "
        "(its 'units:' key; default m and deg)."),
        epilog="Examples:\n"
               "  robokin move configs/openmanipulator_x.yaml 200 0 100 --sim   # a simulated arm\n"
               "  robokin check configs/openmanipulator_x.yaml\n"
               "  robokin fk configs/openmanipulator_x.yaml 0 0 0 0\n"
               "  robokin ik configs/openmanipulator_x.yaml 200 0 100 --json\n"
               "  robokin sim-bus configs/openmanipulator_x.yaml --link /tmp/omx &   # a simulated arm\n"
               "  robokin scan --port /tmp/omx --json\n"
               "  robokin servo /tmp/omx 11 get present_position\n"
               "Exit codes: 0 ok; 1 could not be done (an unreachable target, a refusal, a servo or the port\n"
               "failing: the message names it); 2 bad input; 130 interrupted (Ctrl-C: the arm decelerated and holds).",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"robokin {__version__}")
    sub = p.add_subparsers(dest="verb", metavar="VERB", parser_class=VerbParser)

    only = _group_of(verb)
    for group in VERB_GROUPS if only is None else (only,):
        module = importlib.import_module(f"robokin.cli.{group}")
        getattr(module, f"add_{group}_verbs")(sub)
    return p


def run(argv: Sequence[str] | None = None) -> int:
    """Run the CLI with ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    prog = "robokin"
    args = None
    try:
        parser = build_parser(argv[0] if argv else None)
        args = parser.parse_args(argv)
        if args.verb is None:
            parser.print_help()
            return EXIT_USAGE
        prog = f"robokin {args.verb}"
        set_holder_name(prog)  # a second opener of our port is told who holds it
        return int(args.func(args))
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return exit_code(KeyboardInterrupt())
    except BrokenPipeError:
        return EXIT_OK
    except PortMissingError as exc:  # what to do next, once
        sim = "; or run it on a simulated arm with --sim" if hasattr(args, "sim") else ""
        print(f"{prog}: error: {exc}; is the adapter plugged in? (ls /dev/serial/by-id/; 'robokin doctor --port "
              f"{exc.port_name}' checks the port and the servos on it){sim}", file=sys.stderr)
        return exit_code(exc)
    except (RobokinError, DriverError, OSError) as exc:  # OSError: a file or device the OS refused
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return exit_code(exc)


def main() -> None:
    """Console-script entry point. Ctrl-C (SIGINT) stops every verb, also when robokin was started with SIGINT
    ignored (a shell script's background job inherits that; Python then never raises KeyboardInterrupt): on a
    robot arm, a stop that does nothing is the unsafe choice."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.exit(run())
