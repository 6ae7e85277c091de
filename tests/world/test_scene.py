"""The scene renders an empty attack canvas as the clean road, bit for bit, and its draw
order (occluders first, grass last) gives the same frames as the old order."""
import numpy as np
import pytest

from adverse_ros.drivers.expert import ExpertDriver
from adverse_ros.closed_loop import run_episode
from adverse_ros.patterns.families import load_pattern
from adverse_ros.patterns.canvas import render
from adverse_ros.world.scenarios import SCENARIOS
from adverse_ros.world.scene import LEGACY_LAYERS, Scene

PATTERN = render(load_pattern("patterns/two_lines.json"))


def _poses(world, town, scenario, k=4):
    """k poses of a real (expert) trajectory with the patch in view, and one without."""
    r = run_episode(world, ExpertDriver(), town, scenario)
    seen = [f.state.pose for f in r.frames if f.attack_in_view]
    unseen = [f.state.pose for f in r.frames if not f.attack_in_view]
    assert len(seen) >= k
    return [seen[i] for i in np.linspace(0, len(seen) - 1, k).astype(int)] + unseen[-1:]


@pytest.mark.parametrize("town", ["town_a", "town_b"])
def test_empty_canvas_is_the_clean_road_along_real_trajectories(world, town):
    world.load_town(town)
    clean = Scene(world.town)                                     # never painted
    legacy = Scene(world.town, LEGACY_LAYERS)
    shot = lambda scene, pose: scene.render(world.camera, pose, world.weather)  # noqa: E731
    empty = np.zeros((200, 200, 4), np.uint8)
    empty[..., :3] = 255                                          # colour, but no alpha
    try:
        for scenario in SCENARIOS if town == "town_a" else ("right_turn", "intersection_left"):
            poses = _poses(world, town, scenario)
            for canvas in (empty, PATTERN, None):
                world.set_decal(canvas)
                same = [np.array_equal(shot(world.scene, p), shot(clean, p)) for p in poses]
                if canvas is PATTERN:
                    assert not all(same[:-1]), scenario          # the paint shows in view
                else:
                    assert all(same), (scenario, "empty" if canvas is empty else "cleared")
            # the old draw order gives the same frames
            assert all(np.array_equal(shot(legacy, p), shot(clean, p)) for p in poses)
    finally:
        clean.close()
        legacy.close()


def test_painting_loads_only_tiles_under_the_patch_and_counts_memory(world):
    world.reset("town_a", "intersection_right")
    scene = world.scene
    loads, mb = scene.texture_loads, scene.texture_mb
    world.set_decal(PATTERN)
    n = len(scene._painted)
    assert 1 <= n <= 4 and scene.texture_loads == loads + n
    assert scene.texture_mb == pytest.approx(mb + n * 2.25)
    assert set(scene._painted) <= set(scene.patch_texels(world.attack))
    world.set_decal(None)
    assert not scene._painted and scene.texture_loads == loads + n


@pytest.mark.parametrize("town, scenarios", [("carla_town01", ("right_turn", "intersection_left")),
                                             ("town_a", ("left_turn",))])
def test_frustum_culling_draws_fewer_bodies_and_changes_no_pixel(world, town, scenarios):
    """Along real trajectories, painted and clean, the culled scene (bodies coming into view
    after being hidden, tiles retextured while hidden) renders what a scene that draws every
    body renders, and draws a minority of its bodies."""
    world.load_town(town)
    reference = Scene(world.town, cull=False)
    try:
        for scenario in scenarios:
            r = run_episode(world, ExpertDriver(), town, scenario)
            poses = [f.state.pose for f in r.frames][::6]
            reference.show_area(world.scenario.route.xy)
            for canvas in (None, PATTERN):
                world.set_decal(canvas)
                reference.set_decal(world.attack, canvas)
                drawn = []
                for pose in poses:
                    culled = world.scene.render(world.camera, pose, world.weather)
                    drawn.append(world.scene.culler.cull(world.camera.frustum_planes(pose)))
                    full = reference.render(world.camera, pose, world.weather)
                    assert np.array_equal(culled, full), (scenario, canvas is None, pose)
                total = reference.culler.cull(None)
                assert max(drawn) < total / 2, (scenario, max(drawn), total)
    finally:
        world.set_decal(None)
        reference.close()
