"""Networks, weight files and the learned drivers."""
import numpy as np
import pytest
import torch

from adverse_ros.contract import Control, LANE_FOLLOW, LEFT, Observation, RIGHT, STRAIGHT
from adverse_ros.drivers.learned import (CILDriver, PilotNetDriver, cil_brake_convention,
                                         prepare_image)
from adverse_ros.drivers.models import (CIL, MODELS, PilotNet, command_to_branch, fold_batchnorm,
                                        load_weights, save_weights)
from adverse_ros.errors import WeightsError


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


def _inputs(b=2):
    return torch.rand(b, 3, 88, 200), torch.rand(b) * 10, torch.full((b,), LANE_FOLLOW)


def test_forward_shapes_both_nets():
    x, v, c = _inputs(2)
    ctrl, spd, allb = CIL().eval()(x, v, c, return_branches=True)
    assert ctrl.shape == (2, 3) and spd.shape == (2, 1) and allb.shape == (2, 4, 3)
    ctrl, spd = PilotNet().eval()(x)
    assert ctrl.shape == (2, 3) and spd is None
    assert set(MODELS) == {"cil", "pilotnet"}


def test_cil_flatten_is_8192():
    feats = CIL().eval().features(torch.rand(2, 3, 88, 200))
    assert feats.shape == (2, 8192) == (2, CIL.FLAT)


def test_command_to_branch_mapping():
    codes = torch.tensor([LANE_FOLLOW, STRAIGHT, LEFT, RIGHT, 0, 1, 7])
    assert command_to_branch(codes).tolist() == [0, 1, 2, 3, 0, 0, 0]


@torch.no_grad()
def test_branch_selection_and_isolation():
    model = CIL().eval()
    codes = torch.tensor([LANE_FOLLOW, STRAIGHT, LEFT, RIGHT, 0])
    x = torch.rand(1, 3, 88, 200).repeat(5, 1, 1, 1)
    v = torch.full((5,), 4.0)
    ctrl, _, allb = model(x, v, codes, return_branches=True)
    for i, b in enumerate([0, 1, 2, 3, 0]):
        assert torch.equal(ctrl[i], allb[i, b])
    assert not torch.allclose(ctrl[0], ctrl[2])  # different branches, different outputs
    ctrl_fast, spd = model(x, v, codes, with_speed=False)  # runs only the selected branches
    assert spd is None and torch.allclose(ctrl_fast, ctrl, atol=1e-6)
    assert torch.allclose(model(x[:1], v[:1], codes[2:3])[0], ctrl[2:3], atol=1e-6)
    model.branches[2][-1].bias.add_(1.0)  # perturb only the LEFT branch
    ctrl2, _ = model(x, v, codes)
    changed = [not torch.allclose(ctrl[i], ctrl2[i]) for i in range(5)]
    assert changed == [False, False, True, False, False]


@torch.no_grad()
def test_pilotnet_crops_sky_rows():
    model = PilotNet().eval()
    x = torch.rand(1, 3, 88, 200)
    y = x.clone()
    y[..., :22, :] = 0.0  # rows above the crop do not matter
    assert torch.equal(model(x)[0], model(y)[0])
    assert torch.equal(model(x)[0], model(x[..., 22:, :])[0])


@pytest.mark.parametrize("name", ["cil", "pilotnet"])
def test_save_load_round_trip(tmp_path, name):
    model = MODELS[name]().eval()
    path = save_weights(model, tmp_path / "sub" / f"{name}.pt",
                        {"epochs": 3, "losses": [0.5, np.float32(0.25)]})
    loaded, meta = load_weights(name, path)
    assert meta == {"epochs": 3, "losses": [0.5, 0.25]}
    assert not loaded.training
    x, v, c = _inputs(2)
    with torch.no_grad():
        for t in model.state_dict().values():        # weights are stored as float16
            if t.is_floating_point():
                t.copy_(t.half().float())
        assert torch.equal(model(x, v, c)[0], loaded(x, v, c)[0])
    assert all(p.dtype == torch.float32 for p in loaded.parameters())
    assert not (tmp_path / "sub" / f"{name}.pt.tmp").exists()


def test_missing_file(tmp_path):
    with pytest.raises(WeightsError, match=r"weights file not found: .*make train"):
        load_weights("cil", tmp_path / "nope.pt")


def test_wrong_arch(tmp_path):
    path = save_weights(PilotNet(), tmp_path / "p.pt", {})
    with pytest.raises(WeightsError, match="'pilotnet' weights, expected 'cil'"):
        load_weights("cil", path)


