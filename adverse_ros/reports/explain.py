"""Why the network steered as it did (the paper's Sec. V-D), ROS-free.

- ``deconvnet`` (CIL): Zeiler & Fergus' DeConvNet. The strongest activations of one conv
  block are kept, the others set to zero, and projected back to the pixels through the
  reversed ReLU, batch norm and transposed convolutions (captum's ``Deconvolution``, which
  is exactly that rule on the backward pass). The paper uses the top 200 activations of the
  fifth block: deeper blocks have too few non-zero activations, shallower ones too little
  context.
- ``visual_backprop`` (PilotNet): Bojarski et al.'s VisualBackProp. The channel means of
  each ReLU output, from the deepest up, scaled up with an all-ones transposed convolution of
  that layer's kernel and stride and multiplied into the next shallower mean. PilotNet's
  deepest map is one row high, so the mask is weighted to the middle rows of its 66-row
  crop: it places things left and right well, but misses a bar within ~20 px of the crop's
  top or bottom edge (measured on a synthetic bar, tests/report/test_explain.py).

Both return an 88 x 200 float map in [0, 1] (1 = strongest). ``explain_episode`` draws the
Fig. 8 comparison: baseline and attack at the same frame, and a clean frame steering the
way the attack pushed.
"""
from __future__ import annotations

import copy
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ..contract import INFRACTIONS
from ..drivers.learned import WEIGHTS_DIR, prepare_image, to_tensor
from ..drivers.models import CIL, IMAGE_H, IMAGE_W, PilotNet, load_weights
from ..errors import ConfigError
from ..recording.bags import read_episode
from ..recording.redrive import recorded_frames
from ..recording.replay import check_same_cell

DECONV_LAYER, DECONV_TOP = 5, 200        # the paper's choice (Sec. V-D)
OTHER_WAY_MIN_STEER = 0.02               # [-1, 1] less than this is not a turn
EXPLAINABLE = ("cil", "pilotnet")


class _TopActivations(nn.Module):
    """Sum of the ``top`` largest activations of ``blocks`` (B x 1); the rest count zero."""

    def __init__(self, blocks: nn.Module, top: int):
        super().__init__()
        self.blocks, self.top = blocks, top

    def forward(self, x):
        flat = self.blocks(x).flatten(1)
        keep = torch.zeros_like(flat).scatter_(
            1, flat.detach().topk(min(self.top, flat.shape[1]), dim=1).indices, 1.0)
        return (flat * keep).sum(1, keepdim=True)


def _probe(model: nn.Module) -> nn.Module:
    """An eval-mode float copy with out-of-place ReLUs (backward hooks need them)."""
    probe = copy.deepcopy(model).float().eval()
    for m in probe.modules():
        if isinstance(m, nn.ReLU):
            m.inplace = False
    return probe


def _normalised(m: np.ndarray) -> np.ndarray:
    top = float(m.max())
    return m / top if top > 0 else m


def deconvnet(model: CIL, image: np.ndarray, layer: int = DECONV_LAYER,
              top: int = DECONV_TOP) -> np.ndarray:
    """DeConvNet reconstruction of the ``top`` strongest activations of conv block ``layer``
    (1-based, 1..8) for one H x W x 3 uint8 image: 88 x 200 map, |reconstruction| summed
    over colour channels, scaled to [0, 1]."""
    from captum.attr import Deconvolution

    if not 1 <= layer <= len(model.conv):
        raise ConfigError(f"layer={layer} is out of range [1, {len(model.conv)}]")
    if top < 1:
        raise ConfigError(f"top={top} must be >= 1")
    probe = _TopActivations(_probe(model).conv[:layer], top)
    x = to_tensor(prepare_image(image)[None]).contiguous()
    with warnings.catch_warnings():      # captum says it set requires_grad and hooks ReLUs
        warnings.simplefilter("ignore", UserWarning)
        rec = Deconvolution(probe).attribute(x, target=0)
    return _normalised(rec[0].abs().sum(0).detach().numpy())


