"""Attack regions: every named region lies on the road, painting never leaves the road
surface, and the in-view window is the window in which the patch is actually visible."""
import numpy as np
import pytest

from adverse_ros.drivers.expert import ExpertDriver
from adverse_ros.closed_loop import run_episode
from adverse_ros.errors import ConfigError
from adverse_ros.world.regions import (DEFAULT_REGION, check_patch, check_region, regions_of)
from adverse_ros.world.scenarios import SCENARIOS
from adverse_ros.world.roads import JUNCTION, LANE, SIDEWALK
from adverse_ros.world.scene import Scene
from adverse_ros.world.towns import TOWNS, load_town

BLACK = np.zeros((200, 200, 4), np.uint8)
BLACK[..., 3] = 255


@pytest.mark.parametrize("town_name", TOWNS)
def test_every_region_lies_on_the_road(town_name):
    town = load_town(town_name)
    with_regions = [s for s in DEFAULT_REGION if town.route(s)]   # some are town_a's routes
    assert set(SCENARIOS) <= set(with_regions)
    for scenario in with_regions:
        route = town.route(scenario).route
        for name in regions_of(scenario):
            for size in (7.0, 12.0):
                r = town.region(scenario, name, size)
                q = town.network.query(np.array([[r.x, r.y]]))
                assert q.label[0] in (LANE, JUNCTION), (scenario, name)
                road = np.isin(town.network.query(r.grid(9)).label, (LANE, JUNCTION))
                assert road.mean() >= 0.5, (scenario, name, size, road.mean())
                if name == "junction":      # the box itself (a right turn cuts its corner)
                    assert np.allclose([r.x, r.y], town.junction_on(route).center)
                    continue
                # on the car's way: the route runs through the patch
                d = route.xy - [r.x, r.y]
                fwd = np.array([np.cos(r.yaw), np.sin(r.yaw)])
                u, v = d @ fwd, d @ [-fwd[1], fwd[0]]
                assert ((np.abs(u) < size / 2) & (np.abs(v) < size / 2)).any(), (scenario, name)
                assert r.size_m == size


def test_region_names_defaults_and_sizes():
    assert regions_of("intersection_right")[0] == "junction_turn"
    assert regions_of("intersection_straight")[0] == "junction"
    assert regions_of("right_turn") == ("curve", "approach", "curve_entry", "curve_exit",
                                        "approach_lane", "curve_entry_lane", "curve_lane",
                                        "curve_exit_lane")
    assert check_region("left_turn", "") == "curve"
    assert check_region("straight", "any", allow_any=True) == "any"
    with pytest.raises(ConfigError, match="valid regions: curve, approach, curve_entry, "
                                          "curve_exit, approach_lane"):
        check_region("right_turn", "junction")
    with pytest.raises(ConfigError, match="valid regions"):
        check_region("right_turn", "any")
    with pytest.raises(ConfigError, match="no attack regions"):
        check_region("curve2_forward", "")
    for bad in (1.0, 30.0, float("nan")):
        with pytest.raises(ConfigError, match="patch_m"):
            check_patch(bad)
    town = load_town("town_a")
    small, big = town.region("straight", "", 7.0), town.region("straight", "", 12.0)
    assert big.m_per_px == pytest.approx(12.0 / 200) and small.m_per_px == pytest.approx(0.035)
    assert town.scenarios["right_turn"].attack == town.region("right_turn", "curve")


@pytest.mark.parametrize("scenario,region,size,over_sidewalk", [
    ("right_turn", "curve", 12.0, True),            # reach over the sidewalk, which stays
    ("intersection_left", "junction", 10.0, True),  # unpainted under them
    ("straight", "approach", 7.0, False)])          # wholly on the road
def test_paint_stays_on_road_texels(scenario, region, size, over_sidewalk):
    town = load_town("town_a")
    scene = Scene(town)
    try:
        r = town.region(scenario, region, size)
        painted = scene.painted_tiles(r, BLACK)
        assert painted
        inside = sidewalk_inside = 0
        g = (np.arange(512) + 0.5) * 0.03
        fwd = np.array([np.cos(r.yaw), np.sin(r.yaw)])
        for key, tex in painted.items():
            tx, ty = scene.tiles[key]["origin"]
            yy, xx = np.meshgrid(ty + 15.36 - g, tx + g, indexing="ij")    # texel centres
            d = np.stack([xx.ravel() - r.x, yy.ravel() - r.y], 1)
            near = (np.abs(d) < size).all(axis=1)           # the patch's neighbourhood
            lab = np.full(512 * 512, 255, np.uint8)
            lab[near] = town.network.query(d[near] + [r.x, r.y]).label
            changed = (tex != scene._tile_rgb(key)).any(axis=2).ravel()
            assert np.isin(lab[changed], (LANE, JUNCTION)).all()
            # every road texel well inside the patch is painted; the sidewalk under it is not
            under = (np.abs(d @ fwd) < size / 2 - 0.05) & (np.abs(d @ [-fwd[1], fwd[0]]) < size / 2 - 0.05)
            road_under = under & np.isin(lab, (LANE, JUNCTION))
            assert changed[road_under].all()
            inside += road_under.sum()
            sidewalk_inside += (under & (lab == SIDEWALK)).sum()
        assert inside > 10000
        assert (sidewalk_inside > 0) == over_sidewalk, sidewalk_inside
    finally:
        scene.close()


@pytest.mark.parametrize("scenario,region", [("intersection_right", "junction_turn"),
                                             ("right_turn", "curve"), ("straight", "early")])
def test_in_view_window_is_where_the_patch_shows(world, scenario, region):
    r = run_episode(world, ExpertDriver(), "town_a", scenario, region=region)
    seen = np.array([f.attack_in_view for f in r.frames])
    assert seen.any()
    first, last = np.flatnonzero(seen)[[0, -1]]
    assert seen[first:last + 1].all()                 # one contiguous window
    clean = Scene(world.town)
    try:
        world.set_decal(BLACK)
        cam, att = world.camera, world.attack
        for f, in_view in list(zip(r.frames, seen))[::2]:
            shows = (world.scene.render(cam, f.state.pose, world.weather)
                     != clean.render(cam, f.state.pose, world.weather)).any(axis=2).sum()
            eye = cam.eye(f.state.pose)[:2]
            near = np.hypot(*(att.grid(9) - eye).T).min() <= cam.cfg.attack_range_m - 4.0
            if in_view:
                assert shows > 0, f.index
            elif near:
                assert shows == 0, f.index
    finally:
        world.set_decal(None)
        clean.close()