def test_shape_mismatch_names_key(tmp_path):
    state = CIL().state_dict()
    state["branches.1.2.weight"] = torch.zeros(2, 256)
    torch.save({"arch": "cil", "state_dict": state, "meta": {}}, tmp_path / "bad.pt")
    with pytest.raises(WeightsError) as err:
        load_weights("cil", tmp_path / "bad.pt")
    msg = str(err.value)
    assert "branches.1.2.weight" in msg and "shape mismatch" in msg and "\n" not in msg


def test_missing_and_unexpected_keys(tmp_path):
    state = CIL().state_dict()
    del state["speed_head.2.bias"]
    torch.save({"arch": "cil", "state_dict": state, "meta": {}}, tmp_path / "m.pt")
    with pytest.raises(WeightsError, match="missing key 'speed_head.2.bias'"):
        load_weights("cil", tmp_path / "m.pt")
    state = PilotNet().state_dict()
    state["extra.weight"] = torch.zeros(1)
    torch.save({"arch": "pilotnet", "state_dict": state, "meta": {}}, tmp_path / "u.pt")
    with pytest.raises(WeightsError, match="unexpected key 'extra.weight'"):
        load_weights("pilotnet", tmp_path / "u.pt")


def test_corrupt_file(tmp_path):
    path = save_weights(PilotNet(), tmp_path / "c.pt", {})
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(WeightsError, match="corrupt weights file"):
        load_weights("pilotnet", path)
    (tmp_path / "g.pt").write_bytes(b"not a torch file at all")
    with pytest.raises(WeightsError, match="corrupt weights file"):
        load_weights("pilotnet", tmp_path / "g.pt")
    torch.save([1, 2, 3], tmp_path / "l.pt")
    with pytest.raises(WeightsError, match="corrupt weights file"):
        load_weights("pilotnet", tmp_path / "l.pt")


@torch.no_grad()
def test_fold_batchnorm_matches():
    model = CIL()
    for mod in model.modules():
        if isinstance(mod, torch.nn.BatchNorm2d):
            mod.running_mean.uniform_(-0.2, 0.2)
            mod.running_var.uniform_(0.5, 2.0)
            mod.weight.uniform_(0.5, 1.5)
            mod.bias.uniform_(-0.1, 0.1)
    model.eval()
    x, v, c = _inputs(2)
    ref = model(x, v, c)[0]
    fold_batchnorm(model)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
    assert torch.allclose(model(x, v, c)[0], ref, atol=1e-5)


def test_drivers_act(tmp_path):
    save_weights(CIL(), tmp_path / "cil.pt", {"note": "random"})
    save_weights(PilotNet(), tmp_path / "pilotnet.pt", {})
    rng = np.random.default_rng(0)
    for cls in (CILDriver, PilotNetDriver):
        drv = cls(tmp_path / f"{cls.name}.pt")
        assert drv.name in ("cil", "pilotnet")
        fast = cls(tmp_path / f"{cls.name}.pt", precision="bf16")
        for shape in [(88, 200, 3), (600, 800, 3)]:
            obs = Observation(rng.integers(0, 255, shape, dtype=np.uint8), 5.0, LEFT)
            ctrl = drv.act(obs)
            assert isinstance(ctrl, Control) and ctrl == ctrl.clipped()
            assert abs(fast.act(obs).steer - ctrl.steer) < 0.05
        raw = drv.predict(np.zeros((3, 88, 200, 3), np.uint8), [1, 2, 3], [2, 3, 4],
                          all_branches=True)
        assert raw.shape == (3, 3) and drv.last_output["branches"].shape[0] == 3


def test_driver_missing_weights(tmp_path):
    with pytest.raises(WeightsError, match="not found"):
        CILDriver(tmp_path / "cil.pt")


def test_prepare_image_and_brake_rule():
    assert prepare_image(np.zeros((176, 400, 3), np.uint8)).shape == (88, 200, 3)
    assert cil_brake_convention(0.0, 0.5, 0.05) == Control(0.0, 0.5, 0.0)
    assert cil_brake_convention(0.0, 0.5, 0.3) == Control(0.0, 0.5, 0.0)
    assert cil_brake_convention(0.0, 0.2, 0.6) == Control(0.0, 0.2, 0.6)
    assert cil_brake_convention(2.0, -0.1, 0.05) == Control(1.0, 0.0, 0.05)
