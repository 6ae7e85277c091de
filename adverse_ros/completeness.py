"""Is an episode's bag complete? Its per-topic frame counts against the episode summary.

Topics arrive at the recorder independently of the action's result, so a bag can close
short of frames (a recorder that lost messages, a node killed mid-episode). Such a bag must
never be scored: the campaign discards it and re-runs the episode (issue 12).
"""
from __future__ import annotations

from .contract import PER_FRAME_TOPICS, SUMMARY
from .errors import BagError


class IncompleteBag(BagError):
    """A bag lacks frames the episode summary says were sent; the episode must be re-run."""


def shortfall(counts: dict[str, int], frames: int) -> dict[str, int]:
    """Topic -> messages recorded, for every topic short of what the summary promises: each
    per-frame topic ``frames`` messages, the summary one. Empty when complete."""
    want = {**{t: int(frames) for t in PER_FRAME_TOPICS}, SUMMARY: 1}
    return {t: counts.get(t, 0) for t, n in want.items() if counts.get(t, 0) < n}


def check_complete(counts: dict[str, int], frames: int, what: str) -> None:
    """Raise IncompleteBag naming ``what`` (e.g. 'bag attack_0003.mcap') and each short
    topic (recorded of expected)."""
    short = shortfall(counts, frames)
    if short:
        lacks = ", ".join(f"{t} {n} of {1 if t == SUMMARY else frames}"
                          for t, n in short.items())
        raise IncompleteBag(f"{what} incomplete ({lacks})")
