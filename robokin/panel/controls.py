"""One page of the panel: its GUI (tabs Arm, Target, Motions, Registers) and its 3D scene (live arm, ghost,
target gizmo). Values on the page are in the config's units; everything handed to the session is SI.

Programmatic updates (the server setting a slider) reach the callbacks with ``event.client is None`` and are
ignored, so only a person's input moves the arm.
"""

from __future__ import annotations

import threading
import traceback
from typing import TYPE_CHECKING

import numpy as np

from drivers.errors import DriverError
from robokin.errors import RobokinError
from robokin.panel.motions_ui import MotionsTab
from robokin.panel.registers import read_table, reboot, table_markdown, writable_names, write_register
from robokin.panel.scene import ArmView, _wxyz
from robokin.panel.skin_view import SkinLayer
from robokin.transforms import pose_from_xyz_rpy, rpy_from_rotation

if TYPE_CHECKING:
    import viser

    from robokin.panel.server import Panel

GHOST_MIN_RAD = 1e-3
"""The ghost shows only a solution at least this far (rad / m, any joint) from where the arm is."""
SLIDER_FOLLOW_STEPS = 5
"""Sliders follow the arm when it is more than this many slider steps away from them."""


def _fmt(v: float) -> str:
    out = f"{v:.4g}"
    return "0" if out == "-0" else out


