"""A headless-browser check of a `blh-rs paper` report (or any page): Debian's chromium
loads the page, a script run after the load event lists every image the browser failed to
decode, and a screenshot of the rendered page is written and checked not to be blank.

Usage: python docs/browser_check.py REPORT.html SCREENSHOT.png   (exit 1 saying what failed)

docs/check_site.py checks links and images with a parser; this checks what a reader's browser
shows. It needs the `chromium` command (`apt-get install chromium`).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

#: run after the load event: the images whose decoding failed, into an element of its own
_PROBE = """
<script>
window.addEventListener("load", () => {
  const images = Array.from(document.images);
  const broken = images.filter((i) => !i.complete || i.naturalWidth === 0).map((i) => i.getAttribute("src").slice(0, 80));
  const out = document.createElement("pre");
  out.id = "browser-check";
  out.textContent = JSON.stringify({images: images.length, broken: broken});
  document.body.appendChild(out);
});
</script>
"""

_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--virtual-time-budget=20000"]


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    raise SystemExit("browser_check: no chromium on PATH (apt-get install chromium)")


def image_status(page: Path) -> dict:
    """{"images": N, "broken": [src, ...]} as the browser saw the page after loading it."""
    probe = page.with_name(f".browser-check-{page.name}")
    probe.write_text(page.read_text().replace("</body>", _PROBE + "</body>"))
    try:
        dom = subprocess.run(
            [_chromium(), *_FLAGS, "--dump-dom", probe.resolve().as_uri()],
            capture_output=True,
            text=True,
            timeout=120,
            check=True,
        ).stdout
    finally:
        probe.unlink()
    m = re.search(r'<pre id="browser-check">(.*?)</pre>', dom, re.S)
    if m is None:
        raise SystemExit(f"browser_check: the browser did not finish loading {page}")
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def screenshot(page: Path, png: Path, width: int = 1280, height: int = 3000) -> int:
    """Writes the rendered page to ``png``; returns its number of distinct colours."""
    from PIL import Image

    png.unlink(missing_ok=True)
    subprocess.run(
        [
            _chromium(),
            *_FLAGS,
            f"--window-size={width},{height}",
            f"--screenshot={png.resolve()}",
            page.resolve().as_uri(),
        ],
        capture_output=True,
        timeout=120,
        check=True,
    )
    with Image.open(png) as im:
        if im.size != (width, height):
            raise SystemExit(f"browser_check: screenshot is {im.size}, asked {(width, height)}")
        return len(im.convert("RGB").getcolors(maxcolors=1 << 24) or ())


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__)
        return 2
    page, png = Path(argv[0]), Path(argv[1])
    status = image_status(page)
    colours = screenshot(page, png)
    print(f"{page}: {status['images']} images, {len(status['broken'])} broken; screenshot {png} with {colours} colours")
    failed = []
    if status["images"] == 0:
        failed.append("the page shows no images")
    failed += [f"the browser could not show {src}" for src in status["broken"]]
    if colours < 64:  # a blank or unstyled page: text alone on white gives a few dozen
        failed.append(f"the screenshot has {colours} colours: the page rendered blank")
    for f in failed:
        print("browser_check:", f)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
