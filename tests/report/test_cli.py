"""run_graph.py report / explain / --foxglove: arguments, outputs and one-line errors."""
import pytest

from cli import build_parser, main
from synthetic_campaigns import make_campaign


@pytest.fixture(scope="module")
def expert_campaign(tmp_path_factory):
    return make_campaign(tmp_path_factory.mktemp("cli") / "camp", "random",
                         [([30, 40], 0.4, "safe"), ([100, 90], 1.1, "collision")], driver="expert")


def test_report_writes_into_the_campaign_by_default(expert_campaign, capsys):
    assert main(["report", str(expert_campaign)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {expert_campaign / 'report' / 'report.html'}" in out
    assert (expert_campaign / "report" / "summary.md").is_file()


def test_report_and_explain_errors_are_one_line(expert_campaign, tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 1
    assert main(["report", str(expert_campaign), "--top-k", "0"]) == 2
    bag = expert_campaign / "bags" / "attack_0001.mcap"
    assert main(["explain", str(bag), "--frames", "500"]) == 1
    assert main(["explain", str(tmp_path / "none.mcap")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(line.startswith("run_graph.py: error: ") for line in err)
    assert "frame 500 is out of range [0, 29]" in err[2] and "no baseline" in err[3]


def test_explain_writes_the_figure_next_to_the_bag(expert_campaign, capsys):
    bag = expert_campaign / "bags" / "attack_0001.mcap"
    assert main(["explain", str(bag), "--driver", "pilotnet"]) == 0
    assert (bag.parent / "explain_attack_0001_pilotnet.png").stat().st_size > 10_000
    assert "clean, frame" in capsys.readouterr().out


@pytest.mark.parametrize("cmd", [["drive"], ["attack"], ["replay", "x.mcap"]])
def test_foxglove_option_defaults_to_8765_and_checks_the_port(cmd):
    parser = build_parser()
    assert parser.parse_args(cmd).foxglove is None
    assert parser.parse_args(cmd + ["--foxglove"]).foxglove == 8765
    assert parser.parse_args(cmd + ["--foxglove", "9001"]).foxglove == 9001
    assert main(cmd + ["--foxglove", "70000"]) == 2
