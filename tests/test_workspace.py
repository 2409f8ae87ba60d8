"""The workspace (issue 18 §3): the ``workspace:`` block's errors, the exact segment tests against brute force,
dense path checks, the floor under the OpenManipulator-X, and IK's preference for clear solutions."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import robokin
from robokin.errors import ConfigError
from robokin.model.yaml_lines import load_with_lines  # the config loader's line-keeping YAML reader
from robokin.workspace import (
    TOUCH_TOL_M,
    Obstacle,
    Workspace,
    WorkspaceError,
    WorkspaceFrame,
    blocked,
    blocked_target,
    check_path,
    check_pose,
    clearance,
    first_clear,
    first_contact,
    link_names,
    parse_workspace,
    prefer_clear,
    require_clear_path,
    workspace_drawing,
)
from robokin.workspace.geometry import point_box_signed_distance, segment_box_distance, segment_box_overlap
from tests.conftest import CONFIGS, arm_from_yaml, random_q

OMX = robokin.load_arm(CONFIGS / "openmanipulator_x.yaml")
MM = OMX.spec.length_unit

# A waist and two 200 mm links in the vertical plane, shoulder 100 mm above the base: for a point it has an
# elbow-up and an elbow-down answer (the waist kept to one side).
ELBOW_ARM = """\
name: elbow_arm
units: {length: mm, angle: deg}
joints:
  - {name: waist, type: revolute, a: 0, alpha: 90, d: 100, theta: 0, limits: [-90, 90]}
  - {name: shoulder, type: revolute, a: 200, alpha: 0, d: 0, theta: 0, limits: [-170, 170]}
  - {name: elbow, type: revolute, a: 200, alpha: 0, d: 0, theta: 0, limits: [-170, 170]}
"""

CAMERA = {"floor_z": 0, "keep_out": [{"name": "camera", "min": [150, -40, 0], "max": [250, 40, 120]}]}


def read(text: str, path: str = "arm.yaml") -> Workspace | None:
    """The ``workspace:`` block of a config text, read as the config loader will (with lines)."""
    top = load_with_lines(textwrap.dedent(text))
    return parse_workspace(top.get("workspace"), length_unit=MM, path=path, line=top.lines.get("workspace"))


def ws_mm(raw: dict) -> Workspace:
    out = parse_workspace(raw, length_unit=MM)
    assert out is not None
    return out


# ------------------------------------------------------------------------------------------------ parsing
def test_block_reads_in_config_units_to_metres():
    ws = read("""\
        workspace:
          floor_z: -12.5
          keep_out:
            - {name: camera, min: [150, -40, 0], max: [250, 40, 120]}
            - {name: wall, min: [-500, 300, -20], max: [500, 310, 600]}
        """)
    assert ws is not None
    assert ws.floor_z_m == pytest.approx(-0.0125)
    assert [b.name for b in ws.keep_out] == ["camera", "wall"]
    assert ws.keep_out[0].min_m == pytest.approx((0.15, -0.04, 0.0))
    assert ws.keep_out[1].max_m == pytest.approx((0.5, 0.31, 0.6))
    assert ws.as_dict(MM) == {"frame": "base", "floor_z": -12.5, "keep_out": [
        {"name": "camera", "min": [150, -40, 0], "max": [250, 40, 120]},
        {"name": "wall", "min": [-500, 300, -20], "max": [500, 310, 600]}]}
    assert ws.describe(MM) == ["floor (z = -12.5 mm)",
                               "keep-out box 'camera' (min [150, -40, 0], max [250, 40, 120] mm)",
                               "keep-out box 'wall' (min [-500, 300, -20], max [500, 310, 600] mm)"]


def test_a_world_frame_block_is_checked_against_where_the_base_stands_in_the_world():
    """``frame: world``: the floor at or below the base origin's world z, no box around it (here frame 0 stands
    at (40, 0, 100) mm in the world, as a config's ``base:`` may put it)."""
    origin = (0.04, 0.0, 0.1)
    ws = parse_workspace({"frame": "world", "floor_z": 60, "keep_out": [{"name": "a", "min": [-5, -5, -5],
                                                                         "max": [5, 5, 5]}]},
                         length_unit=MM, base_origin_world_m=origin)
    assert ws is not None and ws.frame is WorkspaceFrame.WORLD and ws.floor_z_m == pytest.approx(0.06)
    with pytest.raises(ConfigError, match=r"150 mm is above the base origin \(z = 100"):
        parse_workspace({"frame": "world", "floor_z": 150}, length_unit=MM, base_origin_world_m=origin)
    with pytest.raises(ConfigError, match=r"contains the base origin \(40, 0, 100\)"):
        parse_workspace({"frame": "world", "keep_out": [{"name": "b", "min": [0, -5, 90], "max": [50, 5, 110]}]},
                        length_unit=MM, base_origin_world_m=origin)
    # the same numbers in the base frame are judged against frame 0's origin, (0, 0, 0)
    with pytest.raises(ConfigError, match="60 mm is above the base origin"):
        parse_workspace({"floor_z": 60}, length_unit=MM, base_origin_world_m=origin)


