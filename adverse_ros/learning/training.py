"""Imitation training of CIL / PilotNet from demonstration shards, on CPU.

Loss (per sample): 0.5|steer| + 0.45|throttle| + 0.05|brake| errors of the selected branch
(L1 by default, "mse" optional), plus 0.1 x speed-head L1 on speed / 25 for CIL. Adam,
lr halved when validation loss stops improving, best-validation weights kept.

CLI: python -m adverse_ros.learning.training --model cil --shards DIR --out weights/cil.pt
"""
from __future__ import annotations

import argparse
import copy
import json
import random
import signal
import sys
import time
from functools import partial
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from torch.utils.data import DataLoader, WeightedRandomSampler

from adverse_ros.contract import COMMAND_NAMES
from adverse_ros.drivers.models import MODELS, SPEED_SCALE, build_model, load_weights, save_weights
from adverse_ros.errors import AdverseError, ConfigError
from adverse_ros.learning.dataset import DemoDataset, collate, shard_paths_in, split_by_episode

CONTROL_WEIGHTS = (0.5, 0.45, 0.05)  # steer, throttle, brake (CIL)
SPEED_WEIGHT = 0.1


def bf16_fast() -> bool:
    """True where bf16 autocast is a measured win on CPU (AMX / AVX512-BF16 hardware)."""
    try:
        return bool(torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported())
    except AttributeError:
        return False


def batch_loss(model, batch: dict, kind: str = "l1", bf16: bool = False):
    """Returns (total loss scalar, per-control mean abs error tensor (3,))."""
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        ctrl, spd = model(batch["image"], batch["speed"], batch["command"])
    err = ctrl.float() - batch["target"]
    per = err.abs() if kind == "l1" else err.square()
    w = torch.tensor(CONTROL_WEIGHTS)
    loss = (per * w).sum(1).mean()
    if spd is not None:
        loss = loss + SPEED_WEIGHT * (spd.float().squeeze(1) - batch["speed"] / SPEED_SCALE
                                      ).abs().mean()
    return loss, err.detach().abs().mean(0)


@torch.inference_mode()
def evaluate(model, loader, kind: str, bf16: bool) -> tuple[float, list[float]]:
    """Mean loss and per-control MAE over a loader (eval mode, no augmentation)."""
    model.eval()
    tot, mae, n = 0.0, torch.zeros(3), 0
    for batch in loader:
        loss, m = batch_loss(model, batch, kind, bf16)
        b = len(batch["target"])
        tot, mae, n = tot + float(loss) * b, mae + m * b, n + b
    return tot / max(n, 1), (mae / max(n, 1)).tolist()


