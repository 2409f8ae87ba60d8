"""The CLI contract: verbs, flags, JSON keys, exit codes, one-line errors without tracebacks."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

import robokin
from robokin.cli import run
from tests.conftest import CONFIGS, ROOT

OMX = str(CONFIGS / "openmanipulator_x.yaml")
UR5 = str(CONFIGS / "ur5.yaml")


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = run(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_check_prints_table_and_reach(capsys):
    code, out, _ = cli(capsys, "check", OMX)
    assert code == 0
    for part in ("openmanipulator_x", "waist", "XM430-W350", "reach", "[-162, 162] deg"):
        assert part in out


def test_check_refuses_unknown_servo_models(capsys, tmp_path):
    cfg = tmp_path / "arm.yaml"
    cfg.write_text("name: x\njoints:\n  - {name: a, type: revolute, a: 0.1, limits: [-90, 90], "
                   "servo: {id: 1, model: XM430-W999}}\n")
    code, out, err = cli(capsys, "check", str(cfg))
    assert code == 2 and "joints[0].servo.model" in err and "did you mean XM430-W" in err


def test_check_json(capsys):
    code, out, _ = cli(capsys, "check", UR5, "--json")
    data = json.loads(out)
    assert code == 0 and data["valid"] and data["dof"] == 6 and len(data["joints"]) == 6
    assert data["units"] == {"length": "mm", "angle": "deg"}
    assert data["joints"][1]["a"] == -425.0


def test_fk_json_contract(capsys):
    code, out, _ = cli(capsys, "fk", OMX, "0", "0", "0", "0", "--json")
    data = json.loads(out)
    assert code == 0
    assert {"position", "rotation", "frames"} <= data.keys()
    np.testing.assert_allclose(data["position"], [274.0, 0.0, 205.0], atol=1e-2)
    assert len(data["rotation"]) == 3 and len(data["frames"]) == 6
    assert [f["name"] for f in data["frames"]] == ["base", "waist", "shoulder", "elbow", "wrist", "tool"]


def test_fk_negative_values_and_human_output(capsys):
    code, out, _ = cli(capsys, "fk", OMX, "-30", "-20.5", "10", "-5")
    assert code == 0 and "tool position" in out and "mm" in out


def test_ik_json_contract_and_round_trip(capsys):
    code, out, _ = cli(capsys, "ik", OMX, "200", "-50", "100", "--json")
    data = json.loads(out)
    assert code == 0 and data["success"] is True
    assert {"success", "joints", "position_error"} <= data.keys()
    assert data["position_error"] < 1e-3  # mm
    arm = robokin.load_arm(OMX)
    q = arm.spec.from_config_units(np.array(data["joints"]))
    np.testing.assert_allclose(arm.fk(q)[:3, 3] * 1000, [200, -50, 100], atol=1e-3)


def test_ik_all_lists_both_planar_branches(capsys, tmp_path):
    cfg = tmp_path / "two.yaml"
    cfg.write_text("name: two\nunits: {length: m, angle: deg}\njoints:\n"
                   "  - {name: a, type: revolute, a: 10, limits: [-180, 180]}\n"
                   "  - {name: b, type: revolute, a: 10, limits: [-180, 180]}\n")
    code, out, _ = cli(capsys, "ik", str(cfg), "10", "0", "0", "--all", "--json")
    data = json.loads(out)
    assert code == 0 and sorted(map(tuple, data["solutions"])) == [(-60.0, 120.0), (60.0, -120.0)]


def test_ik_with_rpy_and_seed(capsys):
    code, out, _ = cli(capsys, "ik", UR5, "300", "200", "100", "--rpy", "180", "0", "0",
                       "--seed", "50", "-90", "-140", "-30", "90", "-40", "--json")
    data = json.loads(out)
    assert code == 0 and data["success"] and data["orientation_error"] < 1e-4
    assert abs(data["joints"][0] - 51.3116) < 1e-3  # the branch next to the seed


@pytest.mark.parametrize(("argv", "code", "needle"), [
    (["ik", OMX, "2000", "0", "0"], 1, "unreachable"),
    (["ik", OMX, "200", "0", "abc"], 2, "invalid float value: 'abc'"),
    (["ik", OMX, "200", "0", "100", "--seed", "0", "0", "0"], 2, "has 4 joints"),
    (["ik", OMX, "200", "0", "100", "--seed", "0", "0", "0", "500"], 2, "outside its limits [-102.6, 117] deg"),
    (["ik", OMX, "200", "0", "nan"], 2, "finite"),
    (["fk", OMX, "0", "0", "0"], 2, "has 4 joints"),
    (["fk", OMX, "0", "0", "0", "500"], 2, "outside its limits"),
    (["fk", str(CONFIGS / "missing.yaml"), "0"], 2, "no such file"),
    (["check", __file__], 2, "YAML syntax error"),
    (["frobnicate"], 2, "invalid choice"),
])
def test_bad_input_one_line_error(capsys, argv, code, needle):
    got, out, err = cli(capsys, *argv)
    assert got == code
    assert needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert out == ""


def test_unreachable_json_reports_failure(capsys):
    code, out, _err = cli(capsys, "ik", OMX, "2000", "0", "0", "--json")
    data = json.loads(out)
    assert code == 1 and data["success"] is False and "unreachable" in data["reason"]


def test_console_script_and_module_entry_points():
    r = subprocess.run([sys.executable, "-m", "robokin", "ik", OMX, "200", "0", "100", "--json"],
                       capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0 and json.loads(r.stdout)["success"]
    r = subprocess.run([sys.executable, "-m", "robokin", "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "check" in r.stdout and "Examples" in r.stdout
    r = subprocess.run([sys.executable, "-m", "robokin", "check", "/nonexistent.yaml"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_the_cli_loads_the_fitting_libraries_only_for_the_verbs_that_fit():
    """Every `robokin` verb is a process that imports the CLI: scipy.optimize and ruamel.yaml (the kinematic
    calibration's, ~0.5 s on a small machine) load only when calibrate-kinematics or sample-kinematics runs."""
    code = ("import sys; import robokin.cli; "
            "print(sorted(m for m in ('scipy.optimize', 'ruamel.yaml', 'robokin.calibration.kinematic_io') "
            "if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr


def test_a_command_builds_and_imports_only_its_own_verb_group():
    """`robokin VERB` builds the parsers of VERB's group only and imports only the libraries that group needs;
    `robokin --help` (and the reference) has every verb, in VERB_GROUPS' order."""
    from robokin.cli import VERB_GROUPS, build_parser
    from robokin.cli.common import CliError

    def verbs(parser) -> list[str]:  # the choices argparse lists when a verb is unknown
        with pytest.raises(CliError, match="invalid choice") as refused:
            parser.parse_args(["frobnicate"])
        return re.findall(r"'([a-z-]+)'", str(refused.value).split("choose from", 1)[1])

    assert verbs(build_parser()) == [v for group in VERB_GROUPS.values() for v in group]
    for group in VERB_GROUPS.values():
        for verb in group:
            assert verbs(build_parser(verb)) == list(group)
    code = ("import sys; from robokin.cli import run; rc = run(['fk', sys.argv[1], '0', '0', '0', '0', '--json']); "
            "print(rc, sorted(m for m in ('drivers.bus', 'drivers.feetech', 'robokin.session', 'robokin.urdf', "
            "'robokin.calibration.servo', 'robokin.cli.bus', 'robokin.cli.teach') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code, OMX], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.stdout.strip().splitlines()[-1] == "0 []", r.stdout + r.stderr


def test_options_may_stand_between_a_verbs_positionals(capsys):
    """`move CONFIG --sim X Y Z` is `move CONFIG X Y Z --sim` (argparse alone gave the optional CONFIG's place to
    X and called the config path an invalid float); the unreachable target is refused before any bus opens."""
    for argv in (["move", OMX, "--sim", "2000", "0", "0"], ["move", "--sim", OMX, "2000", "0", "0"],
                 ["move", OMX, "2000", "0", "0", "--sim"]):
        code, out, err = cli(capsys, *argv)
        assert code == 1 and "invalid float" not in err and "reach" in err, err
