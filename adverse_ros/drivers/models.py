"""End-to-end driving networks (torch) and their weight files.

Both networks take ``image``: B x 3 x 88 x 200 float RGB in [0, 1] (the caller divides uint8
by 255) and return ``(controls, speed_pred)`` where controls is B x 3 = (steer, throttle,
brake), unbounded (callers clip). CIL additionally takes speed [m/s] and route command codes.

Weight file format: ``torch.save({"arch": name, "state_dict": ..., "meta": {...}})``, loaded
with ``weights_only=True``; see :func:`save_weights` / :func:`load_weights`.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from torch import nn

from adverse_ros.contract import LANE_FOLLOW, LEFT, RIGHT, STRAIGHT
from adverse_ros.errors import WeightsError

IMAGE_H, IMAGE_W = 88, 200
SPEED_SCALE = 25.0  # speed input and speed head are in units of (m/s) / 25, as in CIL
# Branch order of the released CIL model: follow, straight, left, right. Unknown -> follow.
BRANCH_OF_COMMAND = {LANE_FOLLOW: 0, STRAIGHT: 1, LEFT: 2, RIGHT: 3}
N_BRANCHES = 4
_BRANCH_LUT = torch.zeros(256, dtype=torch.long)
for _code, _branch in BRANCH_OF_COMMAND.items():
    _BRANCH_LUT[_code] = _branch


def command_to_branch(command_codes: torch.Tensor) -> torch.Tensor:
    """B int route codes -> B branch indices in [0, 4); anything unknown (0, 1, ...) -> 0."""
    codes = torch.as_tensor(command_codes).long().reshape(-1)
    return _BRANCH_LUT.to(codes.device)[codes.clamp(0, 255)]


def _conv(c_in: int, c_out: int, k: int, s: int, p_drop: float) -> nn.Sequential:
    # conv -> BatchNorm -> dropout -> ReLU, VALID padding (CIL block order)
    return nn.Sequential(nn.Conv2d(c_in, c_out, k, s, padding=0), nn.BatchNorm2d(c_out),
                         nn.Dropout(p_drop), nn.ReLU(inplace=True))


def _fc(n_in: int, n_out: int, p_drop: float) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, n_out), nn.Dropout(p_drop), nn.ReLU(inplace=True))


def _head(n_in: int, n_out: int, p_drop: float) -> nn.Sequential:
    # FC256 (dropout) - FC256 - linear output
    return nn.Sequential(_fc(n_in, 256, p_drop), _fc(256, 256, 0.0), nn.Linear(256, n_out))


class CIL(nn.Module):
    """Branched Conditional Imitation Learning network (Codevilla et al., ICRA 2018).

    Dropout follows the released CARLA 0.8 model (``dropout_vec``): conv 0.0, image FCs 0.3,
    speed FCs 0.5, joint FC 0.5, first FC of each branch 0.5. The paper text mentions 0.2
    after convs; pass ``conv_dropout=0.2`` for that. Flattened conv features: 256 x 2 x 16.
    """

    arch = "cil"
    FLAT = 256 * 2 * 16  # 8192 for an 88 x 200 input

    def __init__(self, conv_dropout: float = 0.0, img_fc_dropout: float = 0.3,
                 fc_dropout: float = 0.5):
        super().__init__()
        cd = conv_dropout
        self.conv = nn.Sequential(
            _conv(3, 32, 5, 2, cd), _conv(32, 32, 3, 1, cd),
            _conv(32, 64, 3, 2, cd), _conv(64, 64, 3, 1, cd),
            _conv(64, 128, 3, 2, cd), _conv(128, 128, 3, 1, cd),
            _conv(128, 256, 3, 1, cd), _conv(256, 256, 3, 1, cd))
        self.img_fc = nn.Sequential(_fc(self.FLAT, 512, img_fc_dropout),
                                    _fc(512, 512, img_fc_dropout))
        self.speed_fc = nn.Sequential(_fc(1, 128, fc_dropout), _fc(128, 128, fc_dropout))
        self.joint = _fc(512 + 128, 512, fc_dropout)
        self.branches = nn.ModuleList(_head(512, 3, fc_dropout) for _ in range(N_BRANCHES))
        self.speed_head = _head(512, 1, fc_dropout)

    def features(self, image: torch.Tensor) -> torch.Tensor:
        """B x 3 x 88 x 200 -> B x 8192 flattened conv features."""
        return torch.flatten(self.conv(image), 1)

    def forward(self, image: torch.Tensor, speed: torch.Tensor, command_codes: torch.Tensor,
                return_branches: bool = False, with_speed: bool = True):
        """image B x 3 x 88 x 200 in [0, 1]; speed B or B x 1 [m/s]; command_codes B ints.

        Returns controls B x 3 of the selected branch, predicted speed B x 1 in (m/s) / 25
        (None if not ``with_speed``), and with ``return_branches`` all branches B x 4 x 3.
        Without ``return_branches`` each branch runs only on the samples that select it.
        """
        x = self.img_fc(self.features(image))
        v = self.speed_fc(speed.reshape(-1, 1).to(x.dtype) / SPEED_SCALE)
        j = self.joint(torch.cat([x, v], dim=1))
        idx = command_to_branch(command_codes).to(j.device)
        spd = self.speed_head(x) if with_speed else None
        if return_branches:
            allb = torch.stack([b(j) for b in self.branches], dim=1)  # B x 4 x 3
            return allb[torch.arange(allb.shape[0], device=j.device), idx], spd, allb
        if j.shape[0] == 1:
            return self.branches[int(idx[0])](j), spd
        sel = j.new_empty(j.shape[0], 3)
        for b in torch.unique(idx).tolist():
            mask = idx == b
            sel[mask] = self.branches[b](j[mask])
        return sel, spd


class PilotNet(nn.Module):
    """NVIDIA PilotNet (Bojarski et al., 2016), unconditional (no speed, no command).

    The 88 x 200 input is cropped to 66 x 200 by dropping the top 22 rows (sky), which gives
    PilotNet's native input size without resampling. A fixed (not learned) normalisation
    maps [0, 1] to [-1, 1]; we use RGB, not the paper's YUV. The original predicted only
    steering (1/r); we output (steer, throttle, brake) so it can drive on its own.
    Conv features: 64 x 1 x 18 = 1152.
    """

    arch = "pilotnet"
    CROP_TOP = 22
    FLAT = 64 * 1 * 18

    def __init__(self, fc_dropout: float = 0.0):
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(3, 24, 5, 2), nn.ReLU(inplace=True),
            nn.Conv2d(24, 36, 5, 2), nn.ReLU(inplace=True),
            nn.Conv2d(36, 48, 5, 2), nn.ReLU(inplace=True),
            nn.Conv2d(48, 64, 3, 1), nn.ReLU(inplace=True),
            nn.Conv2d(64, 64, 3, 1), nn.ReLU(inplace=True))
        self.fc = nn.Sequential(
            nn.Linear(self.FLAT, 100), nn.Dropout(fc_dropout), nn.ReLU(inplace=True),
            nn.Linear(100, 50), nn.ReLU(inplace=True),
            nn.Linear(50, 10), nn.ReLU(inplace=True),
            nn.Linear(10, 3))

    def forward(self, image: torch.Tensor, speed: torch.Tensor | None = None,
                command_codes: torch.Tensor | None = None, return_branches: bool = False,
                with_speed: bool = False):
        """image B x 3 x 88 x 200 (or already 66 x 200) in [0, 1]; speed/command ignored.

        Returns (controls B x 3, None) — None where CIL returns its speed prediction.
        """
        if image.shape[-2] != 66:
            image = image[..., self.CROP_TOP:self.CROP_TOP + 66, :]
        x = torch.flatten(self.conv(image * 2.0 - 1.0), 1)
        out = self.fc(x)
        return (out, None, out.unsqueeze(1)) if return_branches else (out, None)


@torch.no_grad()
def fold_batchnorm(model: nn.Module) -> nn.Module:
    """Inference speed-up: fold every eval-mode BatchNorm2d that follows a Conv2d into the
    conv (weights and bias) and replace it with Identity. In place; returns the model.
    Only valid in eval mode; outputs match the unfolded net to float rounding."""
    for seq in model.modules():
        if not isinstance(seq, nn.Sequential):
            continue
        for i in range(len(seq) - 1):
            conv, bn = seq[i], seq[i + 1]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
                bias = conv.bias if conv.bias is not None else torch.zeros_like(bn.running_mean)
                conv.weight.mul_(scale.reshape(-1, 1, 1, 1))
                conv.bias = nn.Parameter((bias - bn.running_mean) * scale + bn.bias)
                seq[i + 1] = nn.Identity()
    return model


MODELS: dict[str, type[nn.Module]] = {"cil": CIL, "pilotnet": PilotNet}


def build_model(name: str, **kwargs) -> nn.Module:
    """Instantiate a registered network by name."""
    if name not in MODELS:
        raise WeightsError(f"unknown model {name!r}; choose one of {sorted(MODELS)}")
    return MODELS[name](**kwargs)


def _plain(meta: dict) -> dict:
    """Make meta loadable with weights_only=True (only JSON-like builtins)."""
    return json.loads(json.dumps(meta, default=lambda o: o.item() if hasattr(o, "item")
                                 else str(o)))


def save_weights(model: nn.Module, path: str | os.PathLike, meta: dict | None = None) -> Path:
    """Atomically write {"arch", "state_dict", "meta"} to ``path``; returns the path.
    Floating tensors are stored as float16 (CIL: 14 MB instead of 28 MB, within the 25 MB
    budget for shipped weights); loading copies them into the float32 model."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: (v.half() if v.is_floating_point() else v).detach().cpu().contiguous()
             for k, v in model.state_dict().items()}
    blob = {"arch": getattr(model, "arch", type(model).__name__.lower()),
            "state_dict": state, "meta": _plain(meta or {})}
    tmp = path.with_name(path.name + ".tmp")
    torch.save(blob, tmp)
    os.replace(tmp, path)
    return path


