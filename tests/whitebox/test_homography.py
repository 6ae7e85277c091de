"""The homography puts the patch where pybullet draws it: corner markers of the canvas land
within 1.5 px of the blobs pybullet renders; the canvas pixel of each road texel is the
scene's own; CameraInfo gives back the camera."""
import cv2
import numpy as np
import pytest

from adverse_ros.whitebox.projection import (apply, camera_from_info, canvas_to_image,
                                             ground_canvas_pixel)
from adverse_ros.world.camera import CameraConfig
from whitebox_scenes import canvas, expert_frames, world

MARK = 10      # px of each corner marker
MIN_AREA_PX = 5.0   # [px^2] smaller markers fall between TinyRenderer's samples


def test_patch_corners_land_where_pybullet_draws_them():
    # Corner by corner, not frame by frame: on the 200 x 88 camera the far markers are
    # sub-pixel while the near ones are still in view, so no frame shows all four.
    clean = expert_frames(region="junction")
    marked = expert_frames(region="junction", canvas_key=("", None, MARK))
    region = clean.attack_region()
    centres = np.array([[MARK / 2, MARK / 2], [200 - MARK / 2, MARK / 2],
                        [200 - MARK / 2, 200 - MARK / 2], [MARK / 2, 200 - MARK / 2]])
    seen = []
    for k in range(len(clean)):
        h = canvas_to_image(clean.camera, clean.poses[k], region)
        changed = (np.abs(marked.images[k].astype(int) - clean.images[k]).max(-1) > 30)
        _, _, _, centroids = cv2.connectedComponentsWithStats(changed.astype(np.uint8))
        for i, c in enumerate(centres):
            quad, w = apply(h, c + np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * MARK / 2)
            in_view = (w > 0).all() and (quad >= 2).all() and (quad[:, 0] <= 197).all() \
                and (quad[:, 1] <= 85).all()
            area, centroid = _area_centroid(quad)
            if not in_view or area < MIN_AREA_PX:
                continue        # out of view, or too small to be drawn as a blob
            d = np.hypot(*(centroids[1:] - centroid).T)
            assert len(d) and d.min() <= 1.5, \
                f"frame {k}: corner {i} marker expected at {centroid}, nearest blob " \
                f"{d.min() if len(d) else float('inf'):.2f} px away"
            seen.append(i)
    assert len(seen) >= 10 and len(set(seen)) >= 3, seen   # several poses, most corners


def _area_centroid(quad: np.ndarray) -> tuple[float, np.ndarray]:
    """Area [px^2] and area centroid of an image polygon (the marker as pybullet fills it;
    under perspective it is not the image of the marker's centre)."""
    x, y = quad[:, 0], quad[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    a = cross.sum() / 2
    return abs(a), np.array([((x + x1) * cross).sum(), ((y + y1) * cross).sum()]) / (6 * a)


def test_canvas_pixel_of_each_road_texel_is_the_scenes():
    w = world()
    clean = expert_frames()
    region = clean.attack_region()
    texels = w.scene.patch_texels(region)          # per tile: rows, cols, canvas pixel
    assert texels
    for tile, (rows, cols, px) in texels.items():
        tx, ty = w.scene.tiles[tile]["origin"]
        g = (np.arange(512) + 0.5) * 0.03
        xy = np.stack([tx + g[cols], ty + 512 * 0.03 - g[rows]], 1)
        assert np.array_equal(ground_canvas_pixel(region, xy), px)


def test_camera_from_camera_info():
    cfg = CameraConfig()
    fx = cfg.width_px / 2 / np.tan(np.radians(cfg.fov_h_deg) / 2)
    cam = camera_from_info(200, 88, [fx, 0, 100, 0, fx, 44, 0, 0, 1])
    assert cam.cfg.fov_h_deg == pytest.approx(cfg.fov_h_deg)
    assert np.allclose(cam.projection, world().camera.projection)
    from adverse_ros.errors import ConfigError
    with pytest.raises(ConfigError, match="centred pinhole"):
        camera_from_info(200, 88, [fx, 0, 90, 0, fx, 44, 0, 0, 1])
