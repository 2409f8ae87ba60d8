#!/usr/bin/env python3
"""One entry point for a fresh machine with only Python 3.

    python3 tools/dev.py robokin ARGS...   # make .venv if needed, install robokin, run the CLI
    python3 tools/dev.py test [PYTEST ARGS] # make .venv if needed, install robokin[test], run ruff + pytest
    python3 tools/dev.py bench-ik [ARGS]   # run tools/bench_ik.py inside the venv
    python3 tools/dev.py bench-bus [ARGS]  # run tools/bench_bus.py inside the venv
    python3 tools/dev.py bench-move [ARGS] # run tools/bench_move.py inside the venv
    python3 tools/dev.py bench-skin [ARGS] # run tools/bench_skin.py inside the venv
    python3 tools/dev.py soak [ARGS]       # run tools/soak.py inside the venv (10 minutes by default)
    python3 tools/dev.py docs [ARGS]       # build the documentation into docs/_build/html (warnings are errors)

The virtual environment lives in ``.venv`` beside ``pyproject.toml``. It is (re)installed whenever
``pyproject.toml`` changes, so a fresh clone and an old checkout behave the same; ``test`` also compiles the IK
kernel again whenever its numba sources (``robokin/ik/_jit*.py``) changed since it last compiled it.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / ("python.exe" if os.name == "nt" else "python")
STAMP = VENV / ".robokin-installed"
KERNEL_SOURCES = "robokin/ik/_jit*.py"
"""The numba sources of the compiled IK kernel (``robokin.ik.compiled.KERNEL_MODULES``), relative to ROOT."""


def _say(msg: str) -> None:
    print(f"[dev] {msg}", file=sys.stderr, flush=True)


def _installed() -> dict:
    """What the stamp says is installed: ``{"pyproject": sha256, "extras": [...], "kernel": sha256}`` (the
    kernel's: its sources' digest when it was last compiled; empty when unknown)."""
    try:
        return json.loads(STAMP.read_text())
    except (OSError, ValueError):
        return {}


def kernel_digest(root: Path) -> str:
    """SHA-256 over the IK kernel's sources under ``root`` (each file's name and bytes, in name order)."""
    h = hashlib.sha256()
    for path in sorted(root.glob(KERNEL_SOURCES)):
        data = path.read_bytes()
        h.update(f"{path.name}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def decide(have: dict, now: dict, wanted: set[str], venv_exists: bool) -> tuple[set[str] | None, bool]:
    """What :func:`ensure_venv` does: (the extras to install, None when the install is current; whether to
    compile the IK kernel). ``have`` is the stamp, ``now`` the digests as the files are (``pyproject``,
    ``kernel``). A current install compiles only for ``test`` and only when the kernel's sources changed since
    its last compile; an install compiles whenever it installs ``test``."""
    same = have.get("pyproject") == now["pyproject"]
    if venv_exists and same and wanted <= set(have.get("extras", [])):
        return None, "test" in wanted and have.get("kernel") != now["kernel"]
    extras = wanted | set(have.get("extras", [])) if same else set(wanted)  # keep what is there
    return extras, "test" in extras


def ensure_venv(extras: str = "") -> None:
    """Create ``.venv`` and install the project (editable) with ``extras``, once per pyproject change; for
    ``test``, compile the IK kernel after an install and whenever its sources changed (:func:`decide`).

    ``robokin`` needs no extra (what moving needs: a fresh clone's first move costs little more than a bare
    ``pip install .``); ``test`` installs the test extras and compiles the IK kernel, where it pays."""
    have = _installed()
    now = {"pyproject": hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest(),
           "kernel": kernel_digest(ROOT)}
    install, compile_kernel = decide(have, now, {e for e in extras.split(",") if e}, PY.exists())
    if install is None and not compile_kernel:
        return
    stamp = {"pyproject": now["pyproject"], "extras": sorted(have.get("extras", []))}
    if install is None:
        stamp["kernel"] = have.get("kernel")
        _say("the IK kernel's sources (robokin/ik/_jit*.py) changed since it was compiled: compiling it again"
             if have.get("kernel") else "compiling the IK kernel (its last compile is not recorded; once)")
    else:
        if not PY.exists():
            _say(f"creating virtual environment in {VENV}")
            venv.EnvBuilder(with_pip=True).create(VENV)
        target = f".[{','.join(sorted(install))}]" if install else "."
        _say(f"installing robokin{target[1:]} and its dependencies (once; pip's own progress is quiet)")
        subprocess.run([str(PY), "-m", "pip", "install", "-q", "--disable-pip-version-check", "-e", target],
                       check=True, cwd=ROOT)
        stamp["extras"] = sorted(install)
        if compile_kernel:
            _say("compiling the IK kernel once (numba caches it beside the sources; a minute or two)")
    if compile_kernel:
        done = subprocess.run([str(PY), "-m", "robokin.ik.compiled"], check=False, cwd=ROOT)
        if done.returncode == 0:  # a compile that failed is tried again next time
            stamp["kernel"] = now["kernel"]
    STAMP.write_text(json.dumps({k: v for k, v in stamp.items() if v is not None}))


def _byte_compile(env: dict[str, str]) -> None:
    """Byte-compile our sources once and let the suite's processes keep their bytecode. With
    PYTHONDONTWRITEBYTECODE set (some machines and CI images set it) a fresh clone has no ``__pycache__``: each of
    the suite's ~400 ``python -m robokin`` children compiled robokin and drivers again (0.25 s CPU each, measured
    on a move) and each pytest worker rewrote every test module's asserts again (5 s). ``__pycache__`` is
    git-ignored."""
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    subprocess.run([str(PY), "-m", "compileall", "-q", "-j", "0", "robokin", "drivers", "tools", "tests"],
                   cwd=ROOT, env=env, check=False, stdout=subprocess.DEVNULL)


def main(argv: list[str]) -> int:
    if not argv or argv[0] in {"-h", "--help"}:
        print(__doc__)
        return 0
    verb, rest = argv[0], argv[1:]
    ensure_venv("" if verb == "robokin" else "test")
    env = dict(os.environ)
    if verb == "robokin":
        return subprocess.call([str(BIN / "robokin"), *rest], cwd=os.getcwd(), env=env)
    if verb == "test":
        rc = subprocess.call([str(PY), "-m", "ruff", "check", "robokin", "drivers", "tests", "tools"], cwd=ROOT)
        if rc != 0:
            _say("ruff found style problems (above)")
            return rc
        _byte_compile(env)
        # two workers per core (pytest-xdist): the suite's tests wait on simulated buses and child processes
        # in real time for over a third of their wall time (measured: 715 s of wall in tests against 452 s of CPU on
        # two workers), so two per core keep the cores busy. Given arguments (a file, -k …) run as they are in
        # one process unless they ask for workers themselves
        workers = [] if rest else ["-n", str(min(2 * (os.cpu_count() or 1), 8)), "--dist", "worksteal"]
        rc = subprocess.call([str(PY), "-m", "pytest", *workers, *rest], cwd=ROOT, env=env)
        if rc == 5:
            _say("pytest collected no tests: that is a failure here")
            return 1
        return rc
    if verb == "docs":
        out = ROOT / "docs" / "_build" / "html"
        rc = subprocess.call([str(PY), "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", *rest,
                              str(ROOT / "docs"), str(out)], cwd=ROOT, env=env)
        if rc == 0:
            _say(f"docs built: {out / 'index.html'}")
        return rc
    if verb in ("bench-ik", "bench-bus", "bench-move", "bench-skin", "soak"):
        script = ROOT / "tools" / f"{verb.replace('-', '_')}.py"
        return subprocess.call([str(PY), str(script), *rest], cwd=ROOT, env=env)
    print(f"unknown verb {verb!r}; choose one of: robokin, test, docs, bench-ik, bench-bus, bench-move, bench-skin, "
          "soak", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
