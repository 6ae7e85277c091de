"""Per-frame inference latency of CIL and PilotNet on one CPU core, batch 1, 88 x 200.

    python bench/inference.py [--calls 200] [--threads 1] [--compile]

Prints median / p90 wall ms and mean CPU ms per call (CPU time is less sensitive to other
processes on a busy machine) for several variants. Uses weights/<arch>.pt when present,
random weights otherwise (latency does not depend on the weight values).
"""
from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from adverse_ros.contract import Observation  # noqa: E402
from adverse_ros.drivers.learned import (WEIGHTS_DIR, CILDriver, PilotNetDriver,  # noqa: E402
                                         to_tensor)
from adverse_ros.drivers.models import (MODELS, fold_batchnorm, load_weights,  # noqa: E402
                                        save_weights)
from adverse_ros.errors import WeightsError  # noqa: E402


def get_model(name: str) -> tuple[torch.nn.Module, str]:
    try:
        model, _ = load_weights(name, WEIGHTS_DIR / f"{name}.pt")
        return model, f"weights/{name}.pt"
    except WeightsError:
        return MODELS[name]().eval(), "random weights (no weights file)"


def timed(fn, calls: int, warmup: int = 20) -> tuple[float, float, float]:
    """Returns (median ms, p90 ms, mean CPU ms) of fn() over ``calls`` calls."""
    for _ in range(warmup):
        fn()
    wall = []
    c0 = time.process_time()
    for _ in range(calls):
        t = time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t)
    cpu = (time.process_time() - c0) / calls
    w = np.array(wall) * 1e3
    return float(np.median(w)), float(np.percentile(w, 90)), cpu * 1e3


class _Wrap(torch.nn.Module):
    """Traceable wrapper: tensors only out, all CIL branches computed (no data-dependent
    branch choice, which tracing would freeze)."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, x, v, c):
        return self.model(x, v, c, return_branches=True, with_speed=False)[0]


def variants(name: str, model: torch.nn.Module, use_compile: bool):
    """Yield (label, callable) pairs; each callable runs one batch-1 forward."""
    img = np.random.default_rng(0).integers(0, 255, (1, 88, 200, 3), dtype=np.uint8)
    x_cl = to_tensor(img)                       # channels_last view of the NHWC buffer
    x = x_cl.contiguous()
    v, c = torch.tensor([5.0]), torch.tensor([2])
    yield "eager fp32 NCHW, all branches+speed", lambda: model(x, v, c, True, True)
    yield "eager fp32 NCHW", lambda: model(x, v, c, with_speed=False)
    m_cl = copy.deepcopy(model).to(memory_format=torch.channels_last)
    yield "eager fp32 channels_last", lambda: m_cl(x_cl, v, c, with_speed=False)
    m_f = fold_batchnorm(copy.deepcopy(m_cl))
    yield "fp32 channels_last + BN folded [driver]", lambda: m_f(x_cl, v, c, with_speed=False)

    def autocast():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            return m_f(x_cl, v, c, with_speed=False)
    yield "bf16 autocast (casts weights every call)", autocast
    m_b, x_b = copy.deepcopy(m_f).to(torch.bfloat16), x_cl.to(torch.bfloat16)
    yield "bf16 weights, ch_last, folded [driver bf16]", lambda: m_b(x_b, v, c, with_speed=False)
    try:
        with torch.no_grad():
            w = _Wrap(copy.deepcopy(model)).eval()
            traced = torch.jit.freeze(torch.jit.trace(w, (x, v, c), check_trace=False))
        yield "jit.trace+freeze NCHW (all branches)", lambda: traced(x, v, c)
    except Exception as exc:  # TorchScript is deprecated; report rather than fail
        print(f"  [{name}] jit variant skipped: {type(exc).__name__}: {exc}")
    for precision in ("fp32", "bf16"):
        drv = _driver(name, model, precision)
        obs = Observation(img[0], 5.0, 2)
        yield f"{type(drv).__name__}({precision}).act, uint8 in", lambda d=drv: d.act(obs)
    if use_compile:
        try:
            t = time.perf_counter()
            comp = torch.compile(m_f)
            comp(x_cl, v, c, with_speed=False)
            print(f"  [{name}] torch.compile took {time.perf_counter() - t:.0f} s")
            yield "torch.compile fp32 ch_last folded", lambda: comp(x_cl, v, c, with_speed=False)
        except Exception as exc:
            print(f"  [{name}] torch.compile skipped: {type(exc).__name__}: {exc}")


def _driver(name: str, model: torch.nn.Module, precision: str):
    """A real driver around ``model`` (saved to a temp file and loaded back)."""
    tmp = Path(tempfile.mkdtemp()) / f"{name}.pt"
    save_weights(model, tmp, {})
    cls = CILDriver if name == "cil" else PilotNetDriver
    return cls(tmp, precision=precision)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--compile", action="store_true", help="also try torch.compile (slow)")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    print(f"torch {torch.__version__}, {a.threads} thread(s), batch 1, 3 x 88 x 200, "
          f"{a.calls} calls after 20 warm-up")
    rows = []
    for name in ("cil", "pilotnet"):
        model, src = get_model(name)
        print(f"{name}: {src}")
        with torch.inference_mode():
            for label, fn in variants(name, model, a.compile):
                med, p90, cpu = timed(fn, a.calls)
                rows.append((name, label, med, p90, cpu))
    print(f"\n{'net':9s}{'variant':46s}{'median ms':>10s}{'p90 ms':>9s}{'cpu ms':>9s}")
    for name, label, med, p90, cpu in rows:
        print(f"{name:9s}{label:46s}{med:10.2f}{p90:9.2f}{cpu:9.2f}")
    best = min((r for r in rows if r[0] == "cil"), key=lambda r: r[2])
    print(f"\nCIL best: {best[1]} {best[2]:.2f} ms median "
          f"({'meets' if best[2] <= 5.0 else 'misses'} the 5 ms target)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