class ClientPanel:
    """The GUI and scene of one page (viser client)."""

    def __init__(self, panel: Panel, client: viser.ClientHandle) -> None:
        self.panel = panel
        self.client = client
        self.client_id = client.client_id
        self.arm = panel.arm
        self.built = False
        self.controller = False
        self._spec = self.arm.spec
        self._m_per = self._spec.length_unit.to_si
        self._rad_per = self._spec.angle_unit.to_si
        self._jf = np.array([self._rad_per if j.is_revolute else self._m_per for j in self._spec.joints])
        self._readout_text = ""
        self._preview_lock = threading.Lock()
        self._preview_pending: tuple[np.ndarray, bool, float | None] | None = None
        self._preview_running = False
        self._token_box = None

    # ------------------------------------------------------------------------------------------ token
    def ask_token(self) -> None:
        gui = self.client.gui
        md = gui.add_markdown("This panel needs the **token** printed with its URL.")
        box = gui.add_text("token", "")
        ok = gui.add_button("Enter")

        @ok.on_click
        def _(event) -> None:
            if self.panel.check_token(box.value.strip()):
                for h in (md, box, ok):
                    h.remove()
                self.panel.admit(self)
            else:
                md.content = "Wrong token. This panel needs the **token** printed with its URL."

    # ------------------------------------------------------------------------------------------ build
    def build(self) -> None:
        gui, scene = self.client.gui, self.client.scene
        q = self.panel.joints_now()
        self.role_md = gui.add_markdown("")
        tabs = gui.add_tab_group()
        with tabs.add_tab("Arm"):
            self._build_arm_tab(q)
        with tabs.add_tab("Target"):
            self._build_target_tab(q)
        with tabs.add_tab("Motions"):
            self.motions = MotionsTab(self, gui)
        with tabs.add_tab("Registers"):
            self._build_registers_tab()
        scene.add_grid("/grid", width=4 * self.arm.reach_m, height=4 * self.arm.reach_m,
                       cell_size=self.arm.reach_m / 10, section_size=self.arm.reach_m / 2,
                       position=tuple(self.arm.frames(q)[0, :3, 3]))
        self.live = ArmView(scene, self.arm, "arm")
        self.ghost = ArmView(scene, self.arm, "ghost", ghost=True)
        self.live.skin = SkinLayer(scene, self.panel.skin, "arm")
        self.ghost.skin = SkinLayer(scene, self.panel.skin, "ghost", ghost=True)
        self.ghost.set_visible(False)
        T = self.arm.fk(q)
        self.gizmo = scene.add_transform_controls("/target", scale=0.25 * self.arm.reach_m,
                                                  position=tuple(T[:3, 3]), wxyz=tuple(_wxyz(T[:3, :3])),
                                                  disable_rotations=True)
        self.gizmo.on_update(self._on_gizmo)
        self.live.update(q)
        self.built = True
        self._request_preview()

    def _build_arm_tab(self, q: np.ndarray) -> None:
        gui = self.client.gui
        self.readout = gui.add_markdown("")
        self.skin_box = gui.add_checkbox("skin", False, hint="the soft skin (the config's skin: key, else a tube), "
                                                            "deformed live with the joints; on the ghost too")
        self.skin_box.on_update(self._on_skin)
        with gui.add_folder("Torque"):
            self.torque_on = gui.add_button("Torque on", hint="Goal = Present first: nothing jumps")
            self.torque_off = gui.add_button("Torque off", hint="a raised arm falls: support it", color="red")
        self.torque_on.on_click(lambda e: self._torque(e, True))
        self.torque_off.on_click(lambda e: self._torque(e, False))
        self.sliders = []
        q_cfg = self._spec.to_config_units(q)
        self._slider_ref = np.array(q_cfg, dtype=float)
        with gui.add_folder("Jog"):
            for i, j in enumerate(self._spec.joints):
                lo, hi = (v / self._jf[i] for v in j.limits)
                step = 0.1 if (j.is_revolute and self._spec.angle_unit.value == "deg") or \
                    (not j.is_revolute and self._spec.length_unit.value == "mm") else 0.001
                s = gui.add_slider(f"{j.name} [{self.panel.joint_unit(i)}]", min=round(lo, 6), max=round(hi, 6),
                                   step=step, initial_value=float(np.clip(round(q_cfg[i], 3), lo, hi)),
                                   hint=f"joint {i + 1}; a joint-space move within the limits")
                s.on_update(self._on_slider)
                self.sliders.append(s)
        self.stop_arm = gui.add_button("Stop", color="red", hint="decelerate within the limits and hold")
        self.stop_arm.on_click(lambda e: self.panel.stop())
        self.arm_status = gui.add_markdown("")

    def _build_target_tab(self, q: np.ndarray) -> None:
        gui = self.client.gui
        T = self.arm.fk(q)
        p = T[:3, 3] / self._m_per
        rpy = rpy_from_rotation(T[:3, :3]) / self._rad_per
        lu, au = self.panel.length_unit, self.panel.angle_unit
        gui.add_markdown(f"Type a target or drag the gizmo; the ghost shows the solution ({lu}, {au}).")
        self.xyz = [gui.add_number(f"{a} [{lu}]", round(float(v), 3), step=0.1 if lu == "mm" else 0.001)
                    for a, v in zip("XYZ", p)]
        self.use_rpy = gui.add_checkbox("orientation (RPY)", False, hint="also set the tool's orientation")
        self.rpy = [gui.add_number(f"{a} [{au}]", round(float(v), 3), step=0.1 if au == "deg" else 0.001,
                                   visible=False) for a, v in zip(("roll", "pitch", "yaw"), rpy)]
        self.linear = gui.add_checkbox("straight line", False, hint="the tool moves along a straight line")
        self.speed = gui.add_number(f"speed [{lu}/s]", 0.0, min=0.0, step=1.0,
                                    hint="the tool's speed; 0: as fast as the joint limits allow")
        self.ik_status = gui.add_markdown("")
        self.move_btn = gui.add_button("Move", disabled=True, hint="the same pipeline and safety as robokin move")
        self.stop_btn = gui.add_button("Stop", color="red", hint="decelerate within the limits and hold")
        self.here_btn = gui.add_button("Target = tool", hint="put the target where the tool is")
        self.target_status = gui.add_markdown("")
        for h in (*self.xyz, *self.rpy, self.linear, self.speed):
            h.on_update(self._on_target_input)
        self.use_rpy.on_update(self._on_use_rpy)
        self.move_btn.on_click(self._on_move)
        self.stop_btn.on_click(lambda e: self.panel.stop())
        self.here_btn.on_click(self._on_here)

    def _build_registers_tab(self) -> None:
        gui = self.client.gui
        s = self.panel.session
        names = {sid: n for sid, n in zip(s.ids, self.arm.joint_names)}
        self.servo_dd = gui.add_dropdown("servo", [f"{sid} {names[sid]}" for sid in s.ids])
        self.read_btn = gui.add_button("Read table")
        self.reg_dd = gui.add_dropdown("register", writable_names(s, s.ids[0]))
        self.reg_value = gui.add_number("value (raw)", 0, step=1)
        self.write_btn = gui.add_button("Write", hint="by name, with the e-manual's access and range rules")
        self.reboot_btn = gui.add_button("Reboot servo", hint="clears a latched hardware error; torque off")
        self.reg_status = gui.add_markdown("")
        self.reg_table = gui.add_markdown("")
        self.servo_dd.on_update(self._on_servo_pick)
        self.read_btn.on_click(lambda e: self._registers("read"))
        self.write_btn.on_click(lambda e: self._registers("write", e.client_id))
        self.reboot_btn.on_click(lambda e: self._registers("reboot", e.client_id))

    # ------------------------------------------------------------------------------------------ roles
    def set_role(self, controller: bool) -> None:
        self.controller = controller
        who = "this page controls the arm" if controller else \
            "**watching**: another page controls the arm (it passes to this one when that page closes)"
        bus = self.panel.session.bus.port_name
        self.role_md.content = f"**{self.arm.name}** on `{bus}` — {who}"
        for h in (self.torque_on, self.torque_off, *self.sliders, self.write_btn, self.reboot_btn,
                  *self.motions.motion_controls()):
            h.disabled = not controller
        self.move_btn.disabled = not controller or self.ghost_q is None

    ghost_q: np.ndarray | None = None

    # ------------------------------------------------------------------------------------------ status
    def show(self, tab: str, text: str, error: bool) -> None:
        md = {"arm": self.arm_status, "target": self.target_status, "motions": self.motions.status,
              "registers": self.reg_status}[tab]
        md.content = f"⚠ **{text}**" if error else text
        if error:
            self.client.add_notification(f"robokin · {tab}", text, color="red", auto_close_seconds=10.0)

    def update_live(self, q: np.ndarray) -> None:
        self.live.update(q)
        T = self.arm.fk(q)
        rpy = rpy_from_rotation(T[:3, :3]) / self._rad_per
        lines = [f"tool {self.panel.fmt_position(T[:3, 3])}, rpy [{', '.join(_fmt(v) for v in rpy)}] "
                 f"{self.panel.angle_unit}", "", "| joint | value |", "|---|---:|"]
        for i, (name, v) in enumerate(zip(self.arm.joint_names, self._spec.to_config_units(q))):
            lines.append(f"| {name} | {_fmt(v)} {self.panel.joint_unit(i)} |")
        live = f"live {self.panel.achieved_rate_hz:.0f} Hz" + (" · moving" if self.panel.session.moving else "")
        if self.panel.live_error:
            live += f" · ⚠ **{self.panel.live_error}**"
        lines += ["", live]
        text = "\n".join(lines)
        if text != self._readout_text:
            self._readout_text = text
            self.readout.content = text
        if not self.panel.runner.busy:
            self._sync_sliders(q)

    def motion_finished(self, q: np.ndarray) -> None:
        self._sync_sliders(q)
        self._request_preview()

    def _sync_sliders(self, q: np.ndarray) -> None:
        """Sliders follow the arm where it went some other way (by hand, a target, another page): compared with
        what the sliders last asked for, not with their value, which a person may be changing right now."""
        q_cfg = self._spec.to_config_units(q)
        for i, (s, v) in enumerate(zip(self.sliders, q_cfg)):
            if abs(v - self._slider_ref[i]) > SLIDER_FOLLOW_STEPS * s.step:
                self._slider_ref[i] = v
                s.value = float(np.clip(round(float(v), 3), s.min, s.max))

    # ------------------------------------------------------------------------------------------ arm tab
    def _torque(self, event, on: bool) -> None:
        try:
            self.show("arm", self.panel.torque(event.client_id, on), False)
        except (RobokinError, DriverError, RuntimeError) as exc:
            self.show("arm", str(exc), True)

    def _on_skin(self, event) -> None:
        """Show or hide the skin on this page (any page may: it moves nothing). The first tick binds it."""
        on = bool(self.skin_box.value)
        try:
            for layer in (self.live.skin, self.ghost.skin):
                assert layer is not None
                layer.set_enabled(on)
        except RobokinError as exc:  # e.g. an unreadable skin.mesh: nothing is shown
            self.skin_box.value = False
            self.show("arm", f"skin: {exc}", True)
            return
        if on:
            skin = self.panel.skin.skin()
            kind = f"mesh {self._spec.skin.mesh_path}" if skin.tube_radius_m is None and self._spec.skin else \
                f"tube of radius {self.panel.fmt_length(skin.tube_radius_m or 0.0)}"
            self.show("arm", f"skin: {kind}, {skin.n_vertices} vertices, bulge {skin.bulge:g}", False)

    def _on_slider(self, event) -> None:
        if event.client is None:
            return
        q_cfg = np.array([s.value for s in self.sliders], dtype=float)
        self._slider_ref = q_cfg.copy()
        why = self.panel.jog(event.client_id, self._spec.from_config_units(q_cfg))
        if why:
            self.show("arm", why, True)

    # ------------------------------------------------------------------------------------------ target
    def target(self) -> np.ndarray:
        """The typed target in SI: a point (3,) or, with orientation, a pose (4, 4)."""
        p = np.array([h.value for h in self.xyz], dtype=float) * self._m_per
        if not self.use_rpy.value:
            return p
        return pose_from_xyz_rpy(p, np.array([h.value for h in self.rpy], dtype=float) * self._rad_per)

    def speed_m_s(self) -> float | None:
        v = float(self.speed.value or 0.0)
        return v * self._m_per if v > 0 else None

    def _on_use_rpy(self, event) -> None:
        for h in self.rpy:
            h.visible = bool(self.use_rpy.value)
        self.gizmo.disable_rotations = not self.use_rpy.value
        self._on_target_input(event)

    def _on_target_input(self, event) -> None:
        if event.client is None:
            return
        T = self.target()
        self.gizmo.position = tuple(T[:3, 3] if T.shape == (4, 4) else T)
        if T.shape == (4, 4):
            self.gizmo.wxyz = tuple(_wxyz(T[:3, :3]))
        self._request_preview()

    def _on_gizmo(self, event) -> None:
        if event.client is None:
            return
        p = np.asarray(self.gizmo.position) / self._m_per
        for h, v in zip(self.xyz, p):
            h.value = round(float(v), 3)
        if self.use_rpy.value:
            from viser.transforms import SO3

            rpy = rpy_from_rotation(SO3(np.asarray(self.gizmo.wxyz)).as_matrix()) / self._rad_per
            for h, v in zip(self.rpy, rpy):
                h.value = round(float(v), 3)
        self._request_preview()

    def _on_here(self, event) -> None:
        T = self.arm.fk(self.panel.joints_now())
        for h, v in zip(self.xyz, T[:3, 3] / self._m_per):
            h.value = round(float(v), 3)
        for h, v in zip(self.rpy, rpy_from_rotation(T[:3, :3]) / self._rad_per):
            h.value = round(float(v), 3)
        self.gizmo.position = tuple(T[:3, 3])
        self._request_preview()

    def _request_preview(self) -> None:
        """Solve the newest target in a worker (drags send many updates; only the last one counts)."""
        with self._preview_lock:
            self._preview_pending = (self.target(), bool(self.linear.value), self.speed_m_s())
            if self._preview_running:
                return
            self._preview_running = True
        threading.Thread(target=self._preview_worker, name="panel-preview", daemon=True).start()

    def _preview_worker(self) -> None:
        while True:
            with self._preview_lock:
                job = self._preview_pending
                self._preview_pending = None
                if job is None:
                    self._preview_running = False
                    return
            target, linear, speed_m_s = job
            try:
                q_goal, path = self.panel.preview(target, linear, speed_m_s)
            except Exception as exc:  # RobokinError: the reason; anything else must not end the previews
                if not isinstance(exc, (RobokinError, ValueError)):
                    traceback.print_exc()
                self.ghost_q = None
                self.ghost.set_visible(False)
                self.ik_status.content = f"⚠ **no solution: {exc}**"
                self.move_btn.disabled = True
                continue
            self.ghost_q = q_goal
            here = self.panel.session.last_joints
            moves = here is None or float(np.max(np.abs(q_goal - here))) > GHOST_MIN_RAD
            self.ghost.set_visible(moves)  # a ghost on top of the arm would only hide it
            self.ghost.update(q_goal)
            self.ghost.show_path(path if moves else None)
            joints = ", ".join(f"{n} {_fmt(v)}" for n, v in zip(self.arm.joint_names,
                                                                  self._spec.to_config_units(q_goal)))
            self.ik_status.content = f"IK: solution ({joints}); tool path {len(path)} points"
            self.move_btn.disabled = not self.controller

    def _on_move(self, event) -> None:
        if self.ghost_q is None:
            self.show("target", "no solution for this target: nothing moves", True)
            return
        self.target_status.content = "moving…"
        why = self.panel.move_to(event.client_id, self.target(), bool(self.linear.value), self.speed_m_s())
        if why:
            self.show("target", why, True)

    # ------------------------------------------------------------------------------------------ registers
    def _servo_id(self) -> int:
        return int(str(self.servo_dd.value).split()[0])

    def _on_servo_pick(self, event) -> None:
        names = writable_names(self.panel.session, self._servo_id())
        self.reg_dd.options = names
        self._registers("read")

    def _registers(self, action: str, client_id: int | None = None) -> None:
        s = self.panel.session
        sid = self._servo_id()
        try:
            if action != "read" and not self.panel.is_controller(client_id):
                raise RuntimeError("watching: another page controls the arm")
            if s.moving:
                raise RuntimeError("the arm is moving: Stop first")
            if action == "write":
                self.show("registers", write_register(s, sid, str(self.reg_dd.value), int(self.reg_value.value)),
                          False)
            elif action == "reboot":
                self.show("registers", reboot(s, sid), False)
            rows = read_table(s, sid)
            self.reg_table.content = f"**servo {sid}** ({s.bus.model_of(sid).name})\n\n" + table_markdown(rows)
            if action == "read":
                self.reg_status.content = f"servo {sid}: {len(rows)} items read"
        except (DriverError, RobokinError, RuntimeError, ValueError) as exc:
            text = str(exc)
            self.show("registers", text if text.startswith(f"servo {sid}") else f"servo {sid}: {text}", True)