def visual_backprop(model: PilotNet, image: np.ndarray) -> np.ndarray:
    """VisualBackProp mask of PilotNet for one H x W x 3 uint8 image: 88 x 200 in [0, 1]
    (the 22 sky rows PilotNet crops away are zero)."""
    probe = _probe(model)
    convs = [m for m in probe.conv if isinstance(m, nn.Conv2d)]
    means: list[torch.Tensor] = []
    hooks = [m.register_forward_hook(lambda _m, _i, out: means.append(out.mean(1, keepdim=True)))
             for m in probe.conv if isinstance(m, nn.ReLU)]
    x = to_tensor(prepare_image(image)[None]).contiguous()
    x = x[..., PilotNet.CROP_TOP:PilotNet.CROP_TOP + 66, :] * 2.0 - 1.0
    try:
        with torch.no_grad():
            probe.conv(x)
    finally:
        for h in hooks:
            h.remove()
    sizes = [x.shape[-2:]] + [m.shape[-2:] for m in means]
    with torch.no_grad():
        mask = means[-1] / means[-1].max().clamp_min(1e-12)
        for i in range(len(convs) - 1, -1, -1):
            k, s = convs[i].kernel_size, convs[i].stride
            want, have = sizes[i], mask.shape[-2:]
            pad = [want[d] - ((have[d] - 1) * s[d] + k[d]) for d in range(2)]
            mask = F.conv_transpose2d(mask, torch.ones(1, 1, *k), stride=s, output_padding=pad)
            if i > 0:
                prev = means[i - 1]
                mask = mask * prev / prev.max().clamp_min(1e-12)
    out = np.zeros((IMAGE_H, IMAGE_W))
    out[PilotNet.CROP_TOP:PilotNet.CROP_TOP + 66] = mask[0, 0].numpy()
    return _normalised(out)


def saliency(arch: str, model: nn.Module, image: np.ndarray) -> np.ndarray:
    """The method of the paper for the network: DeConvNet for CIL, VisualBackProp for PilotNet."""
    return deconvnet(model, image) if arch == "cil" else visual_backprop(model, image)


def method_name(arch: str) -> str:
    return "DeConvNet" if arch == "cil" else "VisualBackProp"


def network_steer(model: nn.Module, frame) -> float:
    """Steer the network answers for one recorded frame (speed and command as recorded)."""
    x = to_tensor(prepare_image(frame.image)[None]).contiguous()
    with torch.no_grad():
        out, *_ = model(x, torch.tensor([frame.speed_mps]), torch.tensor([frame.command]))
    return float(out[0, 0])


def load_network(arch: str, weights: str | Path | None = None) -> nn.Module:
    """The shipped (or given) weights of ``arch`` in a float32 eval-mode network."""
    if arch not in EXPLAINABLE:
        raise ConfigError(f"explain needs a network driver ({', '.join(EXPLAINABLE)}), "
                          f"not {arch!r}")
    model, _ = load_weights(arch, Path(weights) if weights else WEIGHTS_DIR / f"{arch}.pt")
    return model.eval()


# ----------------------------------------------------------------------------- episodes
@dataclass(frozen=True)
class Case:
    """One panel pair of Fig. 8: a frame, what the network saw and answered, its map."""

    title: str
    image: np.ndarray          # 88 x 200 x 3 uint8
    steer: float | None        # recorded control [-1, 1], + = right
    net_steer: float           # the explained network's own steer on this frame
    saliency: np.ndarray       # 88 x 200 in [0, 1]


def in_view_by_frame(bag: str | Path, n: int) -> np.ndarray:
    """(n,) bool: the attack region in view, per frame in stamp order."""
    flags = {}
    for _, _, _, msg in read_episode(bag).decoded([INFRACTIONS]):
        flags[msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec] = bool(
            msg.attack_region_in_view)
    stamps = sorted(flags)[:n]
    return np.array([flags[t] for t in stamps] + [False] * (n - len(stamps)))