def test_absent_block_is_none_and_empty_block_forbids_nothing():
    assert read("name: x\n") is None
    ws = read("workspace: {}\n")
    assert ws is not None and ws.empty and ws.describe(MM) == ["none"]


BAD = [
    ("workspace: [0]\n", 1, "workspace", "expected a mapping"),
    ("workspace:\n  flor_z: 0\n", 2, "workspace.flor_z", "unknown key 'flor_z'; did you mean 'floor_z'? "
                                                        "valid keys: frame, floor_z, keep_out"),
    ("workspace:\n  frame: up\n", 2, "workspace.frame", "expected one of base, world, got 'up'"),
    ("workspace:\n  floor_z: low\n", 2, "workspace.floor_z", "expected a number (mm), got 'low'"),
    ("workspace:\n  floor_z: .inf\n", 2, "workspace.floor_z", "expected a finite number (mm), got inf"),
    ("workspace:\n  floor_z: 5\n", 2, "workspace.floor_z", "5 mm is above the base origin"),
    ("workspace:\n  keep_out: {name: a}\n", 2, "workspace.keep_out", "expected a list of boxes"),
    ("workspace:\n  keep_out:\n    - {name: cam, min: [1, 2], max: [3, 4, 5]}\n", 3, "workspace.keep_out[0].min",
     "expected a list of 3 numbers [x, y, z] (mm), got [1, 2] (LineList)"),
    ("workspace:\n  keep_out:\n    - {name: cam, min: [100, 0, .nan], max: [200, 4, 5]}\n", 3,
     "workspace.keep_out[0].min[2]", "expected a finite number (mm), got nan"),
    ("workspace:\n  keep_out:\n    - {name: cam, min: [100, 0, 0], max: [200, 40, true]}\n", 3,
     "workspace.keep_out[0].max[2]", "expected a number (mm), got True (bool)"),
    ("workspace:\n  keep_out:\n    - name: cam\n      min: [250, -40, 0]\n      max: [150, 40, 120]\n", 4,
     "workspace.keep_out[0].min", "box 'cam': min x = 250 is not below max x = 150"),
    ("workspace:\n  keep_out:\n    - {name: cam, min: [100, 0, 0], max: [200, 0, 5]}\n", 3,
     "workspace.keep_out[0].min", "min y = 0 is not below max y = 0"),
    ("workspace:\n  keep_out:\n    - {name: cam, min: [100, 0, 0]}\n", 3, "workspace.keep_out[0].max",
     "missing; a keep-out box needs a name, min: [x, y, z] and max: [x, y, z]"),
    ("workspace:\n  keep_out:\n    - {name: cam, min: [100, 0, 0], max: [200, 9, 9], colour: red}\n", 3,
     "workspace.keep_out[0].colour", "unknown key 'colour'; valid keys: name, min, max"),
    ("workspace:\n  keep_out:\n    - {name: '', min: [100, 0, 0], max: [200, 9, 9]}\n", 3,
     "workspace.keep_out[0].name", "expected a non-empty text, got ''"),
    ("workspace:\n  keep_out:\n    - {name: cam, min: [100, 0, 0], max: [200, 9, 9]}\n"
     "    - {name: cam, min: [300, 0, 0], max: [400, 9, 9]}\n", 4, "workspace.keep_out[1].name",
     "duplicate box name 'cam' (also workspace.keep_out[0])"),
    ("workspace:\n  keep_out:\n    - {name: around, min: [-10, -10, -10], max: [10, 10, 10]}\n", 3,
     "workspace.keep_out[0]", "box 'around' contains the base origin (0, 0, 0)"),
]