def plot_losses(history: dict, path: Path, title: str, earlier: Sequence[dict] = ()) -> Path:
    """Train and validation loss per epoch; ``earlier``: the runs this one continued (their
    epochs first, a dotted line where each later run began)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    runs = [*earlier, history]
    train_l = [v for r in runs for v in r.get("train_loss", [])]
    val_l = [v for r in runs for v in r.get("val_loss", [])]
    ep = np.arange(1, len(train_l) + 1)
    ax.plot(ep, train_l, "o-", label="train")
    if any(v is not None for v in val_l):
        ax.plot(ep, [np.nan if v is None else v for v in val_l], "s-",
                label="validation (held-out episodes)")
    for start in np.cumsum([len(r.get("train_loss", [])) for r in earlier]):
        ax.axvline(start + 0.5, color="0.5", ls=":", lw=1)
    ax.set(xlabel="epoch", ylabel="loss", title=title + (", continued" if earlier else ""))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def command_weights(commands: np.ndarray) -> torch.Tensor:
    """Each frame's sampling weight. Turn commands are a small part of each episode: a frame
    is drawn with probability proportional to 1/sqrt(frames of its command), a middle way
    between the natural mix (branches for turns barely trained) and full balance (turn
    frames repeated 7 times)."""
    _, inverse, counts = np.unique(commands, return_inverse=True, return_counts=True)
    return torch.as_tensor(1.0 / np.sqrt(counts[inverse]), dtype=torch.double)


def _loaders(data: DemoDataset, tr_idx, va_idx, batch_size: int, augment: bool,
             channels_last: bool, seed: int):
    """(training loader, validation loader or None)."""
    fmt = partial(collate, channels_last=channels_last)
    g = torch.Generator().manual_seed(seed)
    sampler = WeightedRandomSampler(command_weights(data.command[tr_idx]),
                                    num_samples=len(tr_idx), replacement=True, generator=g)
    tr_loader = DataLoader(data.view(tr_idx, augment=augment), batch_size=batch_size,
                           sampler=sampler, collate_fn=fmt,
                           drop_last=len(tr_idx) >= 2 * batch_size)
    va_loader = DataLoader(data.view(va_idx, augment=False), batch_size=2 * batch_size,
                           collate_fn=fmt) if len(va_idx) else None
    return tr_loader, va_loader


def _starting_model(model_name: str, model_kwargs: dict, init, channels_last: bool):
    """(the network, fresh or from ``init``'s weights; the records of the runs before it)."""
    model = build_model(model_name, **model_kwargs)
    earlier = []
    if init is not None:
        start, start_meta = load_weights(model_name, init, **model_kwargs)
        model.load_state_dict(start.state_dict())
        earlier = [*start_meta.get("earlier_runs", []),
                   {k: start_meta.get(k) for k in ("epochs_run", "seconds", "best_score", "stopped",
                                                   "train_loss", "val_loss")}]
    if channels_last:
        model = model.to(memory_format=torch.channels_last)
    return model, earlier


class _Budget:
    """When training stops: after ``max_steps`` optimiser steps, or before the wall clock
    passes ``deadline`` (leaving time to validate). Counts steps, samples and training time."""

    def __init__(self, deadline: float, max_steps: int | None, n_val: int):
        self.deadline, self.max_steps, self.n_val = deadline, max_steps, n_val
        self.steps, self.n_seen, self.train_s = 0, 0, 0.0
        self.val_s: float | None = None            # measured validation time, once known

    @property
    def rate(self) -> float:
        return self.n_seen / max(self.train_s, 1e-9)

    def room_for_an_epoch(self, last_epoch_s: float) -> bool:
        """A sliver of an epoch is not worth starting: a quarter of the last one must fit."""
        if self.val_s is None:
            return True
        left = self.deadline - time.monotonic() - self.val_s - 5.0
        return left >= 0.25 * (last_epoch_s - self.val_s)

    def stop_now(self) -> str | None:
        if self.max_steps is not None and self.steps >= self.max_steps:
            return "max_steps"
        # until measured, guess validation time: forward-only is ~3x cheaper
        val_s = self.val_s if self.val_s is not None else self.n_val / (3.0 * self.rate)
        return "max_minutes" if time.monotonic() + val_s + 5.0 > self.deadline else None


def _train_epoch(model, loader, opt, loss: str, bf16: bool, budget: _Budget,
                 bar) -> tuple[float, int, str | None]:
    """One pass (or until the budget says stop): (summed batch loss, batches, why stopped)."""
    run_loss, nb, stop = 0.0, 0, None
    try:
        tb = time.monotonic()  # throughput includes batch assembly + augmentation
        for batch in loader:
            loss_t, _ = batch_loss(model, batch, loss, bf16)
            opt.zero_grad(set_to_none=True)
            loss_t.backward()
            opt.step()
            budget.steps, nb = budget.steps + 1, nb + 1
            run_loss += float(loss_t.detach())
            budget.n_seen += len(batch["target"])
            budget.train_s, tb = budget.train_s + time.monotonic() - tb, time.monotonic()
            if bar:
                bar.update(1)
                bar.set_postfix(loss=f"{run_loss / nb:.4f}", sps=f"{budget.rate:.0f}")
            stop = budget.stop_now()
            if stop:
                break
    except KeyboardInterrupt:
        stop = "interrupted"
    finally:
        if bar:
            bar.close()
    return run_loss, nb, stop


def _record(model_name: str, data: DemoDataset, tr_idx, va_idx, earlier: list, **settings) -> dict:
    """What the weights' card and the JSON log say about the run's data and settings."""
    cmds = data.command[tr_idx]
    return {"model": model_name, **settings,
            "n_train": int(len(tr_idx)), "n_val": int(len(va_idx)),
            "n_episodes": int(len(np.unique(data.episode))),
            "n_val_episodes": int(len(np.unique(data.episode[va_idx]))),
            "frames_per_command": {COMMAND_NAMES.get(int(c), str(int(c))): int((cmds == c).sum())
                                   for c in np.unique(cmds)},
            "data_bytes": data.nbytes, "shards": [p.name for p in data.paths],
            "towns": sorted(set(data.town.tolist())),
            "weathers": sorted(set(data.weather.tolist())), "earlier_runs": earlier}


def train(model_name: str, shard_paths: Sequence[str | Path], out_weights: str | Path,
          epochs: int = 10, batch_size: int = 64, lr: float = 2e-4, seed: int = 0,
          max_minutes: float | None = None, out_dir: str | Path = "runs/train",
          val_fraction: float = 0.1, num_threads: int = 2, bf16: bool | None = None,
          channels_last: bool = True, loss: str = "l1", augment: bool = True,
          max_steps: int | None = None, progress: bool = True, model_kwargs: dict | None = None,
          init: str | Path | None = None) -> dict:
    """Train ``model_name`` on the shards; writes best-val weights, a loss PNG and a JSON log.

    Stops after ``epochs``, or ``max_steps`` optimiser steps, or when ``max_minutes`` of wall
    clock would be exceeded (mid-epoch if needed, leaving time for validation; it still
    validates and saves; no epoch is started if under a quarter of one would fit).
    ``bf16=None`` uses bf16 autocast where the CPU has AMX/AVX512-BF16. ``init``: weights of
    the same network to continue from (a run stopped at its time limit, trained on more); the
    record keeps the earlier runs' epochs and time under ``earlier_runs``.
    Returns the result dict that is also written to ``out_dir/<model>_train.json``.
    """
    if model_name not in MODELS:
        raise ConfigError(f"--model must be one of {sorted(MODELS)}, got {model_name!r}")
    if epochs < 1 or batch_size < 1 or lr <= 0 or loss not in ("l1", "mse"):
        raise ConfigError("need epochs >= 1, batch_size >= 1, lr > 0, loss in {l1, mse}")
    t0 = time.monotonic()
    torch.set_num_threads(num_threads)
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    bf16 = bf16_fast() if bf16 is None else bf16
    out_dir, model_kwargs = Path(out_dir), model_kwargs or {}

    data = DemoDataset(shard_paths_in(shard_paths), seed=seed)
    tr_idx, va_idx = split_by_episode(data.episode, val_fraction, seed)
    tr_loader, va_loader = _loaders(data, tr_idx, va_idx, batch_size, augment, channels_last, seed)
    model, earlier = _starting_model(model_name, model_kwargs, init, channels_last)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.5, patience=1)
    meta = _record(model_name, data, tr_idx, va_idx, earlier, model_kwargs=model_kwargs,
                   seed=seed, batch_size=batch_size, lr0=lr, loss=loss, augment=augment,
                   bf16=bf16, channels_last=channels_last, num_threads=num_threads)
    hist = {"train_loss": [], "val_loss": [], "val_mae": [], "lr": [], "epoch_s": [],
            "batches": []}  # batches < len(loader) marks a partial (capped) last epoch
    best, best_state, best_epoch, stop = float("inf"), None, 0, "epochs"
    budget = _Budget(t0 + 60.0 * max_minutes if max_minutes else float("inf"), max_steps,
                     len(va_idx))

    for epoch in range(1, epochs + 1):
        if hist["epoch_s"] and not budget.room_for_an_epoch(hist["epoch_s"][-1]):
            stop = "max_minutes"
            break
        data.set_epoch(epoch)
        model.train()
        te = time.monotonic()
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=len(tr_loader), desc=f"{model_name} epoch {epoch}/{epochs}",
                       unit="batch", file=sys.stderr, dynamic_ncols=True)
        run_loss, nb, why = _train_epoch(model, tr_loader, opt, loss, bf16, budget, bar)
        stop = why or stop
        if nb == 0:
            break
        tv = time.monotonic()
        if va_loader is not None:
            val, mae = evaluate(model, va_loader, loss, bf16)
            budget.val_s = time.monotonic() - tv
        else:
            val, mae = None, None
        score = run_loss / nb if val is None else val
        hist["train_loss"].append(run_loss / nb)
        hist["val_loss"].append(val)
        hist["val_mae"].append(mae)
        hist["lr"].append(opt.param_groups[0]["lr"])
        hist["epoch_s"].append(time.monotonic() - te)
        hist["batches"].append(nb)
        if score < best:
            best, best_epoch = score, epoch
            best_state = copy.deepcopy(model.state_dict())
            save_weights(model, out_weights, {**meta, **hist, "best_epoch": epoch})
        sched.step(score)
        msg = f"epoch {epoch}: train {run_loss / nb:.4f}" + (
            "" if val is None else f" val {val:.4f} (steer/thr/brk MAE "
            + "/".join(f"{m:.3f}" for m in mae) + ")")
        print(msg, file=sys.stderr)
        if stop != "epochs":
            break

    seconds = time.monotonic() - t0
    result = {**meta, **hist, "weights": str(out_weights), "epochs_run": len(hist["lr"]),
              "steps": budget.steps, "best_epoch": best_epoch, "best_score": best,
              "stopped": stop, "seconds": seconds, "samples_per_s": budget.rate}
    if best_state is not None:
        model.load_state_dict(best_state)
        save_weights(model, out_weights, result)
    result["loss_png"] = str(plot_losses(hist, out_dir / f"{model_name}_loss.png",
                                         f"{model_name}: {len(data)} frames", earlier))
    (out_dir / f"{model_name}_train.json").write_text(json.dumps(result, indent=1))
    return result


