"""Regenerate docs/img/view.png: the viewer in Debian's chromium, the right foot dragged up by its
handle (needs the view extra, playwright and chromium)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from bioloidctl import model  # noqa: E402
from bioloidctl.view.app import serve  # noqa: E402
from bioloidctl.view.session import PoseSession  # noqa: E402
from test_view_browser import CHROMIUM, H, W, project  # noqa: E402


def main() -> None:
    server, app = serve(PoseSession(model.builtin()), http_port=8790)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--use-gl=swiftshader", "--enable-unsafe-swiftshader"])
        page = b.new_page(viewport={"width": W, "height": H})
        page.goto(f"http://127.0.0.1:{server.get_port()}/")
        page.get_by_text("Connected").first.wait_for(timeout=30_000)
        page.wait_for_timeout(3000)
        c = np.array(app.handles["r_foot"].position)
        x, y = project(c + np.array([0.0, 0.0, 0.035]))
        page.mouse.move(x, y)
        page.mouse.down()
        for k in range(1, 11):
            page.mouse.move(x, y - 3 * k)
        page.mouse.up()
        page.wait_for_timeout(1500)
        page.mouse.click(5, H - 5)
        page.wait_for_timeout(500)
        for btn in page.get_by_role("button").all():  # the software-WebGL notice
            if btn.is_visible() and btn.get_attribute("class") and "CloseButton" in btn.get_attribute("class"):
                btn.click()
        page.wait_for_timeout(800)
        out = ROOT / "docs" / "img" / "view.png"
        page.screenshot(path=str(out), clip={"x": 300, "y": 0, "width": 980, "height": H})
        b.close()
    app.close()
    server.stop()


if __name__ == "__main__":
    main()
