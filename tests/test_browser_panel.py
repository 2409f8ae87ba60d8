"""The panel in a real headless browser (Debian's chromium, software WebGL, driven by Playwright) against a
simulated arm: what the page shows is read from the page, what the arm did from the servos (their memory, and
over the bus with the SDK). Screenshots are kept under tests/artifacts/.

Skipped, saying why, where no browser can be started (no Playwright, no /usr/bin/chromium)."""

from __future__ import annotations

import io
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from drivers.control_table import Register
from robokin.session.arm_session import connect
from tests.conftest import CONFIGS, ROOT, wait_for

OMX = CONFIGS / "openmanipulator_x.yaml"
ARTIFACTS = ROOT / "tests" / "artifacts"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
BROWSER_ARGS = ["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
                "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 820, "height": 620}
"""Small enough to keep software WebGL cheap on two shared cores, large enough for the GUI panel."""
WAIT_S = 60.0
GOAL_POSITION = 116  # X series (ROBOTIS e-manual)
"""Upper bound for any awaited condition (a loaded two-core machine); conditions usually hold in < 1 s."""


def _launch():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("browser tests: Playwright for Python is not installed (pip install playwright)")
    if not Path(CHROMIUM).exists():
        pytest.skip(f"browser tests: no chromium at {CHROMIUM} (apt-get install chromium)")
    try:
        pw = sync_playwright().start()
    except Exception as exc:  # Playwright's driver cannot run here
        pytest.skip(f"browser tests: Playwright would not start: {str(exc).splitlines()[0]}")
    try:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
    except Exception as exc:  # a browser that cannot start here: say so and skip
        pw.stop()
        pytest.skip(f"browser tests: chromium would not start: {str(exc).splitlines()[0]}")
    return pw, browser


def servo_joints(session) -> np.ndarray:
    """Joint values straight from the simulated servos' memory (not through the panel)."""
    return np.array([m.from_ticks(session.sim.servo(m.servo_id).get(Register.PRESENT_POSITION))
                     for m in session.mappings])


def goal_writes(session, since: int) -> list:
    """Goal Position writes (WRITE or SYNC_WRITE at GOAL_POSITION) the servos received after log entry ``since``."""
    out = []
    for ins in list(session.sim.log)[since:]:
        if ins.inst in (0x03, 0x83) and len(ins.params) >= 2 and ins.params[0] | ins.params[1] << 8 == GOAL_POSITION:
            out.append(ins)
    return out


class Page:
    """A Playwright page on the panel, with the few gestures the tests need."""

    def __init__(self, page) -> None:
        self.page = page
        self.errors: list[str] = []
        page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(str(e)))

    def text(self, fragment: str, timeout_s: float = WAIT_S):
        """Wait for ``fragment`` to show; on a timeout, keep a screenshot and say what the page shows."""
        loc = self.page.get_by_text(fragment).first
        try:
            loc.wait_for(timeout=timeout_s * 1000)
        except Exception:
            shot = self.shot("failed_" + "".join(c if c.isalnum() else "_" for c in fragment)[:40])
            shown = " | ".join(" ".join(t.split()) for t in self.page.locator("p").all_inner_texts())
            raise AssertionError(f"{fragment!r} did not show in {timeout_s:.0f} s (screenshot {shot}); "
                                 f"the page shows: {shown[:1500]}") from None
        return loc

    def tab(self, name: str) -> None:
        self.page.get_by_role("tab", name=name).click()

    def row(self, label: str):
        """The GUI row of the control labelled ``label``."""
        return self.page.locator(f"xpath=//label[normalize-space(.)='{label}']"
                                 "/ancestor::div[contains(@class,'mantine-Flex-root')][1]")

    def number(self, label: str, value: float, echo: str | None = None) -> None:
        """Type into the number input of a labelled control (a number field or a slider's box), then wait for
        ``echo``: the page's own line saying what the server now holds. (viser's page sends all inputs
        through one 50 ms throttle that keeps only the newest message: typing on before the echo can lose an
        edit, as it can for a person who types fast; robokin.panel.target_ui explains.)"""
        box = self.row(label).locator("input.mantine-NumberInput-input").first
        text = f"{value:g}"
        box.fill(text, force=True)  # no wait for a "stable" element (see click)
        if echo is not None:
            self.text(echo)

    def target(self, xyz_mm, speed_mm_s: float | None = None) -> str:
        """Type a target (and speed) on the Target tab, each field once its echo shows; returns the Move
        button's label for it."""
        if speed_mm_s is not None:
            self.number("speed [mm/s]", speed_mm_s, f"speed {speed_mm_s:g} mm/s" if speed_mm_s > 0
                        else "as fast as the joint limits allow")
        for axis, v in zip("XYZ", xyz_mm):
            self.number(f"{axis} [mm]", v, f"{axis} {v:g}," if axis != "Z" else f"Z {v:g} mm")
        return f"Move to [{', '.join(f'{v:g}' for v in xyz_mm)}] mm"

    def type_text(self, label: str, text: str, echo: str | None = None) -> None:
        """Type into a text field, then wait for ``echo`` (see number)."""
        self.row(label).locator("input").first.fill(text, force=True)
        if echo is not None:
            self.text(echo)

    def select(self, label: str, option: str) -> None:
        """Pick ``option`` in the dropdown called ``label``."""
        self.row(label).locator("input").first.click(force=True)
        self.page.get_by_role("option", name=option, exact=True).first.click(force=True)

    def readout_row(self, joint: str) -> str:
        """The Arm tab's live readout row of ``joint``, as text ("waist 30 deg")."""
        row = self.page.locator("tr").filter(has=self.page.locator("td", has_text=joint)).first
        return " ".join(row.inner_text().split())

    def button(self, name: str | re.Pattern):
        """The visible button called ``name`` (every tab has its own Stop); a pattern matches its label."""
        return self.page.get_by_role("button", name=name, exact=True).filter(visible=True).first

    def click(self, name: str) -> None:
        """Click the button through the DOM: a pointer click waits for input frames, which cost seconds on a
        software-rendered page that redraws the arm 25 times a second (callers check enabled-ness)."""
        b = self.button(name)
        b.wait_for(timeout=WAIT_S * 1000)
        b.dispatch_event("click")

    def disabled(self, name: str | re.Pattern) -> bool:
        return self.button(name).is_disabled()

    def shot(self, name: str) -> Path:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        path = ARTIFACTS / f"panel_{name}.png"
        self.page.screenshot(path=str(path))
        return path


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    pw, browser = _launch()
    try:
        yield browser
    finally:
        browser.close()
        pw.stop()