@pytest.mark.parametrize(("text", "line", "key", "words"), BAD, ids=[b[2] + ":" + b[3][:20] for b in BAD])
def test_bad_block_is_one_line_naming_file_line_key_and_value(text, line, key, words):
    with pytest.raises(ConfigError) as err:
        read(text, path="configs/arm.yaml")
    msg = str(err.value)
    assert "\n" not in msg
    assert err.value.path == "configs/arm.yaml" and err.value.key == key and err.value.line == line
    assert msg.startswith(f"configs/arm.yaml:{line}: {key}: ")
    assert words in msg


def test_box_touching_the_base_origin_and_floor_at_the_base_are_allowed():
    ws = ws_mm({"floor_z": 0, "keep_out": [{"name": "plate", "min": [-50, -50, -10], "max": [50, 50, 0]}]})
    assert ws.floor_z_m == 0 and ws.keep_out[0].max_m[2] == 0


# ------------------------------------------------------------------------------------------------ geometry
coord = st.floats(-1.0, 1.0, allow_nan=False)
point = st.tuples(coord, coord, coord)


def _box(lo, hi):
    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    return lo, hi + 0.05  # no flat boxes


@settings(max_examples=300, deadline=None)
@given(point, point, point, point)
def test_slab_method_agrees_with_dense_sampling(a, b, c1, c2):
    a, b = np.array(a), np.array(b)
    lo, hi = _box(np.array(c1), np.array(c2))
    hit, t_in, t_out = segment_box_overlap(a, b, lo, hi)
    t = np.linspace(0.0, 1.0, 2001)
    pts = a + t[:, None] * (b - a)
    inside = np.all((pts > lo + 1e-9) & (pts < hi - 1e-9), axis=1)   # surely inside, not by rounding
    if inside.any():
        assert hit
    if hit:   # every point of [t_in, t_out] is in the box, and the sampled inside points lie in that interval
        for s in (t_in, t_out, (t_in + t_out) / 2):
            p = a + s * (b - a)
            assert np.all(p >= lo - 1e-9) and np.all(p <= hi + 1e-9)
        assert np.all((t[inside] >= t_in - 1e-9) & (t[inside] <= t_out + 1e-9))


@settings(max_examples=200, deadline=None)
@given(point, point, point, point)
def test_segment_box_distance_is_the_least_over_the_segment(a, b, c1, c2):
    a, b = np.array(a), np.array(b)
    lo, hi = _box(np.array(c1), np.array(c2))
    sd, t = segment_box_distance(a, b, lo, hi)
    ts = np.linspace(0.0, 1.0, 4001)
    dense = point_box_signed_distance(a + ts[:, None] * (b - a), lo, hi)
    step = float(np.linalg.norm(b - a)) / 4000
    assert float(sd) <= dense.min() + 1e-9                  # found a point at least as deep as any sample
    assert float(sd) >= dense.min() - step                 # and the distance is 1-Lipschitz along the segment
    assert float(point_box_signed_distance(a + t * (b - a), lo, hi)) == pytest.approx(float(sd), abs=1e-12)
    assert bool(segment_box_overlap(a, b, lo, hi)[0]) == (float(sd) <= 1e-9) or abs(float(sd)) < 1e-6


def test_straight_line_through_a_box_is_found_and_one_beside_it_is_not():
    lo, hi = np.array([0.15, -0.04, 0.0]), np.array([0.25, 0.04, 0.12])
    hit, t_in, t_out = segment_box_overlap(np.array([0.0, 0.0, 0.06]), np.array([0.4, 0.0, 0.06]), lo, hi)
    assert hit and t_in == pytest.approx(0.375) and t_out == pytest.approx(0.625)
    assert not segment_box_overlap(np.array([0.0, 0.05, 0.06]), np.array([0.4, 0.05, 0.06]), lo, hi)[0]
    # parallel to two slabs, and along a face: touching counts as meeting the closed box
    assert segment_box_overlap(np.array([0.2, 0.04, -1.0]), np.array([0.2, 0.04, 1.0]), lo, hi)[0]


