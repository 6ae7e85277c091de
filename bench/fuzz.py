"""Fuzz counts: generated pattern inputs (dicts, JSON text, family vectors, canvases) and
damaged bags through replay, redrive and rerun. Prints, per kind, the inputs tried, those
accepted, those rejected with the project's own one-line errors, and any other outcome
(an exception of another kind, a bag accepted, a message of more than one line): the
claim is that the last column is 0. The same generators run, fewer, in tests/.

Usage: python bench/fuzz.py [--patterns 10000] [--bags 200] [--seed 0]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
import sys  # noqa: E402

sys.path[:0] = [str(REPO), str(REPO / "tests")]
from hypothesis import HealthCheck, given, seed, settings  # noqa: E402

import fuzz_inputs as fz  # noqa: E402

SAMPLE = REPO / "bags" / "sample_baseline.mcap"


def count(strategy, case, examples: int, rng_seed: int) -> tuple[Counter, list[str]]:
    """Run ``case`` on ``examples`` generated inputs; tally outcomes, keep a few failures."""
    tally, failures = Counter(), []

    @seed(rng_seed)
    @settings(max_examples=examples, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def run(x):
        tally["tried"] += 1
        try:
            tally[case(x)] += 1
        except Exception as err:                       # noqa: BLE001 - counted, not raised
            tally["other"] += 1
            if len(failures) < 5:
                failures.append(f"{type(err).__name__}: {str(err)[:120]} <- {repr(x)[:160]}")

    run()
    return tally, failures


def bag_case(episode: bytes, folder: Path):
    """A damaged copy of ``episode`` through each of replay, redrive and rerun."""
    def case(mutant) -> str:
        bag = folder / "mutant.mcap"
        bag.write_bytes(fz.mutate(episode, mutant))
        return _through_cli(bag, folder)
    return case


def _through_cli(bag: Path, folder: Path) -> str:
    for command in fz.CLI_COMMANDS:
        code, err = fz.cli_case([a.format(bag=bag, out=folder) for a in command])
        if code == 0 or len(err.strip().splitlines()) != 1 or "internal error" in err:
            raise AssertionError(f"{command[0]} exit {code}: {err.strip()[:200]}")
    return "rejected"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--patterns", type=int, default=10_000, help="pattern inputs in all")
    ap.add_argument("--bags", type=int, default=200, help="damaged bags (x 3 commands)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    rows = []
    per_kind = args.patterns // len(fz.PATTERN_CASES)
    for kind, (strategy, case) in fz.PATTERN_CASES.items():
        t0 = time.perf_counter()
        tally, failures = count(strategy, case, per_kind, args.seed)
        rows.append((kind, tally, time.perf_counter() - t0, failures))

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        episode = fz.rewrite_with_crcs(SAMPLE, folder / "episode.mcap").read_bytes()
        t0 = time.perf_counter()
        tally, failures = count(fz.bag_mutant(len(episode)), bag_case(episode, folder),
                                args.bags, args.seed)
        for name, make in (("wrong profile", fz.wrong_profile_bag),
                           ("foreign types", fz.foreign_types_bag)):
            tally["tried"] += 1
            try:
                tally[_through_cli(make(folder / f"{name.replace(' ', '_')}.mcap"), folder)] += 1
            except AssertionError as err:
                tally["other"] += 1
                failures.append(f"{name}: {err}")
        rows.append(("bags (replay, redrive, rerun)", tally, time.perf_counter() - t0, failures))

    print(f"{'inputs':32} {'tried':>7} {'accepted':>9} {'rejected':>9} {'other':>6} {'s':>7}")
    for kind, tally, dt, _ in rows:
        print(f"{kind:32} {tally['tried']:7d} {tally['accepted']:9d} {tally['rejected']:9d} "
              f"{tally['other']:6d} {dt:7.1f}")
    total = sum((t for _, t, _, _ in rows), Counter())
    print(f"{'all':32} {total['tried']:7d} {total['accepted']:9d} {total['rejected']:9d} "
          f"{total['other']:6d}")
    for kind, _, _, failures in rows:
        for f in failures:
            print(f"  {kind}: {f}")


if __name__ == "__main__":
    main()