@pytest.fixture(scope="module")
def panel() -> Iterator[object]:
    from robokin.panel import Panel

    session = connect(OMX, sim=True)
    p = Panel(session, http_port=0, token="t0ken-for-the-test")  # as off loopback: pages need the token
    try:
        yield p
    finally:
        p.close()
        session.close()


@pytest.fixture(scope="module")
def page(browser, panel) -> Iterator[Page]:
    ctx = browser.new_context(viewport=VIEWPORT)
    pg = Page(ctx.new_page())
    pg.page.goto(panel.url)  # the printed URL carries the token: no prompt
    pg.text("this page controls the arm")
    try:
        yield pg
    finally:
        ctx.close()


def test_page_loads_without_console_errors_and_draws_the_arm(page, panel):
    page.text("live ")
    wait_for(lambda: panel.achieved_rate_hz > 0, "the live loop")
    box = page.page.locator("canvas").first.bounding_box()
    assert box and box["width"] > 100 and box["height"] > 100

    from PIL import Image  # pillow: in the test extra (and a dependency of viser's imageio)

    def drawn() -> bool:
        png = page.page.screenshot(clip=box)  # the canvas region, as the user sees it
        rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
        r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
        links = np.count_nonzero((b > r + 60) & (b > g + 30))  # the live arm's blue links
        return float(rgb.mean(axis=2).std()) > 5.0 and links > 50

    wait_for(drawn, "a non-blank 3D canvas (pixel standard deviation > 5) showing the arm's blue links")
    page.shot("loaded")
    assert page.errors == []
    for name in panel.arm.joint_names:  # every joint by its config name, in config units
        assert page.readout_row(name) == f"{name} 0 deg"
    page.text("tool [274, 0, 205] mm")


