"""The Motions tab of a page: load a MOTION.yaml, preview it on the ghost, play it (``session.follow``),
record keyframes from the current pose, save."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robokin.errors import RobokinError
from robokin.panel.motions import Keyframe, Motion, load_motion, plan_motion, save_motion
from robokin.session import DEFAULT_RATE_HZ, DEFAULT_TOLERANCE_M

if TYPE_CHECKING:
    from robokin.panel.controls import ClientPanel

PREVIEW_RATE_HZ = 25.0


class MotionsTab:
    def __init__(self, page: ClientPanel, gui) -> None:
        self.page = page
        self.panel = page.panel
        self.motion: Motion | None = None
        self.path_box = gui.add_text("file", "MOTION.yaml", hint=f"relative to {self.panel.motion_dir}")
        self.load_btn = gui.add_button("Load")
        self.preview_btn = gui.add_button("Preview on ghost")
        self.play_btn = gui.add_button("Play", hint="streams the keyframes inside the limits, from where the arm is")
        self.stop_btn = gui.add_button("Stop", color="red")
        self.record_btn = gui.add_button("Record keyframe", hint="append the current pose")
        self.clear_btn = gui.add_button("Clear keyframes")
        self.save_btn = gui.add_button("Save", hint="written atomically")
        self.status = gui.add_markdown("")
        self.listing = gui.add_markdown("no motion loaded")
        self.load_btn.on_click(lambda e: self._guard(self._load))
        self.preview_btn.on_click(lambda e: self._guard(self._preview))
        self.play_btn.on_click(lambda e: self._guard(lambda: self._play(e.client_id)))
        self.stop_btn.on_click(lambda e: self.panel.stop())
        self.record_btn.on_click(lambda e: self._guard(self._record))
        self.clear_btn.on_click(lambda e: self._guard(self._clear))
        self.save_btn.on_click(lambda e: self._guard(self._save))

    def motion_controls(self) -> list:
        return [self.play_btn]

    def _file(self) -> Path:
        p = Path(str(self.path_box.value).strip() or "MOTION.yaml").expanduser()
        return p if p.is_absolute() else self.panel.motion_dir / p

    def _guard(self, fn) -> None:
        try:
            fn()
        except (RobokinError, OSError, ValueError, RuntimeError) as exc:
            self.page.show("motions", str(exc), True)

    def _list(self) -> None:
        m = self.motion
        if m is None:
            self.listing.content = "no motion loaded"
            return
        spec = self.panel.arm.spec
        lines = [f"**{m.name}**: {len(m.keyframes)} keyframe(s), joints in config units", ""]
        for i, kf in enumerate(m.keyframes):
            dur = f" in {kf.duration_s:g} s" if kf.duration_s else ""
            lines.append(f"{i + 1}. [{', '.join(f'{v:.4g}' for v in spec.to_config_units(kf.q))}]{dur}")
        self.listing.content = "\n".join(lines)

    def _load(self) -> None:
        self.motion = load_motion(self._file(), self.panel.arm)
        self._list()
        self.page.show("motions", f"loaded {self._file().name}", False)

    def _plan(self, q_start: np.ndarray):
        if self.motion is None:
            raise RuntimeError("no motion: load one or record keyframes")
        s = self.panel.session
        return plan_motion(self.motion, self.panel.arm, np.clip(q_start, s.arm.lower, s.arm.upper), s.v_max,
                           s.a_max, DEFAULT_RATE_HZ)

    def _preview(self) -> None:
        traj = self._plan(self.panel.joints_now())
        ghost = self.page.ghost
        ghost.set_visible(True)
        ghost.show_path(self.panel.arm.fk(traj.q[:: max(1, len(traj.q) // 60)])[:, :3, 3])

        def animate() -> None:
            t0 = time.perf_counter()
            for k in range(0, len(traj.q), max(1, round(DEFAULT_RATE_HZ / PREVIEW_RATE_HZ))):
                wait = t0 + traj.t_s[k] - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                ghost.update(traj.q[k])
            ghost.update(traj.q[-1])

        threading.Thread(target=animate, name="panel-motion-preview", daemon=True).start()
        self.page.show("motions", f"preview: {traj.duration_s:.2f} s, {len(traj.q)} waypoints", False)

    def _play(self, client_id: int | None) -> None:
        s = self.panel.session

        def run() -> str:
            traj = self._plan(s.read_joints())
            target = s.arm.fk(traj.q[-1])[:3, 3]
            rep = s.follow(traj, target, tolerance_m=DEFAULT_TOLERANCE_M, rate_hz=DEFAULT_RATE_HZ)
            state = "played" if rep.reached else "played, but did NOT reach the last keyframe:"
            return (f"{state} {self.panel.fmt_position(rep.position_m)} (error {self.panel.fmt_length(rep.error_m)}, "
                    f"{rep.duration_s:.2f} s, {rep.cycles} waypoints)")

        why = self.panel.play(client_id, "motion", run)
        if why:
            self.page.show("motions", why, True)
        else:
            self.status.content = "playing…"

    def _record(self) -> None:
        q = self.panel.joints_now()
        frames = self.motion.keyframes if self.motion else ()
        self.motion = Motion(self.motion.name if self.motion else self._file().stem,
                             (*frames, Keyframe(np.asarray(q, dtype=float).copy())))
        self._list()
        self.page.show("motions", f"recorded keyframe {len(self.motion.keyframes)}", False)

    def _clear(self) -> None:
        self.motion = None
        self._list()
        self.page.show("motions", "keyframes cleared", False)

    def _save(self) -> None:
        if self.motion is None:
            raise RuntimeError("nothing to save: record keyframes first")
        save_motion(self.motion, self._file(), self.panel.arm)
        self.page.show("motions", f"saved {len(self.motion.keyframes)} keyframe(s) to {self._file()}", False)
