"""The compositor paints a canvas into recorded frames as pybullet draws it, also over
frames recorded with another canvas; the open-loop objective has a usable gradient."""
import numpy as np
import torch

from adverse_ros.recording.traces import RunTrace
from adverse_ros.patterns.families import family
from adverse_ros.whitebox.attack import GradientConfig, OpenLoop, network
from adverse_ros.whitebox.compositor import Compositor
from adverse_ros.whitebox.soft_lines import line_table, soft_canvas
from whitebox_scenes import canvas, expert_frames, world

A = ("two_lines", (60.0, 20.0, 140.0, 145.0))
B = ("single_line", (110.0, 70.0))


def test_composited_frames_are_the_frames_pybullet_draws():
    # Clear weather: no grading, so every pixel can match exactly.
    painted_a, painted_b = expert_frames(canvas_key=(*A, 0)), expert_frames(canvas_key=(*B, 0))
    assert np.allclose(painted_a.poses, painted_b.poses)       # the expert ignores paint
    changed = np.abs(painted_b.images.astype(int) - painted_a.images).max(-1) > 30
    assert changed.sum() > 500                                  # the lines are in view
    comp = Compositor(world().town, painted_a)     # recorded with canvas A
    patch_px = len(comp.px.pixel)
    assert patch_px > 10_000
    for c, want in ((canvas(*B, 0), painted_b), (canvas(*A, 0), painted_a)):
        wrong = (comp.composite_canvas(c) != want.images).any(-1).sum()
        # A ground point on a texel edge may fall in the neighbouring texel in TinyRenderer's
        # float32 arithmetic (1 pixel in 20,000 here, bench/whitebox.py); nothing else.
        assert wrong <= 1e-4 * patch_px, (wrong, patch_px)

def test_gradient_is_finite_and_non_zero_for_a_line_in_view():
    clean = expert_frames()
    ref = RunTrace(steer=clean.steer, xy=clean.poses[:, :2], in_view=clean.in_view)
    cfg = GradientConfig(restarts=1, max_frames=4, threads=1)
    problem = OpenLoop(network("cil"), clean, "abs_steer_diff", ref, cfg, world().town)
    fam = family("two_lines")
    x = torch.tensor([A[1]], dtype=torch.float32, requires_grad=True)
    alpha, grey = soft_canvas(line_table(fam, x), cfg.tau_px)
    with torch.no_grad():
        assert float(problem.comp.composite(alpha, grey).std()) > 0
    problem.value(alpha, grey).sum().backward()
    g = x.grad.numpy()
    assert np.isfinite(g).all() and np.abs(g).max() > 0, g