def test_joint_slider_moves_the_simulated_servo(page, panel):
    session = panel.session
    page.tab("Arm")
    page.number("waist [deg]", 30)
    target = np.radians(30.0)
    wait_for(lambda: abs(servo_joints(session)[0] - target) < np.radians(0.3), "servo 11 at 30 deg")
    page.text("jogged")
    q_sdk = session.read_joints()  # over the bus, through dynamixel-sdk
    assert abs(q_sdk[0] - target) < np.radians(0.3)
    assert np.allclose(q_sdk[1:], 0.0, atol=np.radians(0.3))
    def shown() -> bool:
        name, value, unit = page.readout_row("waist").split()
        return unit == "deg" and abs(float(value) - 30.0) < 0.1  # a tick is 0.088 deg

    wait_for(shown, "the readout to show waist at 30 deg")
    page.shot("jogged")


def test_the_ik_solution_is_shown_rounded_to_the_configs_units(page, panel):
    """The page shows IK's joint values to 0.01 deg (the config's unit), each with its unit: a target whose wrist
    solution is 3.22736 deg reads "wrist 3.23 deg" (4 significant digits showed 3.227)."""
    page.tab("Target")
    page.target(np.array([5.0, 0.0, 400.0]))
    line = " ".join(page.text("IK: solution").inner_text().split())
    joints = dict(re.findall(r"(\w+) (-?[\d.]+) deg", line))
    assert set(joints) == {"waist", "shoulder", "elbow", "wrist"}, line
    assert joints["wrist"] == "3.23" and joints["waist"] == "0", line
    assert all(len(v.partition(".")[2]) <= 2 for v in joints.values()), line


def test_typed_target_moves_the_tool_there(page, panel):
    session = panel.session
    page.tab("Target")
    target_mm = np.array([200.0, -40.0, 120.0])
    move = page.target(target_mm)
    page.text("IK: solution")
    wait_for(lambda: not page.disabled(move), "Move enabled")
    page.shot("target_preview")
    page.click(move)
    page.text("reached [")
    p_servos = session.arm.fk(servo_joints(session))[:3, 3] * 1000
    assert np.linalg.norm(p_servos - target_mm) < 2.0, p_servos
    p_sdk = session.arm.fk(session.read_joints())[:3, 3] * 1000
    assert np.linalg.norm(p_sdk - target_mm) < 2.0, p_sdk
    page.shot("target_reached")


def test_out_of_reach_target_shows_the_reason_and_moves_nothing(page, panel):
    session = panel.session
    page.tab("Target")
    before = len(session.sim.log)
    q_before = servo_joints(session)
    page.number("X [mm]", 2000, "X 2000,")
    page.text("unreachable")
    page.text("no solution")
    assert page.disabled(re.compile(r"^Move to \[2000, "))  # the button names the target it has no way to
    page.shot("unreachable")
    assert goal_writes(session, before) == []
    np.testing.assert_allclose(servo_joints(session), q_before, atol=1e-9)


