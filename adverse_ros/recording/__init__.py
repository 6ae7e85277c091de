"""Recorded episodes: MCAP bags, their completeness checks, control traces, replay pacing
and open-loop redrive."""
