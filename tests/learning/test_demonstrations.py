import numpy as np

from adverse_ros.contract import Control
from adverse_ros.learning.demonstrations import DrivingNoise, jobs


def test_noise_perturbs_steering_and_speed_and_is_seeded():
    def trace(seed):
        noise = DrivingNoise(np.random.default_rng(seed), rate=0.2, slow_rate=0.1)
        return [noise(k, Control(0.1, 0.5, 0.0)) for k in range(300)]
    a, b = trace(1), trace(1)
    assert a == b
    steer = np.array([c.steer for c in a])
    assert (steer != 0.1).mean() > 0.3 and np.abs(steer - 0.1).max() <= 0.35 + 1e-9
    cuts = [c for c in a if c.throttle == 0.0]
    assert cuts and all(0.1 <= c.brake <= 0.5 for c in cuts)


def test_jobs_cover_every_route_and_weather_of_the_training_town_only():
    js = jobs(2)
    assert {j.weather for j in js} == {"clear_noon", "sunset", "overcast_rain"}
    routes = {j.route for j in js}
    assert {"right_turn", "intersection_left", "stem_right"} <= routes
    assert len({j.episode for j in js}) == len(js)
    # junction routes get twice the variants
    n = lambda r: sum(j.route == r for j in js)  # noqa: E731
    assert n("intersection_left") == 2 * n("straight")