# ------------------------------------------------------------------------------------------------ the arm
def test_link_names_follow_the_joint_axes():
    assert link_names(OMX) == ["link 1 (base → shoulder)", "link 2 (shoulder → elbow)", "link 3 (elbow → wrist)",
                               "link 4 (wrist → flange)", "tool (flange → tool point)"]
    panda = robokin.load_arm(CONFIGS / "panda.yaml")
    assert link_names(panda)[0] == "link 1 (base → joint1)" and link_names(panda)[-1] == "tool (joint7 → tool point)"


def test_tool_under_the_table_is_a_violation_and_above_it_is_not():
    floor = ws_mm({"floor_z": 0})
    below = OMX.ik([0.0, 0.0, -0.1])
    assert below.success
    v = check_pose(OMX, below.q, floor)
    assert v is not None and v.obstacle is Obstacle.FLOOR and v.depth_m > 0.05
    assert v.point_m[2] < -0.05 and v.link.startswith("link")
    assert "below the floor (z = 0 mm)" in v.message(MM)
    above = OMX.ik([0.2, 0.0, 0.1])
    assert above.success and check_pose(OMX, above.q, floor) is None
    assert clearance(OMX, above.q, floor) > 0 > clearance(OMX, below.q, floor)


def test_base_standing_on_the_floor_is_clear():
    floor = ws_mm({"floor_z": 0})
    rng = np.random.default_rng(3)
    qs = np.array([random_q(OMX, rng) for _ in range(300)])
    lowest = np.array([(OMX.frames(q)[1:, 2, 3]).min() for q in qs])
    for q, z in zip(qs, lowest):   # link 1 starts at the base origin, on the floor: only what is lower counts
        assert (check_pose(OMX, q, floor) is None) == (z >= -TOUCH_TOL_M)
    assert np.array_equal(blocked(OMX, qs, floor), lowest < -TOUCH_TOL_M)   # the batch says the same
    assert (lowest < 0).any() and (lowest > 0).any()


def test_floor_message_names_link_point_obstacle_and_where():
    floor = ws_mm({"floor_z": 0})
    start = OMX.ik([0.2, 0.0, 0.1]).q
    goal = OMX.ik([0.2, 0.0, -0.05], q0=start).q
    v = check_path(OMX, np.stack([start, goal]), floor, t_s=np.array([0.0, 4.0]))
    assert v is not None and v.sample == 0 and 0 < v.fraction < 1 and v.t_s == pytest.approx(4 * v.fraction)
    assert v.depth_m == pytest.approx(0.05, abs=2e-3)       # the tool's deepest, at the goal
    msg = v.message(MM)
    assert msg.startswith(f"{v.link} would reach z = -")
    assert f"mm, below the floor (z = 0 mm), at {v.fraction * 100:.0f} % of the move (t = {v.t_s:.2f} s)" in msg
    with pytest.raises(WorkspaceError) as err:
        require_clear_path(OMX, np.stack([start, goal]), floor)
    assert err.value.violation.link == v.link and "\n" not in str(err.value)
    assert isinstance(err.value, robokin.RobokinError)


def _sweep(q_mid: np.ndarray, deg: float) -> np.ndarray:
    a, b = q_mid.copy(), q_mid.copy()
    a[0], b[0] = -math.radians(deg), math.radians(deg)
    return np.stack([a, b])


def test_path_clear_at_its_samples_but_through_a_box_between_them_is_caught():
    ws = ws_mm(CAMERA)
    q_box = OMX.ik([0.2, 0.0, 0.05]).q                        # the tool inside the camera box
    path = _sweep(q_box, 60)                                  # waist from -60° to +60°: both ends beside it
    assert check_pose(OMX, path[0], ws) is None and check_pose(OMX, path[1], ws) is None
    v = check_path(OMX, path, ws)
    assert v is not None and v.obstacle is Obstacle.BOX and v.box is not None and v.box.name == "camera"
    assert 0.3 < v.fraction < 0.5                              # it enters before the middle, from the -y side
    assert "would enter keep-out box 'camera' (min [150, -40, 0], max [250, 40, 120] mm) at (" in v.message(MM)
    lo, hi = np.array(v.box.min_m), np.array(v.box.max_m)
    assert np.all(np.array(v.point_m) > lo) and np.all(np.array(v.point_m) < hi)
    assert check_path(OMX, _sweep(OMX.ik([0.2, 0.0, 0.2]).q, 60), ws) is None   # the same sweep over the top


