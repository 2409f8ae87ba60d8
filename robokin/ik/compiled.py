"""When IK and FK run on the compiled kernel (:mod:`robokin.ik._jit`, numba) and when on plain Python.

Both paths give the same answers (to rounding); the compiled one is 10–50× faster per solve but costs
~0.5 s to load (importing numba and its cached machine code) and, the first time on a machine, some
seconds to compile. So nothing loads it at ``import robokin``; a process gets it:

* at once with ``ROBOKIN_COMPILED=1`` in the environment, or after :func:`load`;
* by itself (``ROBOKIN_COMPILED`` unset or ``auto``) once the process has spent :data:`AUTO_AFTER_S` of
  wall time in pure-Python IK (about what loading costs: the ski-rental rule, never more than twice the
  best choice made in hindsight; the first solve, which imports scipy's LAPACK, is not counted), or at the
  first ``ik_batch`` of :data:`AUTO_BATCH_ROWS` targets or more — a one-shot CLI call or a short planned
  line never pays the load, a program that solves thousands of targets soon stops paying Python;
* never with ``ROBOKIN_COMPILED=0``, or where numba is not installed (``pip install robokin[fast]``).
"""

from __future__ import annotations

import os
import time
from types import ModuleType

AUTO_AFTER_S = 0.5
"""Seconds of pure-Python IK after which a process in ``auto`` mode loads the compiled kernel."""
AUTO_BATCH_ROWS = 64
"""An ``ik_batch`` of at least this many targets loads the compiled kernel in ``auto`` mode."""

_state: dict[str, object] = {"kernel": None, "failed": None, "spent_s": 0.0, "mode": None, "solves": 0}
_MODES = ("0", "1", "auto")


def mode() -> str:
    """``0`` (never), ``1`` (always) or ``auto``: :func:`set_mode`'s, else ``ROBOKIN_COMPILED``'s at first use."""
    m = _state["mode"]
    if m is None:
        value = os.environ.get("ROBOKIN_COMPILED", "auto").strip().lower()
        m = _state["mode"] = value if value in _MODES else "auto"
    return m  # type: ignore[return-value]


def set_mode(value: str) -> None:
    """Override ``ROBOKIN_COMPILED`` for this process: ``"0"``, ``"1"`` or ``"auto"``."""
    if value not in _MODES:
        raise ValueError(f"compiled mode must be one of: {', '.join(_MODES)}; got {value!r}")
    _state["mode"] = value


def load() -> ModuleType | None:
    """Import (and, on first use on this machine, compile) the kernel; None when numba is missing or the
    mode is ``0``. Why it is missing is kept for :func:`why_not`."""
    if mode() == "0":
        return None
    kernel = _state["kernel"]
    if kernel is not None:
        return kernel  # type: ignore[return-value]
    if _state["failed"] is not None:
        return None
    try:
        from robokin.ik import _jit, _jit_closed
    except ImportError as exc:  # numba absent (or broken): the pure-Python path serves
        _state["failed"] = f"numba not importable ({exc})"
        return None
    _state["kernel"], _state["closed"] = _jit, _jit_closed
    return _jit


def closed_forms() -> ModuleType | None:
    """The compiled closed forms (:mod:`robokin.ik._jit_closed`), once :func:`load` has run."""
    return None if _state["mode"] == "0" else _state.get("closed")  # type: ignore[return-value]


def why_not() -> str | None:
    """Why the compiled kernel is not in use (None when it is)."""
    if mode() == "0":
        return "disabled (ROBOKIN_COMPILED=0)"
    if _state["kernel"] is not None:
        return None
    return _state["failed"] or "not loaded yet (auto mode: loads after sustained IK work)"  # type: ignore[return-value]


def loaded() -> ModuleType | None:
    """The kernel if it is loaded and not disabled; never loads it."""
    return None if _state["mode"] == "0" else _state["kernel"]  # type: ignore[return-value]


def for_solve() -> ModuleType | None:
    """The kernel for one IK or FK call, loading it when the policy says so (None: plain Python)."""
    kernel = _state["kernel"]
    if kernel is not None:
        return None if _state["mode"] == "0" else kernel  # type: ignore[return-value]
    m = mode()
    if m == "1" or (m == "auto" and _state["spent_s"] >= AUTO_AFTER_S):  # type: ignore[operator]
        return load()
    return None


def for_batch(rows: int) -> ModuleType | None:
    """The kernel for an ``ik_batch`` of ``rows`` targets, loading it when the policy says so."""
    if _state["kernel"] is None and rows >= AUTO_BATCH_ROWS and mode() == "auto":
        return load()
    return for_solve()


def note_python_time(t0: float) -> None:
    """Count the wall time since ``t0`` (``time.perf_counter()``) as pure-Python IK work (but not the
    process's first solve, which carries one-off imports)."""
    _state["solves"] += 1  # type: ignore[operator]
    if _state["solves"] > 1:  # type: ignore[operator]
        _state["spent_s"] += time.perf_counter() - t0  # type: ignore[operator]