def test_stop_decelerates_and_holds(page, panel):
    session = panel.session
    page.tab("Target")
    q_start = servo_joints(session)
    start = session.arm.fk(q_start)[:3, 3] * 1000
    far = np.array([-20.0, 220.0, 60.0])
    move = page.target(far, speed_mm_s=80)  # a move of seconds: time to press Stop on the way
    page.text("IK: solution")
    wait_for(lambda: not page.disabled(move), "Move enabled")
    before = len(session.sim.log)
    page.click(move)
    wait_for(lambda: len(goal_writes(session, before)) > 10, "the goal stream to begin")
    wait_for(lambda: np.max(np.abs(servo_joints(session) - q_start)) > np.radians(3), "the arm to be on its way")
    page.click("Stop")
    page.text("stopped: interrupted")
    wait_for(lambda: not session.moving, "the move to end")
    ids = session.ids
    goal = {i: session.sim.servo(i).get(Register.GOAL_POSITION) for i in ids}
    wait_for(lambda: all(abs(session.sim.servo(i).get(Register.PRESENT_POSITION) - goal[i]) <= 1 for i in ids),
             "the servos to settle on their held goals")
    assert all(session.sim.servo(i).get(Register.TORQUE_ENABLE) == 1 for i in ids)  # holding, torque on
    assert {i: session.sim.servo(i).get(Register.GOAL_POSITION) for i in ids} == goal
    p_hold = session.arm.fk(servo_joints(session))[:3, 3] * 1000
    assert np.linalg.norm(p_hold - far) > 10.0  # it stopped on the way...
    assert np.linalg.norm(p_hold - start) > 5.0  # ...after it had started
    page.shot("stopped")
    page.number("speed [mm/s]", 0, "as fast as the joint limits allow")


def test_registers_by_name_read_write_and_errors_where_they_happen(page, panel):
    session = panel.session
    page.tab("Registers")
    page.click("Read table")
    page.text("present_position")
    row = page.page.locator("tr").filter(has=page.page.locator("td", has_text="velocity_limit")).first
    vl = session.sim.servo(11).get(Register.VELOCITY_LIMIT)
    si = f"{vl * 0.229 * 2 * np.pi / 60:.6g} rad/s"  # 0.229 rpm a unit (e-manual)
    assert " ".join(row.inner_text().split()) == f"44 velocity_limit {vl} {si} RW EEPROM"
    page.select("register", "led")
    page.number("value (raw)", 1)
    page.click("Write 1 to led")  # the button says what the server will write
    page.text("servo 11 led := 1")
    assert session.sim.servo(11).get(Register.LED) == 1  # the servo got it
    page.select("register", "return_delay_time")  # the e-manual's range is 0..254
    page.number("value (raw)", 300)
    before = len(session.sim.log)
    page.click("Write 300 to return_delay_time")
    page.text("return_delay_time = 300 is outside [0, 254]")
    page.click("Read table")  # a positive control: the tab still talks to the servo...
    page.text("items read")
    writes = [i for i in list(session.sim.log)[before:] if i.inst == 0x03]
    assert writes == []  # ...but the refused write never reached it
    page.shot("registers")


def test_a_page_without_the_token_sees_nothing_and_a_second_page_watches(browser, panel, page):
    ctx = browser.new_context(viewport=VIEWPORT)
    try:
        other = Page(ctx.new_page())
        other.page.goto(f"http://127.0.0.1:{panel.http_port}/")  # the URL without the token
        other.text("needs the token")
        assert other.page.get_by_role("tab", name="Arm").count() == 0  # nothing of the arm without it
        other.type_text("token", "wrong")
        other.click("Enter")
        other.text("Wrong token")
        other.type_text("token", panel.token)
        other.click("Enter")
        other.text("watching")  # the first page still controls the arm
        assert other.disabled("Torque on")
        page.text("this page controls the arm")
        other.shot("watching")
        assert other.errors == []
    finally:
        ctx.close()


