"""Make docs/screenshot-trial.png: a trial of the demo study at 1280x1024 (the paper's screen), score chosen.

    .venv/bin/python -m tests.web.make_screenshot [OUT.png]

Starts `meshstudy serve` of the demo study on a temporary SQLite file, takes the page to its first real
trial in headless Chromium (flags of TOOLCHAIN.md) and saves the window.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from playwright.sync_api import sync_playwright

from tests.web.conftest import CHROMIUM, CHROMIUM_FLAGS, REPO, run_live_server
from tests.web.driver import consent, rate_current, wait_rendered, wait_screen


def main(out: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp, run_live_server(Path(tmp)) as server, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_FLAGS)
        page = browser.new_page(viewport={"width": 1280, "height": 1024})
        page.goto(f"{server.base}/s/demo")
        consent(page)
        while True:
            name = wait_screen(page, "instructions", "interlude", "view")
            if name != "view":
                page.click(f"#{name}-button")
                page.wait_for_function(f"document.body.dataset.screen !== '{name}'")
                continue
            wait_rendered(page)
            if page.evaluate("document.getElementById('training-caption').hidden"):
                trial = page.evaluate("document.body.dataset.trialPosition")
                if page.inner_text("#progress-label").startswith("Trial") and trial:
                    break
                rate_current(page, 2)
                continue
            page.click("#next-button")
            page.wait_for_timeout(300)
        page.click("#rating-options input[value='3']", force=True)
        page.wait_for_function("!document.getElementById('next-button').disabled")
        page.mouse.move(5, 5)
        page.screenshot(path=str(out))
        browser.close()
    print(f"wrote {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "docs" / "screenshot-trial.png")
