#!/usr/bin/env python3
"""Panel benchmark: how fast the live view redraws with pages open, idle and while the arm moves, on the simulated
OpenManipulator-X, with headless chromium (software WebGL) as the pages.

    .venv/bin/python tools/bench_panel.py [--seconds S] [--pages N]

The rate is the server's live loop (read the servos — or, during a move, the move's own read-back — and send every
page the arm's new pose), counted over S seconds; "tick" is the loop's own time per pass.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from robokin.panel import Panel  # noqa: E402
from robokin.session import connect  # noqa: E402

CONFIG = ROOT / "configs" / "openmanipulator_x.yaml"
ARGS = ["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]


def rate(panel: Panel, seconds: float) -> float:
    n0, t0 = panel.live_ticks, time.perf_counter()
    time.sleep(seconds)
    return (panel.live_ticks - n0) / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--pages", type=int, default=1)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    session = connect(CONFIG, sim=True)
    panel = Panel(session, http_port=0)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        pages = []
        for _ in range(args.pages):
            page = browser.new_context(viewport={"width": 1280, "height": 800}).new_page()
            page.goto(panel.url)
            page.get_by_text("robokin").first.wait_for(timeout=60000)
            pages.append(page)
        while len(panel.views()) < args.pages:
            time.sleep(0.05)
        idle = rate(panel, args.seconds)
        moves = threading.Thread(target=lambda: [session.move_to(p, speed_m_s=0.05) for p in
                                                 ([0.15, 0.15, 0.1], [0.2, -0.1, 0.15], [0.27, 0.0, 0.2])])
        moves.start()
        time.sleep(0.3)
        moving = rate(panel, min(args.seconds, 3.0))
        moves.join()
        browser.close()
    panel.close()
    session.close()
    load = os.getloadavg()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {load[0]:.1f} / {load[1]:.1f}")
    print("| pages | live rate idle | live rate during a move | set rate |")
    print("|---|---|---|---|")
    print(f"| {args.pages} | {idle:.1f} Hz | {moving:.1f} Hz | {panel.live_rate_hz:g} Hz |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