def check_state_dict(model: nn.Module, state: dict, path: Path) -> None:
    """Raise WeightsError naming the first missing/unexpected/mis-shaped key."""
    want = model.state_dict()
    for key, tensor in want.items():
        if key not in state:
            raise WeightsError(f"{path}: missing key {key!r} for {model.arch}")
        got = state[key]
        if not isinstance(got, torch.Tensor) or tuple(got.shape) != tuple(tensor.shape):
            shape = tuple(got.shape) if isinstance(got, torch.Tensor) else type(got).__name__
            raise WeightsError(f"{path}: shape mismatch at {key!r}: file {shape}, "
                               f"{model.arch} expects {tuple(tensor.shape)}")
    for key in state:
        if key not in want:
            raise WeightsError(f"{path}: unexpected key {key!r} for {model.arch}")


def load_weights(name: str, path: str | os.PathLike, **model_kwargs) -> tuple[nn.Module, dict]:
    """Load a weight file for network ``name``; returns (model in eval mode, meta)."""
    state, meta = read_weights(path, name, "run `make train` to produce it")
    model = build_model(name, **model_kwargs)
    return load_state(model, state, Path(path)), meta


def read_weights(path: str | os.PathLike, arch: str, hint: str) -> tuple[dict, dict]:
    """(state_dict, meta) of a weight file of network ``arch``; WeightsError in one line if
    it is missing (with ``hint``: how to make one), corrupt or another network's."""
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"weights file not found: {path}; {hint}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # zip, pickle, EOF errors all mean the same to the user
        first = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else ""
        raise WeightsError(f"corrupt weights file {path}: {type(exc).__name__} {first}"
                           ) from exc
    if not isinstance(blob, dict) or not {"arch", "state_dict"} <= set(blob):
        raise WeightsError(f"corrupt weights file {path}: not an adverse_ros weights dict")
    if blob["arch"] != arch:
        raise WeightsError(f"{path} holds {blob['arch']!r} weights, expected {arch!r}")
    if not isinstance(blob["state_dict"], dict):
        raise WeightsError(f"corrupt weights file {path}: state_dict is not a dict")
    return blob["state_dict"], dict(blob.get("meta") or {})


def load_state(model: nn.Module, state: dict, path: Path) -> nn.Module:
    """``model`` (float32, eval mode) with a checked state dict of the file at ``path``."""
    check_state_dict(model, state, path)
    model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in state.items()})
    return model.eval()