def test_motion_file_loads_plays_and_records(page, panel, tmp_path):
    session = panel.session
    path = tmp_path / "MOTION.yaml"
    path.write_text("arm: openmanipulator_x\nunits: {length: mm, angle: deg}\nkeyframes:\n"
                    "  - {name: up, joints: [15, -10, 10, 0]}\n  - {name: down, joints: [-15, 0, 0, 10]}\n")
    page.tab("Motions")
    page.type_text("file", str(path), f"file: {path}")
    page.click("Load")
    page.text("MOTION.yaml: 2 keyframe(s)")
    page.click("Preview on ghost")
    page.text("preview: 2 keyframe(s)")
    page.click("Play")
    page.text("played 2 keyframe(s), all passed")
    np.testing.assert_allclose(servo_joints(session), np.radians([-15, 0, 0, 10]), atol=np.radians(0.2))
    page.click("Record keyframe")
    page.text("recorded keyframe k3")
    out = tmp_path / "recorded.yaml"
    page.type_text("file", str(out), f"file: {out}")
    page.click("Save")
    page.text("saved 3 keyframe(s)")
    from robokin.motion.files import load_motion

    saved = load_motion(out)
    assert [k.name for k in saved.keyframes] == ["up", "down", "k3"]
    np.testing.assert_allclose(saved.keyframes_si(session.arm)[-1].q, servo_joints(session), atol=1e-5)
    page.shot("motion")


def _skin_pixels(rgb: np.ndarray) -> int:
    """Pixels of the skin's colour (robokin.pictures.plot's flesh tone, lit or shaded): warm, with green and blue in the
    tone's proportions; not the white-grey background, the blue links, the red buttons or the orange ghost."""
    r, g, b = (rgb[..., i] for i in range(3))
    r1 = np.maximum(r, 1.0)
    return int(np.count_nonzero((r > 80) & (r - b > 25) & (g / r1 > 0.62) & (g / r1 < 0.92)
                                & (b / r1 > 0.4) & (b / r1 < 0.75)))


def test_skin_checkbox_draws_the_deformed_skin_on_the_live_arm(page, panel):
    from PIL import Image

    from robokin.pictures.skin_mesh import skin_for_arm

    page.tab("Arm")
    canvas = page.page.locator("canvas").first.bounding_box()
    gui = page.page.get_by_role("tablist").first.bounding_box()
    assert canvas and gui
    scene_only = {**canvas, "width": gui["x"] - canvas["x"] - 20}  # the 3D view left of the GUI panel

    def scene() -> np.ndarray:
        png = page.page.screenshot(clip=scene_only)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)

    box = page.row("skin").locator("input[type=checkbox]").first
    assert not box.is_checked()  # off by default
    before = scene()
    n_before = _skin_pixels(before)  # a few: the edges of orange ghost lines on white
    box.dispatch_event("click")  # as Page.click: no wait for input frames
    page.text("skin: tube of radius")
    after, = wait_for(lambda: (lambda a: (a,) if _skin_pixels(a) > n_before + 500 else None)(scene()),
                      f"the skin's colour on 500 more pixels of the 3D view than the {n_before} before")
    changed = np.count_nonzero(np.abs(after - before).max(axis=2) > 40)
    assert changed > 500, changed
    page.shot("skin")
    view = panel.views()[0]  # what the page was sent is robokin.pictures.skin's deformation at the servos' joints
    np.testing.assert_allclose(view.live.skin.vertices_m, skin_for_arm(panel.arm).deform(servo_joints(panel.session)),
                               rtol=0, atol=1e-9)
    n_after = _skin_pixels(after)
    box.dispatch_event("click")
    # gone: 90 % of the pixels it added (not back to n_before exactly: a target preview finishing meanwhile can
    # show the orange ghost, whose line edges count a few hundred pixels of skin-like colour)
    gone = n_before + max(50, 0.1 * (n_after - n_before))
    wait_for(lambda: _skin_pixels(scene()) < gone, f"the skin to go when the box is unticked (< {gone:.0f} of its "
             f"colour; {n_after} with it, {n_before} before)")
    assert page.errors == []