def test_dense_check_finds_every_excursion_a_much_denser_brute_force_finds():
    ws = ws_mm({"floor_z": -20, "keep_out": [{"name": "post", "min": [100, -30, -20], "max": [160, 30, 90]}]})
    rng = np.random.default_rng(7)
    step = 2e-3
    found = 0
    for _ in range(12):
        path = np.array([random_q(OMX, rng, 0.05) for _ in range(3)])
        v = check_path(OMX, path, ws, max_step_m=step)
        fine = np.concatenate([path[k] + np.linspace(0, 1, 1500, endpoint=False)[:, None] * (path[k + 1] - path[k])
                               for k in range(len(path) - 1)])
        deepest = -np.min(clearance(OMX, fine, ws))
        if deepest > step / 2:
            assert v is not None, f"missed an excursion {deepest * 1000:.1f} mm deep"
        if v is not None:   # what it reports is real: at the configuration it names, that link is in
            assert check_pose(OMX, np.array(v.q), ws) is not None
            found += 1
    assert 0 < found < 12   # the sample has clear paths and paths that are not


def test_first_contact_says_what_check_path_says_without_the_search_for_the_deepest_point():
    """On random paths (and ones starting inside, allowed out): a contact exactly where check_path finds a
    violation, at the configuration where it enters, naming an obstacle that link is in there."""
    ws = ws_mm({"floor_z": -20, "keep_out": [{"name": "post", "min": [100, -30, -20], "max": [160, 30, 90]}]})
    rng = np.random.default_rng(11)
    found = 0
    for k in range(24):
        path = np.array([random_q(OMX, rng, 0.05) for _ in range(3)])
        inside = k % 2 == 1
        v = check_path(OMX, path, ws, allow_start_inside=inside)
        c = first_contact(OMX, path, ws, allow_start_inside=inside)
        assert (c is None) == (v is None)
        if c is not None and v is not None:
            found += 1
            assert c.link == link_names(OMX)[c.link_index]
            assert check_pose(OMX, np.array(v.q), ws) is not None
            assert c.message(MM).startswith(f"{c.link} would ")
            assert ("below the floor (z = -20 mm)" if c.obstacle is Obstacle.FLOOR
                    else "enter keep-out box 'post' (min [100, -30, -20], max [160, 30, 90] mm)") in c.message(MM)
    assert 0 < found < 24
    assert first_contact(OMX, np.zeros((2, OMX.dof)), None) is None


def test_clearance_is_the_signed_distance_to_the_nearest_obstacle():
    ws = ws_mm(CAMERA)
    q = OMX.home_q()
    gap_floor = OMX.frames(q)[1:, 2, 3].min()
    assert clearance(OMX, q, ws_mm({"floor_z": -10})) == pytest.approx(gap_floor + 0.010)
    assert clearance(OMX, q, None) == math.inf
    qs = np.stack([q, OMX.ik([0.2, 0.0, 0.05]).q])
    c = clearance(OMX, qs, ws)
    assert c.shape == (2,) and c[0] > 0 > c[1]


def test_prefer_clear_takes_elbow_up_when_elbow_down_dips_below_the_floor():
    arm = arm_from_yaml(ELBOW_ARM)
    floor = ws_mm({"floor_z": 0})
    target = np.array([0.30, 0.0, 0.02])
    res = arm.ik(target, all_solutions=True)
    assert res.success and len(res.solutions) >= 2
    elbow_z = [float(arm.frames(q)[2, 2, 3]) for q in res.solutions]
    assert min(elbow_z) < 0 < max(elbow_z)                     # one elbow under the table, one above
    down = res.solutions[int(np.argmin(elbow_z))]
    seed = down + 0.01                                         # a seed right at the elbow-down answer
    ordered = prefer_clear(arm, res.solutions, floor, seed)
    assert float(arm.frames(ordered[0])[2, 2, 3]) > 0          # elbow up first, though farther from the seed
    assert np.linalg.norm(ordered[0] - seed) > np.linalg.norm(down - seed)
    assert np.allclose(arm.fk(ordered[0])[:3, 3], target, atol=1e-5)
    q, v = first_clear(arm, res.solutions, floor, seed)
    assert q is not None and v is None and np.allclose(q, ordered[0])
    assert prefer_clear(arm, res.solutions, None, seed)[0] is not None   # no workspace: nearest first
    assert np.allclose(prefer_clear(arm, res.solutions, None, seed)[0], down)
    q, v = first_clear(arm, [down], floor, seed)
    assert q is None and v is not None and v.link == "link 2 (shoulder → elbow)"


