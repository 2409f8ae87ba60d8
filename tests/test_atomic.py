"""Files users keep are written atomically, with the permissions a plain write would give them."""

from __future__ import annotations

import os
import stat

import pytest

from robokin.atomic import write_text_atomic


def test_new_file_gets_the_umask_mode_and_an_existing_one_keeps_its_mode(tmp_path):
    old = os.umask(0o022)
    try:
        p = tmp_path / "motion.yaml"
        write_text_atomic(p, "a: 1\n")
        assert stat.S_IMODE(p.stat().st_mode) == 0o644 and p.read_text() == "a: 1\n"
        p.chmod(0o600)
        write_text_atomic(p, "a: 2\n")
        assert stat.S_IMODE(p.stat().st_mode) == 0o600 and p.read_text() == "a: 2\n"
    finally:
        os.umask(old)


def test_a_failed_write_leaves_the_old_file_and_no_temp_file(tmp_path):
    p = tmp_path / "cal.yaml"
    write_text_atomic(p, "old\n")

    class InterruptedWriteError(Exception):
        pass

    from robokin.atomic import write_bytes_atomic

    def fail(fh):
        fh.write(b"half")
        raise InterruptedWriteError

    with pytest.raises(InterruptedWriteError):
        write_bytes_atomic(p, fail)
    assert p.read_text() == "old\n" and sorted(x.name for x in tmp_path.iterdir()) == ["cal.yaml"]
