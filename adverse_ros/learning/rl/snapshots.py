"""Policy snapshots scored in-process on a fixed set of cells, and the choice of which ships.

Training adds one every ``every`` environment steps (after an update) and one when it stops
(PPO's snapshot 0 is the cloned policy). Each is exported as the weight file it would ship,
scored on SNAPSHOT_CELLS (training-town cells) by (goal + safe count, mean return), and
logged as one JSON line. The best ships; on a tie the earlier one, so PPO ships only if it
beats cloning on that evaluation.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import torch
from stable_baselines3.common.callbacks import BaseCallback

from ...envs.driving import DrivingEnv, EnvConfig
from .evaluate import SNAPSHOT_CELLS, describe, evaluate, score, score_key
from .policy import export_actor


def best(rows: list[dict]) -> dict:
    """The snapshot with the highest score; the earliest of equals."""
    top = rows[0]
    for r in rows[1:]:
        if score_key(r["score"]) > score_key(top["score"]):
            top = r
    return top


class SnapshotBook:
    """snapshots/<label>.pt and snapshots.jsonl in a run folder; an eval env of its own.
    ``export(model, path, meta)`` writes a model's weight file (PPO's actor by default) in
    the env of ``env_config``."""

    def __init__(self, run_dir: Path, cells=SNAPSHOT_CELLS, env_config: EnvConfig | None = None,
                 export=export_actor, prefix: str = "ppo"):
        self.run_dir = run_dir
        self.folder, self.log = run_dir / "snapshots", run_dir / "snapshots.jsonl"
        self.folder.mkdir(parents=True, exist_ok=True)
        self.cells, self.env = tuple(cells), None
        self.env_config, self.export, self.prefix = env_config or EnvConfig(), export, prefix
        self.last_eval_s = 0.0

    def rows(self) -> list[dict]:
        """The logged snapshots, their weight paths resolved against the run folder."""
        if not self.log.exists():
            return []
        rows = [json.loads(ln) for ln in self.log.read_text().splitlines() if ln.strip()]
        return [{**r, "weights": str(self.run_dir / r["weights"])} for r in rows]

    def trim(self, timesteps: int) -> None:
        """Drop snapshots past a checkpoint's timesteps (they are made again on resume)."""
        keep = [r for r in self.rows() if r["timesteps"] <= timesteps]
        self.log.write_text("".join(json.dumps(self._stored(r)) + "\n" for r in keep))

    def add(self, weights: Path, label: str, timesteps: int) -> dict:
        """Score a weight file and log it."""
        self.env = self.env or DrivingEnv(self.env_config)
        threads, t0 = torch.get_num_threads(), time.monotonic()
        torch.set_num_threads(1)       # batch-1 forwards: 3-10x slower on 2 threads under load
        try:
            cells = evaluate(str(weights), self.cells, self.env)
        finally:
            torch.set_num_threads(threads)
        self.last_eval_s = time.monotonic() - t0
        row = {"label": label, "timesteps": timesteps, "weights": str(weights),
               "score": score(cells), "eval_s": self.last_eval_s, "cells": cells}
        with self.log.open("a") as fh:
            fh.write(json.dumps(self._stored(row)) + "\n")
        print(describe(f"snapshot {label} ({self.last_eval_s:.0f} s)", row["score"]),
              file=sys.stderr)
        return row

    def _stored(self, row: dict) -> dict:
        """The row as logged: a weight file inside the run folder by its relative path, so
        the folder can move (a clone elsewhere continues it)."""
        w = Path(row["weights"]).resolve()
        inside = w.is_relative_to(self.run_dir.resolve())
        return {**row, "weights": str(w.relative_to(self.run_dir.resolve()) if inside else w)}

    def add_policy(self, model, meta: dict) -> dict:
        steps = int(model.num_timesteps)
        path = self.export(model, self.folder / f"{self.prefix}_{steps:07d}.pt",
                           {**meta, f"{self.prefix}_timesteps": steps})
        return self.add(path, f"{self.prefix}_{steps}", steps)

    def prune(self, keep: list[dict]) -> None:
        """Delete the weight files of every snapshot but ``keep``'s: their rows and scores
        stay in the log (a 3-million-step run would hold 30 files of 3.4 MB otherwise)."""
        wanted = {Path(r["weights"]).resolve() for r in keep}
        for path in self.folder.glob(f"{self.prefix}_*.pt"):
            if path.resolve() not in wanted:
                path.unlink()

    def close(self) -> None:
        if self.env is not None:
            self.env.close()


class SnapshotEvery(BaseCallback):
    """Takes a snapshot every ``every`` steps at the start of a rollout (after the update,
    and after the checkpoint callback saved it), unless the deadline is nearer than one
    evaluation; and one more when training stops, if the policy moved since the last."""

    def __init__(self, book: SnapshotBook, every: int, deadline: float, meta: dict):
        super().__init__()
        self.book, self.every, self.deadline, self.meta = book, every, deadline, meta
        done = [r["timesteps"] for r in book.rows()]
        self.last = max(done) if done else 0

    def _snap(self) -> None:
        self.book.add_policy(self.model, self.meta)
        self.last, self.moved = self.model.num_timesteps, False

    def _on_training_start(self) -> None:
        self.started, self.moved = False, False

    def _on_rollout_start(self) -> None:
        if not self.started:                 # the first rollout of this run: no update yet
            self.started = True
            return
        self.moved = True
        due = self.model.num_timesteps - self.last >= self.every
        if due and time.monotonic() + self.book.last_eval_s < self.deadline:
            self._snap()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self.moved:
            self._snap()
