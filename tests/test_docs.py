"""The documentation holds together: every relative link in README.md and docs/*.md resolves
(the file, and the #anchor as GitHub would slug the heading), and every picture under docs/
is shown by some page."""
from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]

# [text](target) and ![alt](target), with an optional "title"; <img src="..."> in HTML.
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
IMG_TAG = re.compile(r"<img\b[^>]*\bsrc=[\"']([^\"']+)[\"']", re.IGNORECASE)
FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.MULTILINE | re.DOTALL)
INLINE_CODE = re.compile(r"`[^`\n]*`")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.MULTILINE)
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)  # http:, https:, mailto:, ...


def prose(text: str) -> str:
    """The page without code blocks and inline code, where brackets are not links."""
    return INLINE_CODE.sub("", FENCE.sub("", text))


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower-case, punctuation dropped but for hyphens,
    underscores and spaces, each space a hyphen (markup and links reduced to their text)."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # [text](url) -> text
    text = re.sub(r"<[^>]+>", "", text).replace("`", "")
    text = text.lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Every anchor a page offers; repeated headings get -1, -2, ... as on GitHub."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    for _, title in HEADING.findall(FENCE.sub("", page.read_text(encoding="utf-8"))):
        base = slug(title)
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    out |= set(re.findall(r"<a\s+(?:name|id)=[\"']([^\"']+)[\"']", page.read_text(encoding="utf-8")))
    return out


def targets(page: Path) -> list[str]:
    text = prose(page.read_text(encoding="utf-8"))
    return LINK.findall(text) + IMG_TAG.findall(text)


def broken_links(page: Path) -> list[str]:
    bad = []
    for target in targets(page):
        if EXTERNAL.match(target):
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / unquote(path)).resolve() if path else page
        if not dest.exists():
            bad.append(f"{target}: no file {dest.relative_to(ROOT) if dest.is_relative_to(ROOT) else dest}")
        elif anchor and dest.suffix == ".md" and unquote(anchor) not in anchors(dest):
            bad.append(f"{target}: no heading with anchor #{anchor} in {dest.relative_to(ROOT)}")
    return bad


def test_slug_follows_github():
    assert slug("Notes on the design") == "notes-on-the-design"
    assert slug("Recording, replay, reports and Foxglove") == "recording-replay-reports-and-foxglove"
    assert slug("The RL driver (`--driver rl`)") == "the-rl-driver---driver-rl"
    assert slug("Its net (`--driver bc_small`; `rl` later)") == "its-net---driver-bc_small-rl-later"
    assert slug("list, drive, paint") == "list-drive-paint"
    assert slug("up: a graph for your own ROS 2 tools") == "up-a-graph-for-your-own-ros-2-tools"


def test_broken_link_is_found(tmp_path):
    (tmp_path / "a.md").write_text("# Title\n\n## Real one\n", encoding="utf-8")
    page = tmp_path / "b.md"
    page.write_text(
        "[ok](a.md#real-one) [self](#here) [gone](missing.md) [bad](a.md#no-such)\n"
        "![pic](nope.png) [web](https://example.com/x#y) `[code](not-a-link.md)`\n\n## Here\n",
        encoding="utf-8",
    )
    global ROOT
    root, ROOT = ROOT, tmp_path
    try:
        bad = broken_links(page)
    finally:
        ROOT = root
    assert [b.split(":")[0] for b in bad] == ["missing.md", "a.md#no-such", "nope.png"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    assert broken_links(page) == []


def test_every_picture_is_shown():
    shown = set()
    for page in PAGES:
        for target in targets(page):
            path = target.partition("#")[0]
            if path and not EXTERNAL.match(path):
                shown.add((page.parent / unquote(path)).resolve())
    unshown = [str(p.relative_to(ROOT)) for p in sorted(DOCS.rglob("*.png")) if p.resolve() not in shown]
    assert unshown == [], "pictures no page shows"