def test_base_frame_is_where_the_workspace_lives():
    arm = arm_from_yaml(ELBOW_ARM.replace("joints:", "base: {xyz: [1000, 0, 500], rpy: [0, 0, 90]}\njoints:"))
    floor = ws_mm({"floor_z": 0})
    q = np.radians([0.0, -10.0, 0.0])                          # reaching down 10° from the shoulder: clear
    assert check_pose(arm, q, floor) is None
    q_low = np.radians([0.0, -40.0, 0.0])                      # 100 - 400·sin 40° < 0: below the base's floor
    v = check_pose(arm, q_low, floor)
    assert v is not None and v.point_m[2] == pytest.approx(0.1 - 0.4 * math.sin(math.radians(40)))


def test_drawing_is_corners_and_edges_in_the_world():
    ws = ws_mm(CAMERA)
    T = np.eye(4)
    T[:3, 3] = [1.0, 2.0, 3.0]
    d = workspace_drawing(ws, T_world_base=T, half_size_m=0.5)
    assert d.floor_corners_m is not None and d.floor_corners_m.shape == (4, 3)
    assert np.allclose(d.floor_corners_m[:, 2], 3.0)
    (box,) = d.boxes
    assert box.corners_m.shape == (8, 3) and box.edges_m.shape == (12, 2, 3) and box.faces_m.shape == (6, 4, 3)
    assert np.allclose(box.corners_m.min(axis=0), [1.15, 1.96, 3.0])
    assert np.allclose(box.corners_m.max(axis=0), [1.25, 2.04, 3.12])
    assert np.allclose(np.linalg.norm(box.edges_m[:, 1] - box.edges_m[:, 0], axis=1).reshape(-1, 1).T[0].min(),
                       0.08)
    assert np.allclose(box.centre_m, [1.2, 2.0, 3.06]) and np.allclose(box.size_m, [0.1, 0.08, 0.12])
    assert d.segments_m().shape == (16, 2, 3)
    assert workspace_drawing(None).segments_m().shape == (0, 2, 3)


def test_a_path_may_take_a_link_out_of_the_floor_it_starts_in_but_not_deeper():
    floor = ws_mm({"floor_z": 0})
    under = OMX.ik([0.2, 0.0, -0.03]).q                        # the arm rests with its tool 30 mm under the table
    clear = OMX.ik([0.2, 0.0, 0.1], q0=under).q
    deeper = OMX.ik([0.2, 0.0, -0.06], q0=under).q
    out = np.stack([under, clear])
    v = check_path(OMX, out, floor)
    assert v is not None and v.fraction == 0.0 and v.message(MM).endswith(", at the start of the move")
    assert check_path(OMX, out, floor, allow_start_inside=True) is None
    v = check_path(OMX, np.stack([under, deeper]), floor, allow_start_inside=True)
    assert v is not None and 0 < v.fraction < 0.5 and v.depth_m == pytest.approx(0.06, abs=2e-3)
    back = np.stack([under, clear, under])                     # out, then in again: that counts
    v = check_path(OMX, back, floor, allow_start_inside=True)
    assert v is not None and v.fraction > 0.5


def test_a_target_below_the_floor_or_in_a_box_is_refused_before_ik():
    ws = ws_mm(CAMERA)
    assert blocked_target(OMX, [0.0, 0.0, -0.1], ws) == "the target (0.0, 0.0, -100.0) mm is below the floor (z = 0 mm)"
    assert blocked_target(OMX, [0.2, 0.0, 0.1], ws) == ("the target (200.0, 0.0, 100.0) mm is inside keep-out box "
                                                       "'camera' (min [150, -40, 0], max [250, 40, 120] mm)")
    assert blocked_target(OMX, [0.2, 0.0, 0.2], ws) is None
    assert blocked_target(OMX, [0.2, 0.0, 0.12], ws) is None          # on the box's lid: touching
    raised = arm_from_yaml(ELBOW_ARM.replace("joints:", "base: {xyz: [0, 0, 500]}\njoints:"))
    assert blocked_target(raised, [0.3, 0.0, 0.45], ws_mm({"floor_z": 0})) is not None   # world z 450: base z -50
