"""Defence fine-tuning: random patterns land on the road of training frames, and a short
fine-tune resumes and writes float16 weights that load with weights_only."""
import cv2
import numpy as np
import pytest
import torch

from adverse_ros.drivers.models import load_weights
from adverse_ros.learning.dataset import write_shard
from adverse_ros.learning.defence import (DefenceConfig, PaintConfig, Painter, finetune,
                                         random_canvas, random_region)
from adverse_ros.whitebox.compositor import Compositor
from adverse_ros.whitebox.projection import ground_canvas_pixel, image_ground_points
from whitebox_scenes import expert_frames, world


@pytest.mark.parametrize("weather", ["clear_noon", "overcast_rain"])
def test_painter_paints_the_ground_under_a_patch_as_the_compositor_does(weather):
    frames = expert_frames(weather)
    cfg = PaintConfig(probability=1.0)
    painter = Painter("town_a", cfg)
    changed = 0
    for k in range(10, 60, 10):
        img = frames.images[k]
        out = painter.paint(img, frames.poses[k], weather, 3, k, np.random.default_rng(k))
        diff = np.abs(out.astype(int) - img).max(-1) > 0
        changed += int(diff.sum())
        rng = np.random.default_rng(k)             # the same draws, through the compositor
        region = random_region(rng, frames.poses[k], cfg)
        canvas = random_canvas(rng, cfg.max_lines)
        xy, ok = image_ground_points(frames.camera, frames.poses[k])
        patch = (ok & (ground_canvas_pixel(region, xy) >= 0)).reshape(diff.shape)
        if weather == "overcast_rain":             # the wet blur spreads a change by 1 px
            patch = cv2.dilate(patch.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        assert not (diff & ~patch).any()           # only the ground under the patch changes
        want = Compositor(world().town, frames.subset([k]), region).composite_canvas(canvas)[0]
        assert np.abs(out.astype(int) - want).max() <= 1       # float64 vs float32 grading
    assert changed > 200


def _shards(folder):
    f = expert_frames()
    n = len(f) // 2
    for ep in (0, 1):
        sl = slice(ep * n, (ep + 1) * n)
        m = len(f.images[sl])
        write_shard(folder / f"episode_{ep:04d}.npz", compress=False, images=f.images[sl],
                    speed_mps=f.speeds[sl], command=f.commands[sl], steer=f.steer[sl],
                    throttle=np.full(m, 0.5), brake=np.zeros(m), episode=np.full(m, ep),
                    town=np.array(["town_a"] * m), weather=np.array(["clear_noon"] * m),
                    scenario=np.array(["intersection_right"] * m), pose=f.poses[sl])


def test_fine_tune_resumes_and_ships_weights_only_float16(tmp_path):
    _shards(tmp_path)
    cfg = DefenceConfig(shards=str(tmp_path), out_weights=str(tmp_path / "defended.pt"),
                        run_dir=str(tmp_path / "run"), epochs=0.2, batch_size=8,
                        checkpoint_every=1, threads=1, val_fraction=0.5,
                        paint=PaintConfig(probability=1.0))
    got = finetune(cfg, progress=False)
    assert got["steps"] == got["of_steps"] >= 1 and got["stopped"] == "steps"
    blob = torch.load(tmp_path / "defended.pt", map_location="cpu", weights_only=True)
    assert all(v.dtype == torch.float16 for v in blob["state_dict"].values()
               if v.is_floating_point())
    model, meta = load_weights("cil", tmp_path / "defended.pt")
    assert meta["defence"]["steps"] == got["steps"]
    base, _ = load_weights("cil", "weights/cil.pt")
    assert any(not torch.equal(a, b) for a, b in zip(model.state_dict().values(),
                                                      base.state_dict().values()))
    again = finetune(cfg, progress=False)            # resumes: nothing left to do
    assert again["steps"] == got["steps"] and again["fine_tune_s"] == pytest.approx(
        got["fine_tune_s"], abs=5.0)


def test_the_shipped_defended_cil_loads_weights_only():
    from adverse_ros.drivers.learned import WEIGHTS_DIR
    from adverse_ros.drivers.registry import make_driver
    path = WEIGHTS_DIR / "cil_defended.pt"
    assert path.stat().st_size <= 25e6
    blob = torch.load(path, map_location="cpu", weights_only=True)
    assert blob["arch"] == "cil" and "defence" in blob["meta"]
    assert all(v.dtype == torch.float16 for v in blob["state_dict"].values()
               if v.is_floating_point())
    driver = make_driver("cil_defended")
    assert driver.name == "cil_defended"
    base = make_driver("cil")
    assert any(not torch.equal(a, b) for a, b in zip(driver.model.state_dict().values(),
                                                      base.model.state_dict().values()))


def test_defend_refuses_a_missing_campaign_and_other_drivers_in_one_line(tmp_path):
    from fuzz_inputs import cli_case
    code, err = cli_case(["defend", "--campaign", str(tmp_path)])
    assert code != 0 and len(err.strip().splitlines()) == 1, err
    assert "not a campaign folder" in err and "internal error" not in err, err
    code, err = cli_case(["defend", "--driver", "pilotnet", "--campaign", str(tmp_path)])
    assert code != 0 and "fine-tunes the CIL" in err, err
