"""Fuzzed bags: random truncation points, flipped bits, a wrong MCAP profile, another
project's message types. The core rejects every damaged bag with a one-line BagError, and
replay, redrive and rerun each end with one line and a non-zero status, never a hang
(the time guard bounds every test)."""
from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings

from adverse_ros.recording.bags import validate_bag
from adverse_ros.errors import BagError
from fuzz_inputs import (CLI_COMMANDS, bag_mutant, cli_case, foreign_types_bag, mutate,
                         rewrite_with_crcs, wrong_profile_bag)
from test_bags import make_messages, write_bag

pytestmark = pytest.mark.usefixtures("time_guard")
SAMPLE = __import__("pathlib").Path(__file__).resolve().parents[1] / "bags" / "sample_baseline.mcap"


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp("fuzz") / "small.mcap", make_messages()).read_bytes()


def test_every_truncated_or_bit_flipped_bag_is_a_one_line_bag_error(small_bag, tmp_path):
    path, seen = tmp_path / "mutant.mcap", []

    @settings(max_examples=120, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(bag_mutant(len(small_bag)))
    def run(mutant):
        path.write_bytes(mutate(small_bag, mutant))
        with pytest.raises(BagError) as err:
            validate_bag(path)
        assert "\n" not in str(err.value)
        seen.append(mutant[0])

    run()
    assert {"truncated", "flipped"} <= set(seen)


def test_replay_redrive_and_rerun_end_every_bad_bag_with_one_line_and_a_nonzero_status(tmp_path):
    episode = rewrite_with_crcs(SAMPLE, tmp_path / "episode.mcap").read_bytes()
    rng = random.Random(12)
    bags = {f"cut{k}": episode[:rng.randrange(len(episode))] for k in range(3)}
    bags.update({f"flip{k}": mutate(episode, ("flipped", [(rng.randrange(len(episode)),
                                                           rng.randrange(8))])) for k in range(3)})
    for name, data in bags.items():
        (tmp_path / f"{name}.mcap").write_bytes(data)
    wrong_profile_bag(tmp_path / "ros1.mcap")
    foreign_types_bag(tmp_path / "foreign.mcap")
    names = [*bags, "ros1", "foreign"]
    for name in names:
        for command in CLI_COMMANDS:
            argv = [a.format(bag=tmp_path / f"{name}.mcap", out=tmp_path) for a in command]
            code, err = cli_case(argv)
            assert code == 1, (argv, err)
            assert len(err.strip().splitlines()) == 1 and err.startswith("run_graph.py: error:"), \
                (argv, err)
            assert "internal error" not in err
