"""The report as a person sees it: headless Chromium (Debian's package, installed by `make
install`) loads report.html with no network, and every figure's box on the screenshot has
non-blank pixels."""
import html
import json
import re
import shutil
import subprocess

import cv2
import pytest

from adverse_ros.reports import build_report
from synthetic_campaigns import campaigns  # noqa: F401 (fixture)

WIDTH = 1200                    # [px] window width of both runs, so the layout is the same
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars", "--force-device-scale-factor=1"]
# Test-only probe appended to a copy of the page: where each figure's image lies, and
# whether it decoded.
PROBE = """<script>
window.addEventListener('load', () => {
  const boxes = [...document.querySelectorAll('figure img')].map(img => {
    const r = img.getBoundingClientRect();
    return {id: img.closest('figure').id, x: r.left + scrollX, y: r.top + scrollY,
            w: r.width, h: r.height, loaded: img.complete && img.naturalWidth > 0};
  });
  const height = document.documentElement.scrollHeight;
  const pre = document.createElement('pre');
  pre.id = 'probe';
  pre.textContent = JSON.stringify({boxes, height});
  document.body.appendChild(pre);
});
</script>"""


def chromium(*args, timeout=120):
    exe = shutil.which("chromium") or "/usr/bin/chromium"
    return subprocess.run([exe, *FLAGS, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def page(campaigns, tmp_path_factory):
    out = tmp_path_factory.mktemp("rendered")
    report = build_report(campaigns, out / "report")
    probe = out / "probe.html"
    probe.write_text(report.html.read_text().replace("</body>", PROBE + "</body>"))
    dom = chromium(f"--user-data-dir={out / 'profile-dom'}", f"--window-size={WIDTH},900",
                   "--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom.stdout, re.S)
    assert found, f"no probe in the DOM; chromium said: {dom.stderr[-1500:]}"
    layout = json.loads(html.unescape(found.group(1)))
    shot = out / "screenshot.png"
    r = chromium(f"--user-data-dir={out / 'profile-shot'}",
                 f"--window-size={WIDTH},{layout['height']}", f"--screenshot={shot}",
                 "--virtual-time-budget=10000", report.html.as_uri())
    assert shot.is_file(), r.stderr[-1500:]
    return report, layout, cv2.imread(str(shot))


def test_every_figure_loads_and_shows_non_blank_pixels(page):
    report, layout, shot = page
    assert [b["id"] for b in layout["boxes"]] == [f"fig-{f.key}" for f in report.figures]
    assert shot.shape[0] >= layout["height"] - 2 and shot.shape[1] == WIDTH
    for box in layout["boxes"]:
        assert box["loaded"], box["id"]
        assert box["w"] > 300 and box["h"] > 100, box
        x, y, w, h = (int(round(box[k])) for k in ("x", "y", "w", "h"))
        crop = shot[y + 2:y + h - 2, x + 2:x + w - 2]
        assert crop.size, box
        ink = (crop.min(axis=2) < 200).mean()         # not white paper
        assert ink > 0.01 and crop.std() > 10, (box["id"], ink, crop.std())


def test_the_page_itself_is_not_blank_between_figures(page):
    _, layout, shot = page
    first = min(b["y"] for b in layout["boxes"])
    header = shot[:int(first)]                         # title and Table III tables
    assert (header.min(axis=2) < 128).mean() > 0.005