def _sigterm_as_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adverse_ros.learning.training",
                                 description="Train a driving network on demonstration shards.")
    ap.add_argument("--model", required=True, choices=sorted(MODELS))
    ap.add_argument("--shards", required=True, nargs="+", help="shard dirs and/or .npz files")
    ap.add_argument("--out", required=True, help="weights file to write, e.g. weights/cil.pt")
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--max-minutes", type=float, default=None)
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--lr", type=float, default=2e-4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--val-fraction", type=float, default=0.1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out-dir", default="runs/train", help="loss PNG and JSON log")
    ap.add_argument("--precision", choices=("auto", "fp32", "bf16"), default="auto")
    ap.add_argument("--no-augment", action="store_true")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--init", default=None, help="weights to continue from (the same network)")
    a = ap.parse_args(argv)
    try:  # SIGTERM (e.g. a job runner's timeout) stops like Ctrl-C: validate, save, exit
        prev = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    except ValueError:  # not the main thread
        prev = None
    try:
        r = train(a.model, a.shards, a.out, epochs=a.epochs, batch_size=a.batch_size, lr=a.lr,
                  seed=a.seed, max_minutes=a.max_minutes, out_dir=a.out_dir,
                  val_fraction=a.val_fraction, num_threads=a.threads,
                  bf16={"auto": None, "fp32": False, "bf16": True}[a.precision],
                  augment=not a.no_augment, progress=not a.quiet, init=a.init)
    except AdverseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        if prev is not None:
            signal.signal(signal.SIGTERM, prev)
    print(f"{a.model}: {r['epochs_run']} epochs ({r['stopped']}), best epoch {r['best_epoch']} "
          f"score {r['best_score']:.4f}, {r['samples_per_s']:.0f} samples/s, "
          f"{r['seconds'] / 60:.1f} min -> {r['weights']}, {r['loss_png']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
