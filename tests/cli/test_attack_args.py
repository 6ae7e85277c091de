"""The attack command's flags that a campaign folder keeps: unset, they take the folder's
stored value (so the same command resumes it), else the field's default."""
from dataclasses import asdict

from adverse_ros.attack.config import AttackConfig
from adverse_ros.attack.store import CampaignStore
from cli.attack import kept_or_default


def test_unset_flags_take_the_folders_stored_values_and_set_ones_win(tmp_path):
    stored = AttackConfig(pattern_family="single_line", optimizer="grid",
                          grid_resolution=(11, 34), budget=374, geometry="centred")
    with CampaignStore(tmp_path / "campaign.sqlite") as store:
        store.ensure_config(asdict(stored))
    kept = kept_or_default(str(tmp_path), geometry=None, grid_resolution=None,
                           objective_window="first80")
    assert kept == {"geometry": "centred", "grid_resolution": [11, 34],
                    "objective_window": "first80"}
    kept["objective_window"] = kept_or_default(str(tmp_path), objective_window=None)[
        "objective_window"]
    again = AttackConfig(pattern_family="single_line", optimizer="grid", budget=374, **kept)
    assert again.grid_resolution == (11, 34)          # the stored JSON list, as a grid
    with CampaignStore(tmp_path / "campaign.sqlite") as store:
        store.ensure_config(asdict(again))            # resumes: the same config


def test_without_a_folder_unset_flags_take_the_defaults(tmp_path):
    assert kept_or_default(str(tmp_path / "new"), grid_resolution=None, geometry=None) == {
        "grid_resolution": 5, "geometry": "adversedrive"}
    assert kept_or_default(None, grid_resolution=(3, 4)) == {"grid_resolution": (3, 4)}
