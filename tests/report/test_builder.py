"""The campaign report on synthetic campaigns: files, numbers, sections, errors."""
import re

import pytest

from adverse_ros.errors import ConfigError
from adverse_ros.reports import build_report
from synthetic_campaigns import GRID, campaigns, make_campaign  # noqa: F401 (fixture)

FIGURES = ["objective", "unique_successes", "surfaces", "histograms", "trajectories",
           "camera_strips", "steering", "explain"]


@pytest.fixture(scope="module")
def report(campaigns, tmp_path_factory):
    return build_report(campaigns, tmp_path_factory.mktemp("report"), top_k=3)


def test_report_holds_every_figure_embedded_and_as_a_file(report):
    assert [f.key for f in report.figures] == FIGURES
    assert report.notes == ()
    html = report.html.read_text()
    assert html.count('src="data:image/png;base64,') == len(FIGURES)
    assert not re.search(r'(src|href)="(https?:)?//', html)        # nothing to fetch
    for f in report.figures:
        assert f.png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_table_three_counts_and_wilson_intervals(report):
    md = report.summary.read_text()
    # random: 8 attacks, 5 safe, one each collision / offroad / opposite lane
    assert "| safe | 5 / 8 | 62.5 | 30.6–86.3 |" in md
    assert "| opposite lane | 1 / 8 | 12.5 | 2.2–47.1 |" in md
    # grid: 6 attacks, 3 safe, 2 collisions, 1 offroad
    assert "| collision | 2 / 6 | 33.3 | 9.7–70.0 |" in md
    assert "| random | random | single_line | abs_steer_diff | 8 | 3 (14–69 %) | episode 2 | 2.1000 |" \
        in md


def test_top_attacks_are_ranked_over_all_campaigns(report):
    md = report.summary.read_text()
    top = re.findall(r"^\| (random|grid) \| #(\d+) \| ([\d.]+) \|", md, re.M)
    assert top == [("random", "3", "2.1000"), ("random", "6", "1.9000"), ("grid", "1", "1.7000")]


def test_families_past_three_parameters_get_no_surfaces_and_expert_no_explain(tmp_path):
    camp = make_campaign(tmp_path / "expert", "random", [([1, 2, 3, 4], 0.5, "safe")],
                         pattern_family="two_lines", driver="expert")
    got = build_report([camp], tmp_path / "out")
    keys = [f.key for f in got.figures]
    assert "surfaces" not in keys and "explain" not in keys and "trajectories" in keys
    assert any("at most 3 parameters" in n for n in got.notes)
    assert any("'expert' is not a network" in n for n in got.notes)
    assert "no surfaces figure" in got.html.read_text()


def test_campaigns_of_different_scenarios_are_refused(campaigns, tmp_path):
    other = make_campaign(tmp_path / "other", "grid", GRID[:1], scenario="left_turn")
    with pytest.raises(ConfigError, match="differ in scenario"):
        build_report([campaigns[0], other], tmp_path / "out")


def test_a_folder_without_a_store_is_one_clear_error(tmp_path):
    with pytest.raises(ConfigError, match="not a campaign folder"):
        build_report([tmp_path], tmp_path / "out")
