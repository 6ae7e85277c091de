"""Every figure in the README's tables comes from the log its row links: each number in a
table row that links a log under docs/ occurs in one of the logs it links."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
LINK = re.compile(r"\[([^\]]*)\]\(([^)\s]+)\)")
NUMBER = re.compile(r"(?<![\w.])\d[\d,]*(?:\.\d+)?")
LOG_SUFFIXES = (".txt", ".csv")


def table_rows(text: str) -> list[str]:
    return [line for line in text.splitlines()
            if line.startswith("|") and not re.fullmatch(r"\|[-| :]+\|", line)]


def figures(row: str) -> list[str]:
    """The numbers a reader sees: link targets and code spans left out."""
    seen = LINK.sub(lambda m: m.group(1), re.sub(r"`[^`]*`", "", row))
    return NUMBER.findall(seen)


def logs_of(row: str) -> list[Path]:
    return [ROOT / t for _, t in LINK.findall(row)
            if t.startswith("docs/") and t.endswith(LOG_SUFFIXES)]


def missing(row: str) -> list[str]:
    texts = [p.read_text() for p in logs_of(row)]
    return [f for f in figures(row)
            if not any(f in t or f.replace(",", "") in t for t in texts)]


def test_every_logged_figure_occurs_in_its_log():
    rows = [r for r in table_rows(README.read_text()) if logs_of(r)]
    assert len(rows) >= 5                      # the result and speed tables link their logs
    bad = {r[:80]: missing(r) for r in rows if missing(r)}
    assert bad == {}


def test_the_checker_sees_a_figure_that_is_not_in_its_log(tmp_path):
    row = "| campaign frame | 29.02 ms and 99.99 ms ([log](docs/bench/campaign_path.txt)) |"
    assert missing(row) == ["99.99"]
    assert figures("| a `1.5` code span | [2.5 link text](x.txt) |") == ["2.5"]
