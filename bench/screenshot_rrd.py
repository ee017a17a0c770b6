"""Screenshot a Rerun recording the way a user sees it: the real Rerun web viewer in headless Chromium.

    .venv/bin/python bench/screenshot_rrd.py runs/default/eval/reward_curves.rrd docs/img/reward_curves.png

Starts ``rerun FILE --web-viewer`` (gRPC on 9876, viewer on 9090), opens the viewer in Debian's Chromium
(``apt-get install chromium``) through Playwright (``pip install playwright``; neither is a project
dependency), waits for the recording to load and saves a PNG. Chromium's ``--virtual-time-budget`` does
not wait for the viewer's gRPC stream, so real time is used.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("rrd", type=Path)
    ap.add_argument("png", type=Path)
    ap.add_argument("--wait", type=float, default=40.0, help="seconds to let the viewer load and lay out")
    ap.add_argument("--width", type=int, default=1600)
    ap.add_argument("--height", type=int, default=900)
    a = ap.parse_args()
    from playwright.sync_api import sync_playwright

    rerun = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    server = subprocess.Popen([rerun, str(a.rrd), "--web-viewer", "--renderer", "webgl"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
    try:
        time.sleep(5)
        url = "http://localhost:9090/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A9876%2Fproxy&renderer=webgl"
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=shutil.which("chromium") or "/usr/bin/chromium",
                                        args=["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"])  # fmt: skip
            page = browser.new_page(viewport={"width": a.width, "height": a.height})
            page.goto(url)
            time.sleep(a.wait)
            a.png.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(a.png))
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGKILL)  # the whole group: `rerun` leaves a serving child behind otherwise
        server.wait(timeout=10)
    print(f"screenshot: {a.png}")


if __name__ == "__main__":
    main()
