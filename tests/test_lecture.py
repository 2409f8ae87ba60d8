"""The lecture's worked examples (../shared/seed/kinematics-lecture-de.txt, §9.1.2-9.1.4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import robokin
from robokin.ik.numeric import newton_step
from tests.conftest import CONFIGS, arm_from_yaml

SQ3 = math.sqrt(3.0)


def three_link(l1: float, l2: float, l3: float) -> robokin.Arm:
    return arm_from_yaml(f"""
        name: lecture_fk
        units: {{length: m, angle: deg}}
        joints:
          - {{name: phi1, type: revolute, a: {l1}, alpha: 0, limits: [-360, 360]}}
          - {{name: phi2, type: revolute, a: {l2}, alpha: 0, limits: [-360, 360]}}
          - {{name: phi3, type: revolute, a: {l3}, alpha: 0, limits: [-360, 360]}}
    """)


def test_fk_three_link_every_joint_point():
    """§9.1.2: phi = (60, 270, 60) deg, l = (4, 6, 2): P2, P3, P4 as in the lecture."""
    arm = three_link(4, 6, 2)
    F = arm.frames(np.radians([60, 270, 60]))
    points = F[1:4, :2, 3]  # DH frames 1..3 sit at P2, P3, P4
    expected = [(2, 2 * SQ3), (2 + 3 * SQ3, 2 * SQ3 - 3), (2 + 4 * SQ3, 2 * SQ3 - 2)]
    np.testing.assert_allclose(points, expected, atol=1e-12)
    np.testing.assert_allclose(F[0][:3, 3], 0.0)  # P1 = (0, 0)


def two_link(convention: str) -> robokin.Arm:
    if convention == "standard":
        joints = """
          - {name: phi1, type: revolute, a: 10, alpha: 0, limits: [-180, 180]}
          - {name: phi2, type: revolute, a: 10, alpha: 0, limits: [-180, 180]}"""
        tool = ""
    else:  # the lecture's own ordering: link i's length sits before joint i+1; the last one is the tool
        joints = """
          - {name: phi1, type: revolute, a: 0, alpha: 0, limits: [-180, 180]}
          - {name: phi2, type: revolute, a: 10, alpha: 0, limits: [-180, 180]}"""
        tool = "tool: {xyz: [10, 0, 0]}"
    return arm_from_yaml(f"""
        name: lecture_2link
        units: {{length: m, angle: deg}}
        convention: {convention}
        {tool}
        joints:{joints}
    """)


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_two_link_closed_form_both_branches(convention: str):
    """§9.1.3: P1 = (0, 0), X = (10, 0), l1 = l2 = 10 → (phi1, phi2) ∈ {(-60, 120), (60, -120)} deg."""
    arm = two_link(convention)
    assert arm.planar2r is not None
    res = arm.ik([10.0, 0.0, 0.0])
    assert res.success and res.method == "analytic"
    got = sorted(tuple(np.round(np.degrees(s), 9)) for s in res.solutions)
    assert got == [(-60.0, 120.0), (60.0, -120.0)]
    for s in res.solutions:
        np.testing.assert_allclose(arm.fk(s)[:3, 3], [10, 0, 0], atol=1e-12)


def test_two_link_nearest_branch_and_annulus():
    arm = two_link("standard")
    near_up = arm.ik([10.0, 0.0, 0.0], q0=np.radians([50, -100]))
    np.testing.assert_allclose(np.degrees(near_up.q), [60, -120], atol=1e-9)
    near_down = arm.ik([10.0, 0.0, 0.0], q0=np.radians([-50, 100]))
    np.testing.assert_allclose(np.degrees(near_down.q), [-60, 120], atol=1e-9)
    assert arm.planar2r.annulus_m == (0.0, 20.0)
    far = arm.ik([20.5, 0.0, 0.0])
    assert not far.success and "unreachable" in far.reason
    off_plane = arm.ik([10.0, 0.0, 1.0])
    assert not off_plane.success and "plane" in off_plane.reason


def test_two_link_unequal_links_inner_hole():
    arm = arm_from_yaml("""
        name: uneven
        units: {length: m, angle: deg}
        joints:
          - {name: a, type: revolute, a: 10, limits: [-180, 180]}
          - {name: b, type: revolute, a: 4, limits: [-180, 180]}
    """)
    inside_hole = arm.ik([5.0, 0.0, 0.0])
    assert not inside_hole.success and "annulus [6, 14]" in inside_hole.reason
    ok = arm.ik([0.0, 7.0, 0.0])
    assert ok.success and len(ok.solutions) == 2


def newton_arm() -> robokin.Arm:
    return robokin.load_arm(CONFIGS / "lecture_planar_3link.yaml")


def test_newton_example_jacobian_columns():
    """§9.1.4: at phi0 = (0.6, 1.0, -0.7), X_old ≈ (230, 763) and D_f's columns ≈ (-363, 180), (-278, 56),
    (-78, 62) (mm per rad)."""
    arm = newton_arm()
    q0 = np.array([0.6, 1.0, -0.7])
    np.testing.assert_allclose(arm.fk(q0)[:2, 3] * 1000, [230, 763], atol=1.0)
    J_mm = arm.jacobian(q0)[:2] * 1000
    np.testing.assert_allclose(J_mm, [[-363, -278, -78], [180, 56, 62]], atol=1.0)
    assert np.all(arm.jacobian(q0)[2] == 0)  # a planar arm never moves the tool along z


def test_newton_example_one_step():
    """One pseudo-inverse step toward X_new = (350, 700) gives phi ≈ (0.295, 1.004, -0.834)."""
    arm = newton_arm()
    q0 = np.array([0.6, 1.0, -0.7])
    st = arm.chain.scalar_state(q0.tolist())
    J = arm.chain.scalar_jacobian(st, position_only=True)
    e = (np.array([0.350, 0.700, 0.0]) - np.array(st.p)).tolist()
    q1 = q0 + np.array(newton_step(J, e))
    np.testing.assert_allclose(q1, [0.295, 1.004, -0.834], atol=2e-3)
    # the step is the minimal-norm one: no other step with the same first-order effect is shorter
    Jm = np.array(J)[:2]
    step = q1 - q0
    null = np.linalg.svd(Jm)[2][-1]
    assert abs(step @ null) < 1e-9


def test_newton_solver_converges_on_the_example():
    arm = newton_arm()
    res = arm.ik([0.350, 0.700, 0.0], q0=[0.6, 1.0, -0.7], solver="newton")
    assert res.success and res.method == "newton"
    np.testing.assert_allclose(arm.fk(res.q)[:3, 3], [0.350, 0.700, 0.0], atol=1e-6)