def _steers(frames) -> np.ndarray:
    return np.array([np.nan if f.steer is None else f.steer for f in frames])


def choose_frames(attack_bag, attack, base) -> list[int]:
    """The frame where the patch is in view and the attack's steering departs most from the
    baseline's (frames are the same sim time in both: lockstep from the same start)."""
    n = min(len(attack), len(base))
    diff = np.abs(_steers(attack)[:n] - _steers(base)[:n])
    view = in_view_by_frame(attack_bag, n)
    pool = np.flatnonzero(view & np.isfinite(diff)) if view.any() else np.flatnonzero(
        np.isfinite(diff))
    if not len(pool):
        raise ConfigError("no frame with a recorded control in both episodes")
    return [int(pool[np.argmax(diff[pool])])]


def other_way_frame(frames, direction: float) -> int:
    """The clean frame steering hardest in ``direction`` (sign), e.g. a legitimate left
    turn when the attack pushed left."""
    s = _steers(frames) * np.sign(direction or 1.0)
    return int(np.nanargmax(s))


def explain_cases(attack_bag, baseline_bag, arch: str, frames: list[int] | None = None,
                  other_bag=None, weights=None) -> list[Case]:
    """Fig. 8 cases: for each frame k, (baseline k, attack k); then the clean frame (of
    ``other_bag``, default the baseline) that steers the way the attack pushed at the first k.
    The baseline must be of the attack's town, scenario and weather (ConfigError); the other
    bag may be any clean run."""
    check_same_cell(attack_bag, baseline_bag)
    model = load_network(arch, weights)
    attack, base = recorded_frames(attack_bag), recorded_frames(baseline_bag)
    frames = frames or choose_frames(attack_bag, attack, base)
    n = min(len(attack), len(base))
    bad = [k for k in frames if not 0 <= k < n]
    if bad:
        raise ConfigError(f"frame {bad[0]} is out of range [0, {n - 1}]")
    cases = []
    for k in frames:
        for name, eps in (("baseline", base), ("attack", attack)):
            f = eps[k]
            cases.append(_case(f"{name}, frame {k}", f, arch, model))
    push = (attack[frames[0]].steer or 0.0) - (base[frames[0]].steer or 0.0)
    other = recorded_frames(other_bag) if other_bag else base
    j = other_way_frame(other, push)
    side = "right" if push > 0 else "left"
    turns = (other[j].steer or 0.0) * np.sign(push or 1.0) > OTHER_WAY_MIN_STEER
    title = (f"clean, frame {j}: steering {side} on its own" if turns else
             f"clean, frame {j}: no clean frame steers {side}; nearest")
    cases.append(_case(title, other[j], arch, model))
    return cases


def _case(title: str, frame, arch: str, model) -> Case:
    return Case(title, frame.image, frame.steer, network_steer(model, frame),
                saliency(arch, model, frame.image))


def explain_figure(cases: list[Case], arch: str):
    """Matplotlib figure: camera input on top, the reconstruction below, one column a case."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(cases), figsize=(3.3 * len(cases), 3.8), squeeze=False)
    for c, case in enumerate(cases):
        steer = "-" if case.steer is None else f"{case.steer:+.2f}"
        axes[0, c].imshow(case.image)
        axes[0, c].set_title(f"{case.title}\nsteer: driven {steer}, {arch} {case.net_steer:+.2f}",
                             fontsize=8)
        axes[1, c].imshow(case.image.mean(2), cmap="gray", alpha=0.45)
        axes[1, c].imshow(case.saliency, cmap="inferno", alpha=0.75, vmin=0, vmax=1)
        for ax in axes[:, c]:
            ax.axis("off")
    fig.suptitle(f"top: camera input; bottom: {method_name(arch)} reconstruction", fontsize=9)
    fig.tight_layout(pad=0.5, rect=(0, 0, 1, 0.93))
    return fig
