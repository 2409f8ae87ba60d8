"""``tools/dev.py``'s install and compile decisions, seen from outside: a copy of it in a temporary tree whose
``.venv/bin/python`` is a stand-in that logs what it is asked to run (so no environment is made, nothing is
installed or compiled), run as a person runs it (``python3 tools/dev.py test …``)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from robokin.ik.compiled import KERNEL_MODULES
from tests.conftest import ROOT
from tools import dev

INSTALL = "-m pip install"
COMPILE = "-m robokin.ik.compiled"


class Tree:
    """A repository with tools/dev.py, a pyproject.toml, the kernel's sources and a stand-in venv."""

    def __init__(self, tmp_path: Path) -> None:
        self.root = tmp_path / "repo"
        (self.root / "tools").mkdir(parents=True)
        shutil.copy(ROOT / "tools" / "dev.py", self.root / "tools" / "dev.py")
        (self.root / "pyproject.toml").write_text("[project]\nname = 'robokin'\n")
        self.ik = self.root / "robokin" / "ik"
        self.ik.mkdir(parents=True)
        for name in ("_jit.py", "_jit_closed.py", "_jit_parallel.py", "numeric.py"):
            (self.ik / name).write_text(f"# {name}\n")
        self.log = tmp_path / "ran.log"
        self.fail = tmp_path / "compile-fails"
        python = self.root / ".venv" / "bin" / "python"
        python.parent.mkdir(parents=True)
        python.write_text(f"#!/bin/sh\necho \"$*\" >> '{self.log}'\n"
                          f"case \"$*\" in *robokin.ik.compiled*) [ -e '{self.fail}' ] && exit 1;; esac\nexit 0\n")
        python.chmod(0o755)

    def test(self) -> list[str]:
        """``python3 tools/dev.py test -k x``: the commands the venv's python was asked to run."""
        self.log.write_text("")
        r = subprocess.run([sys.executable, str(self.root / "tools" / "dev.py"), "test", "-k", "x"],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        return self.log.read_text().splitlines()

    def edit(self, rel: str) -> None:
        path = self.root / rel
        path.write_text(path.read_text() + "# edited\n")


def ran(lines: list[str], what: str) -> bool:
    return any(what in ln for ln in lines)


@pytest.fixture
def tree(tmp_path: Path) -> Tree:
    return Tree(tmp_path)


def test_an_edited_kernel_source_is_compiled_again_without_a_reinstall(tree):
    first = tree.test()
    assert ran(first, INSTALL) and ran(first, COMPILE)  # a fresh venv: install, then compile
    again = tree.test()
    assert not ran(again, INSTALL) and not ran(again, COMPILE) and ran(again, "-m pytest")
    tree.edit("robokin/ik/_jit_closed.py")
    edited = tree.test()
    assert ran(edited, COMPILE) and not ran(edited, INSTALL)
    assert not ran(tree.test(), COMPILE)  # once
    tree.edit("robokin/ik/numeric.py")  # not the kernel's
    assert not ran(tree.test(), COMPILE)
    tree.edit("pyproject.toml")
    changed = tree.test()
    assert ran(changed, INSTALL) and ran(changed, COMPILE)


def test_a_stamp_from_before_the_kernel_digest_compiles_once(tree):
    tree.test()
    stamp = tree.root / ".venv" / ".robokin-installed"
    recorded = json.loads(stamp.read_text())
    assert recorded.pop("kernel") == dev.kernel_digest(tree.root)
    stamp.write_text(json.dumps(recorded))  # as the dev.py before the kernel's digest wrote it
    lines = tree.test()
    assert ran(lines, COMPILE) and not ran(lines, INSTALL)
    assert not ran(tree.test(), COMPILE)


def test_a_failed_compile_is_tried_again(tree):
    tree.fail.touch()
    assert ran(tree.test(), COMPILE)
    assert ran(tree.test(), COMPILE)
    tree.fail.unlink()
    assert ran(tree.test(), COMPILE)
    assert not ran(tree.test(), COMPILE)


def test_the_digested_sources_are_the_kernels_modules():
    assert sorted(p.stem for p in ROOT.glob(dev.KERNEL_SOURCES)) == sorted(KERNEL_MODULES)
