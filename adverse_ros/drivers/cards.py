"""Model cards: what each shipped weights file is, read from the training record it carries.

``card(name)`` answers for a built-in driver with weights (registry.py): its architecture,
file and size, how it was trained (algorithm, data, towns, weathers, epochs, time) and how it
ended (best validation loss, why it stopped). The fields come from the file's own ``meta``,
never from prose, so a retrained file describes itself. ``run_graph.py list --json`` prints
them.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import WeightsError
from .learned import WEIGHTS_DIR
from .registry import WEIGHTS
_TRAINING_KEYS = ("n_episodes", "n_train", "n_val", "frames", "val_frames", "frames_per_command",
                  "towns", "weathers", "epochs_run", "best_epoch", "stopped", "seconds",
                  "samples_per_s", "batch_size", "lr0", "loss", "seed",
                  "env_steps", "budget_steps", "reward", "observation", "actions")


def card(name: str, weights_dir: Path = WEIGHTS_DIR) -> dict:
    """The model card of built-in driver ``name``; WeightsError if its file is missing."""
    import torch

    arch, file = WEIGHTS[name]
    path = weights_dir / file
    if not path.is_file():
        raise WeightsError(f"weights file not found: {path}")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    meta = blob.get("meta", {})
    val = meta.get("val_loss") or []
    out = {"driver": name, "arch": blob.get("arch", arch), "weights": f"weights/{file}",
           "bytes": path.stat().st_size,
           "algorithm": _algorithm(meta),
           "training": {k: meta[k] for k in _TRAINING_KEYS if k in meta},
           "best_val_loss": meta.get("best_score", min(val) if val else None)}
    if "selection" in meta:                   # which snapshot ships, and its score
        sel = meta["selection"]
        out["selection"] = {"rule": sel["rule"], "label": sel["label"],
                            **{k: sel["score"][k] for k in ("clean", "cells", "mean_return")}}
    if "defence" in meta:
        out["fine_tuning"] = "on frames with random patterns painted into the road (defend)"
    return out


def _algorithm(meta: dict) -> str:
    """How the weights were learned, from the record (the RL driver's says its stage)."""
    if "stage" in meta:                       # the RL pipelines (learning/rl, learning/rl/a2c)
        return meta["stage"]
    loss = meta.get("loss", "")
    return f"behaviour cloning of the expert ({loss.upper() or 'supervised'} loss)"


def cards() -> list[dict]:
    """Every built-in driver's card whose weights are present."""
    out = []
    for name in WEIGHTS:
        try:
            out.append(card(name))
        except WeightsError:
            continue
    return out
