"""The samplers study: its plan, a study that grows by cells, and its tables, comparisons,
figure and page from stores filled by hand."""
import csv
import math

import pytest

from adverse_ros.errors import ConfigError
from adverse_ros.patterns.families import family
from adverse_ros.attack.store import CampaignStore
from adverse_ros.study import Study
from adverse_ros.study.plan import SAMPLER_CELLS, SAMPLER_SEEDS, SAMPLERS, samplers_plan
from adverse_ros.study.samplers import comparisons, default_choice, summary, write_samplers_results
from adverse_ros.study.tables import load


def _meta(cells, scale=1.0, drivers=("cil",)):
    return {"study": "samplers", "scale": scale, "drivers": list(drivers), "sections": list(cells)}


def test_every_strategy_runs_every_seed_on_every_cell_with_the_same_problem():
    specs = samplers_plan(1.0)
    assert len(specs) == len(SAMPLER_CELLS) * len(SAMPLERS) * len(SAMPLER_SEEDS)
    assert len({s.name for s in specs}) == len(specs)
    for cell in SAMPLER_CELLS:
        mine = [s.config for s in specs if s.config.scenario == cell]
        assert {c.optimizer for c in mine} == set(SAMPLERS)
        # one problem per cell: only the strategy and the seed differ
        assert len({(c.town, c.regions, c.pattern_family, c.objective, c.budget, c.warmup,
                     c.driver, c.patch_m, c.weather) for c in mine}) == 1
        assert all(c.budget <= c.grid_resolution ** 4 for c in mine)
    junction = [s.config for s in specs if s.config.scenario == "intersection_right"]
    assert {c.regions for c in junction} == {("junction_turn",)}
    assert not [s for s in samplers_plan(1.0, ("expert",)) if s.tag == "gradient"]  # no network
    with pytest.raises(ConfigError, match="unknown cell 'curve'; valid cells: right_turn"):
        samplers_plan(1.0, sections=("curve",))


def test_a_study_given_more_cells_grows_and_a_smaller_set_is_refused(tmp_path):
    one = ("intersection_right",)
    Study.open(tmp_path, samplers_plan(0.1, sections=one), _meta(one, 0.1))
    both = ("straight", "intersection_right")
    grown = Study.open(tmp_path, samplers_plan(0.1, sections=both), _meta(both, 0.1))
    assert grown.manifest()["sections"] == list(both)
    assert len(grown.manifest()["specs"]) == 2 * len(SAMPLERS) * len(SAMPLER_SEEDS)
    with pytest.raises(ConfigError, match="sections"):
        Study.open(tmp_path, samplers_plan(0.1, sections=one), _meta(one, 0.1))


def _fill(study, name, hits, objective=None, spent=0.25):
    """hits: one bool per attack (a collision, each with its own canvas, or safe)."""
    spec = study.by_name[name]
    space = family(spec.config.pattern_family)
    with CampaignStore(study.folder(spec) / "campaign.sqlite") as store:
        store.add_episode("baseline", infraction_class="safe", termination="goal", frames=9)
        for i, hit in enumerate(hits):
            params = [10.0 + 5 * i, 30.0, 150.0, 100.0]
            store.add_episode("attack", index=i, parameters=params,
                              pattern=space.to_pattern(params).to_dict(),
                              objective=float(i if objective is None else objective[i]),
                              infraction_class="collision" if hit else "safe",
                              termination="goal", frames=9, propose_s=spent)


def test_tables_comparisons_figure_and_page_from_the_stores(tmp_path):
    cells = ("straight", "intersection_right")
    study = Study.open(tmp_path, samplers_plan(0.5, sections=cells), _meta(cells, 0.5))
    budget = study.specs[0].config.budget
    for seed in SAMPLER_SEEDS:
        # at the junction BO hits from its second attack on, random only at its last
        _fill(study, f"samplers-cil-intersection_right-bo-s{seed}",
              [i > 0 for i in range(budget)], spent=1.5)
        _fill(study, f"samplers-cil-intersection_right-random-s{seed}",
              [i == budget - 1 for i in range(budget)], objective=[0.5] * budget, spent=0.001)
        _fill(study, f"samplers-cil-straight-bo-s{seed}", [False] * budget)
    runs = [load(study.folder(s), s) for s in study.specs]
    rows = {(r["cell"], r["optimizer"]): r for r in summary(runs)}
    bo, rnd = rows["intersection_right", "bo"], rows["intersection_right", "random"]
    n = budget * len(SAMPLER_SEEDS)
    assert (bo["unique_k"], bo["unique_n"]) == ((budget - 1) * len(SAMPLER_SEEDS), n)
    assert (rnd["unique_k"], rnd["first_success_median"]) == (len(SAMPLER_SEEDS), budget)
    assert (bo["first_success_median"], bo["first_success_min"], bo["runs_with_success"]) == \
        (2, 2, len(SAMPLER_SEEDS))
    assert bo["best_objective_median"] == budget - 1 and rnd["best_objective_median"] == 0.5
    assert (bo["propose_s_median"], rnd["propose_s_median"]) == (1.5, 0.001)
    straight = rows["straight", "bo"]
    assert straight["runs_with_success"] == 0 and straight["first_success_median"] == math.inf
    assert rows["straight", "halton"]["unique_n"] == 0          # nothing ran: no episodes

    pairs = {p["finding"]: p for p in comparisons(list(rows.values()))}
    # bo against random pools both cells they ran (random ran at the junction only)
    assert pairs["bo beats random"]["cells"] == "intersection_right"
    assert pairs["bo beats random"]["verdict"] == "confirmed"
    assert "bo_wrap beats bo" not in pairs                      # bo_wrap ran nowhere
    assert default_choice(list(pairs.values()))["verdict"] == "bo"     # nothing beat bo
    beaten = {**pairs["bo beats random"], "strategy": "tpe", "against": "bo"}
    assert default_choice([beaten])["verdict"] == "tpe"
    assert default_choice([{**beaten, "strategy": "gradient"}])["verdict"] == "bo"  # white-box

    page = write_samplers_results(study)
    text = page.read_text()
    assert "| bo beats random |" in text and "after the budget" in text
    assert (page.parent / "figures" / "samplers.png").stat().st_size > 10_000
    with open(page.parent / "samplers.csv") as f:
        assert len(list(csv.DictReader(f))) == len(cells) * len(SAMPLERS)   # run or not
