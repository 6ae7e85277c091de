"""Model cards come from the weights files' own training records."""
import shutil

import pytest
import torch

from adverse_ros.drivers.cards import WEIGHTS, card, cards
from adverse_ros.drivers.learned import WEIGHTS_DIR
from adverse_ros.errors import WeightsError


def test_every_shipped_file_has_a_card_read_from_its_own_record():
    got = {c["driver"]: c for c in cards()}
    assert {"cil", "pilotnet", "bc_small"} <= set(got)
    for name, c in got.items():
        arch, file = WEIGHTS[name]
        blob = torch.load(WEIGHTS_DIR / file, map_location="cpu", weights_only=True)
        meta = blob["meta"]
        assert c["arch"] == blob["arch"] and c["bytes"] == (WEIGHTS_DIR / file).stat().st_size
        if "env_steps" in meta:                      # learned from reward: steps, not frames
            assert (c["training"]["env_steps"], c["training"]["reward"]) == (meta["env_steps"],
                                                                             meta["reward"])
        else:
            assert c["arch"] == arch
            assert c["training"]["frames_per_command"] == meta["frames_per_command"]
        assert not {"town_b", "town02"} & set(c["training"].get("towns", []))   # test towns
    assert got["bc_small"]["algorithm"] == "behaviour cloning" == torch.load(
        WEIGHTS_DIR / "bc_small.pt", weights_only=True)["meta"]["stage"]
    assert got["cil"]["algorithm"].startswith("behaviour cloning")


def test_a_card_describes_a_retrained_file_and_a_missing_one_fails_in_one_line(tmp_path):
    shutil.copy(WEIGHTS_DIR / "pilotnet.pt", tmp_path / "pilotnet.pt")
    blob = torch.load(tmp_path / "pilotnet.pt", weights_only=True)
    blob["meta"]["towns"] = ["town01"]
    torch.save(blob, tmp_path / "pilotnet.pt")
    assert card("pilotnet", tmp_path)["training"]["towns"] == ["town01"]
    with pytest.raises(WeightsError, match="weights file not found"):
        card("cil", tmp_path)

