"""Property-based fuzzing of the pattern inputs (pattern dicts, JSON text, family vectors,
canvases): every input is either accepted, and then renders a 200 x 200 x 4 uint8 canvas,
or rejected with one of the project's own one-line errors. bench/fuzz.py runs 10,000."""
from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings

from fuzz_inputs import PATTERN_CASES

FUZZ = settings(max_examples=150, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.mark.parametrize("kind", list(PATTERN_CASES))
def test_every_pattern_input_is_accepted_and_renders_or_rejected_with_our_error(kind):
    strategy, case = PATTERN_CASES[kind]
    outcomes = []

    @FUZZ
    @given(strategy)
    def run(x):
        outcomes.append(case(x))

    run()
    assert len(outcomes) >= 100
    assert {"accepted", "rejected"} <= set(outcomes)       # the generator reaches both sides
