"""``--sim-mounting`` on the verbs that talk to servos: the in-process simulated servos are mounted as the file
says, so the config alone reads the hidden zeros and directions back."""

from __future__ import annotations

import json

import pytest

from robokin.cli import run
from tests.conftest import CONFIGS

OMX = CONFIGS / "openmanipulator_x.yaml"


def test_pose_reads_the_hidden_mounting(tmp_path, capsys):
    m = tmp_path / "mount.yaml"
    # true 0 sits 256 ticks (22.5 deg) above the config's zero tick; the shoulder is mounted reversed
    m.write_text("joints: {waist: {zero_tick: 2304, direction: 1}, shoulder: {zero_tick: 1792, direction: -1}}\n")
    assert run(["pose", str(OMX), "--sim", "--sim-mounting", str(m), "--json"]) == 0
    joints = json.loads(capsys.readouterr().out)["joints"]
    assert joints[:2] == pytest.approx([22.5, -22.5], abs=1e-6)
    assert joints[2:] == pytest.approx([0.0, 0.0], abs=1e-6)


def test_sim_mounting_needs_sim(tmp_path, capsys):
    m = tmp_path / "mount.yaml"
    m.write_text("joints: {}\n")
    assert run(["pose", str(OMX), "--port", "/dev/null", "--sim-mounting", str(m)]) == 2
    assert "--sim-mounting needs --sim" in capsys.readouterr().err
