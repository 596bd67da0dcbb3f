"""A pvlff-view page in headless Chromium (Debian's, driven by Playwright): type a phrase and take
screenshots before and after. The viewer's test uses it, and so does the README's screenshot:
  python -m pvlff.viz.browser http://127.0.0.1:8080 "the floor" docs/viewer.png
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

# as Chromium runs on a machine without a display, a GPU or a network (WebGL in software)
CHROMIUM_FLAGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
QUERY_BOX = "xpath=//label[text()='Query']/ancestor::div[.//input][1]//input"


def wait_for(predicate: Callable, seconds: float, what: str):
    """The first result of `predicate` that is not None or False, polled every half second."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        found = predicate()
        if found is not None and found is not False:
            return found
        time.sleep(0.5)
    raise TimeoutError(f"timed out after {seconds} s waiting for {what}")


def canvas_pixels(page, path: Path) -> np.ndarray:
    """[H, W, 3] int64 of the 3D canvas, saved at `path` on the way."""
    from PIL import Image

    page.locator("canvas").first.screenshot(path=str(path))
    return np.asarray(Image.open(path).convert("RGB")).astype(np.int64)


def query_in_browser(url: str, phrase: str, out: Path, answered: Callable[[], bool], seconds: float) -> float:
    """Open the viewer at `url`, wait for its points, type `phrase`, wait until `answered()` and
    the canvas changes; save the page as `out` (and the canvas before and after beside it).
    Returns the share of canvas pixels that changed."""
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium")
    if chromium is None:
        raise FileNotFoundError("no chromium on PATH: install Debian's package (apt-get install chromium)")
    out = Path(out)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=CHROMIUM_FLAGS, headless=True)
        page = browser.new_page(viewport={"width": 900, "height": 600})
        page.goto(url)
        page.wait_for_selector("canvas")
        blank = out.with_name(f"{out.stem}_before.png")
        before = wait_for(lambda: shown(canvas_pixels(page, blank)), seconds, "the points")
        box = page.locator(QUERY_BOX)
        box.fill(phrase)
        box.press("Enter")
        wait_for(answered, seconds, f"the viewer to answer {phrase!r}")

        def changed() -> float | None:
            after = canvas_pixels(page, out.with_name(f"{out.stem}_after.png"))
            share = float((np.abs(after - before).sum(-1) > 60).mean())
            return share if share > 0.01 else None

        share = wait_for(changed, seconds, "the canvas to change")
        page.screenshot(path=str(out))
        browser.close()
    return share


def shown(pixels: np.ndarray) -> np.ndarray | None:
    """The pixels, once the canvas shows more than its background."""
    return pixels if pixels.std() > 10 else None


if __name__ == "__main__":
    url, phrase, target = sys.argv[1:4]
    print(f"{query_in_browser(url, phrase, Path(target), lambda: True, 120):.3f} of the canvas changed")
