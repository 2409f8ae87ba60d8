"""What every verb of the command line shares: the exit codes, :class:`CliError`, the argument parser that
fails in one line, the config's units on the command line (:class:`Units`) and number formatting."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

import numpy as np

from robokin.arm import Arm
from robokin.errors import EXIT_FAILED, EXIT_OK, EXIT_USAGE, RobokinError

__all__ = ["EXIT_FAILED", "EXIT_OK", "EXIT_USAGE", "CliError", "Parser", "Units", "VerbParser", "check_finite",
           "emit_json", "fmt_number", "round_out"]


class CliError(RobokinError):
    """A one-line error for the user, with the exit code to leave with (default 2: bad input)."""

    def __init__(self, message: str, code: int = EXIT_USAGE) -> None:
        super().__init__(message)
        self.exit_code = code


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``robokin ik: error: ...``) instead of usage dumps."""

    def error(self, message: str) -> NoReturn:
        raise CliError(f"{message} (see '{self.prog} --help')")


class VerbParser(Parser):
    """A verb's parser: options may stand anywhere among the positionals (``move CONFIG --sim X Y Z``, not only
    after them; plain argparse gives an optional CONFIG the option's neighbour's place and then calls X
    invalid)."""

    _intermixing = False

    def parse_known_args(self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
                         ) -> tuple[argparse.Namespace, list[str]]:
        if self._intermixing:  # argparse's intermixed parse calls this twice: options, then positionals
            return super().parse_known_args(args, namespace)
        self._intermixing = True
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self._intermixing = False


# ---------------------------------------------------------------------------- helpers
class Units:
    """Converts between the config's units and SI for one arm."""

    def __init__(self, arm: Arm) -> None:
        self.arm = arm
        self.length = arm.spec.length_unit
        self.angle = arm.spec.angle_unit
        self.m_per = self.length.to_si
        self.rad_per = self.angle.to_si

    def joint_unit(self, i: int) -> str:
        return self.angle.value if self.arm.spec.joints[i].is_revolute else self.length.value

    def q_out(self, q_si: np.ndarray) -> list[float]:
        return [round_out(v) for v in self.arm.spec.to_config_units(q_si)]

    def q_in(self, values: Sequence[float], what: str) -> np.ndarray:
        if len(values) != self.arm.dof:
            raise CliError(f"{what}: {self.arm.name} has {self.arm.dof} joints "
                           f"({', '.join(self.arm.joint_names)}); got {len(values)} values")
        return self.arm.spec.from_config_units(np.array(values, dtype=float))

    def check_limits(self, q_si: np.ndarray, what: str) -> np.ndarray:
        """Refuse joint values outside the limits, saying so in the config's units."""
        for i, (v, j) in enumerate(zip(q_si, self.arm.spec.joints)):
            lo, hi = j.limits
            if not lo - 1e-12 <= v <= hi + 1e-12:
                f = self.rad_per if j.is_revolute else self.m_per
                unit = self.joint_unit(i)
                raise CliError(f"{what}: {j.name} = {fmt_number(v / f)} {unit} is outside its limits "
                               f"[{fmt_number(lo / f)}, {fmt_number(hi / f)}] {unit}")
        return q_si

    def len_out(self, v_m: float) -> float:
        return round_out(v_m / self.m_per)

    def dict(self) -> dict[str, str]:
        return {"length": self.length.value, "angle": self.angle.value}


def round_out(v: float, digits: int = 9) -> float:
    """Round for output (no float noise like 1.9999999997)."""
    out = round(float(v), digits)
    return 0.0 if out == 0 else out


def check_finite(name: str, values: Sequence[float]) -> None:
    """Refuse (:class:`CliError`) a non-finite value among the ``name`` argument's ``values``."""
    for v in values:
        if not math.isfinite(v):
            raise CliError(f"{name}: values must be finite numbers, got {v}")


def emit_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, indent=2) + "\n")


def compile_kernel_in_background() -> None:
    """A long-running verb (serve, panel, follow, play) has the IK kernel compiled in a low-priority process of
    its own when numba is installed and its cache is stale; IK switches to it once it is ready (see
    :func:`robokin.ik.compiled.compile_in_background`). A one-shot verb never calls this."""
    from robokin.ik import compiled

    compiled.compile_in_background()


def fmt_number(v: float) -> str:
    """A number for people: 6 significant digits, no float noise (-7.8e-15 prints as 0)."""
    return f"{round_out(v, 9):.6g}"
