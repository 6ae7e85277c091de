"""`make train-rl`: demonstrations -> behaviour cloning -> PPO with scored snapshots ->
weights/rl.pt (the best snapshot; the cloned policy is snapshot 0) and curves.

Every stage resumes: demonstration shards already on disk are kept, a finished cloning
checkpoint is reused, PPO continues from its last checkpoint, snapshots already scored are
kept, and the wall-clock budget (--minutes, 60 by default) counts the time of every earlier
run of the same --run folder.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

import torch

from ...drivers.models import save_weights
from ...drivers.rl import load_actor
from ...errors import AdverseError
from .. import demonstrations
from ..training import plot_losses
from .cloning import CloningData, clone
from .curves import plot_rewards
from .policy import PPOConfig, export_actor, make_ppo, set_exploration
from .ppo import close_vec_env, make_vec_env, resume, train_ppo
from .lock import RunLock
from .snapshots import SnapshotBook, SnapshotEvery, best

EXPORT_MARGIN_S = 45.0     # kept free at the end for the export and the plots


class Budget:
    """Wall-clock seconds left of a budget shared by every run in one folder."""

    def __init__(self, path: Path, minutes: float):
        self.path, self.t0 = path, time.monotonic()
        self.before = json.loads(path.read_text())["elapsed_s"] if path.exists() else 0.0
        self.total = minutes * 60.0

    def elapsed(self) -> float:
        return self.before + time.monotonic() - self.t0

    def deadline(self, reserve_s: float = 0.0) -> float:
        return self.t0 + self.total - self.before - reserve_s

    def save(self) -> None:
        self.path.write_text(json.dumps({"elapsed_s": self.elapsed()}))


def run(a: argparse.Namespace) -> dict:
    run_dir, out = Path(a.run), Path(a.out)
    run_dir.mkdir(parents=True, exist_ok=True)
    with RunLock(run_dir):
        return _run(a, run_dir, out)


def _run(a: argparse.Namespace, run_dir: Path, out: Path) -> dict:
    budget = Budget(run_dir / "budget.json", a.minutes)
    torch.set_num_threads(a.threads)
    cfg = PPOConfig()
    demonstrations.collect(a.data, a.variants, workers=2)
    budget.save()
    bc_ckpt, ppo_ckpt, log = run_dir / "bc.zip", run_dir / "ppo.zip", run_dir / "episodes.jsonl"
    book = SnapshotBook(run_dir)
    env = make_vec_env(a.envs, a.seed)
    try:  # an interrupt keeps the checkpoints, the snapshots and the time spent
        if ppo_ckpt.exists():
            model = resume(ppo_ckpt, env, cfg)
        elif bc_ckpt.exists():
            model = resume(bc_ckpt, env, cfg)
        else:
            model = make_ppo(env, cfg, a.seed)
            deadline = min(budget.deadline(EXPORT_MARGIN_S), time.monotonic() + a.bc_minutes * 60)
            hist = clone(model.policy, CloningData([a.data]), a.bc_epochs, seed=a.seed,
                         deadline=deadline)
            set_exploration(model, cfg)
            model.save(bc_ckpt)
            export_actor(model, run_dir / "bc_actor.pt", {"stage": "behaviour cloning", **hist})
            (run_dir / "bc.json").write_text(json.dumps(hist, indent=1))
            budget.save()
        bc = json.loads((run_dir / "bc.json").read_text())
        book.trim(model.num_timesteps)
        if not book.rows():                          # snapshot 0: the cloned policy
            book.add(run_dir / "bc_actor.pt", "bc", 0)
            budget.save()
        # room at the end for one more evaluation (the last snapshot), the export and plots
        eval_s = book.rows()[-1]["eval_s"]
        deadline = budget.deadline(EXPORT_MARGIN_S + 1.5 * eval_s)
        meta = {"stage": "behaviour cloning + PPO", "frames": bc["frames"],
                "frames_per_command": bc["frames_per_command"], "bc_best_epoch": bc.get("best_epoch"),
                "bc_val_loss": min(bc["val_loss"]), "ppo_config": cfg.__dict__}
        model = train_ppo(model, ppo_ckpt, log, deadline, a.value_warmup_steps,
                          (SnapshotEvery(book, a.snapshot_every, deadline, meta),))
    finally:
        budget.save()
        close_vec_env(env)
        book.close()
    snapshots = book.rows()
    chosen = {"best": best(snapshots), "bc": snapshots[0], "last": snapshots[-1]}[a.ship]
    actor, shipped_meta = load_actor(chosen["weights"])
    selection = {"rule": a.ship, "label": chosen["label"], "score": chosen["score"],
                 "bc_score": snapshots[0]["score"], "snapshots": len(snapshots)}
    save_weights(actor, out, {**shipped_meta, "selection": selection})
    episodes = [json.loads(ln) for ln in log.read_text().splitlines() if ln.strip()] if log.exists() else []
    docs = Path(a.docs)
    plot_losses({"train_loss": bc["train_loss"], "val_loss": bc["val_loss"]},
                docs / "rl_bc_loss.png", f"RL driver, behaviour cloning: {bc['frames']} frames")
    if episodes:
        plot_rewards(episodes, docs / "rl_reward.png", snapshots)
    budget.save()
    result = {**meta, "ppo_timesteps": int(model.num_timesteps), "ppo_episodes": len(episodes),
              "minutes": budget.elapsed() / 60.0, "shipped": selection,
              "snapshots": [{k: r[k] for k in ("label", "timesteps", "score")} for r in snapshots]}
    (run_dir / "result.json").write_text(json.dumps(result, indent=1))
    return result


def _sigterm_as_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adverse_ros.learning.rl",
                                 description="Train the RL driver (behaviour cloning, then PPO).")
    ap.add_argument("--data", default="data/rl_demos", help="demonstration shards (made if missing)")
    ap.add_argument("--variants", type=int, default=2, help="demonstration episodes per route and weather")
    ap.add_argument("--run", default="runs/rl", help="checkpoints, episode log, budget")
    ap.add_argument("--out", default="weights/rl.pt",
                    help="where the shipped snapshot goes (the rl driver drives it only if it "
                         "learned from reward: a PPO snapshot)")
    ap.add_argument("--ship", choices=("best", "bc", "last"), default="best",
                    help="snapshot written to --out: the best by the snapshot evaluation (the "
                         "cloned policy on a tie), the cloned one, or PPO's last")
    ap.add_argument("--snapshot-every", type=int, default=4096,
                    help="PPO environment steps between scored snapshots")
    ap.add_argument("--docs", default="docs/training", help="where the curves go")
    ap.add_argument("--minutes", type=float, default=60.0, help="wall-clock budget of all runs")
    ap.add_argument("--bc-minutes", type=float, default=20.0)
    ap.add_argument("--bc-epochs", type=int, default=15)
    ap.add_argument("--value-warmup-steps", type=int, default=4096,
                    help="PPO steps with the actor frozen while the critic learns")
    ap.add_argument("--envs", type=int, default=2, help="env processes")
    ap.add_argument("--threads", type=int, default=2, help="torch threads of the learner")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    for name, lo in (("minutes", 1.0), ("bc_minutes", 0.5), ("bc_epochs", 1), ("envs", 1),
                     ("threads", 1), ("variants", 1), ("value_warmup_steps", 0),
                     ("snapshot_every", 512)):
        if getattr(a, name) < lo:
            ap.error(f"--{name.replace('_', '-')}={getattr(a, name)} must be >= {lo}")
    signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        meta = run(a)
    except AdverseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted; the checkpoints in {a.run} are kept: run again to resume",
              file=sys.stderr)
        return 130
    s = meta["shipped"]
    print(f"rl: {meta['ppo_timesteps']} PPO steps, {meta['ppo_episodes']} episodes, "
          f"{meta['minutes']:.1f} min; shipped {s['label']} ({a.ship}: {s['score']['clean']}/"
          f"{s['score']['cells']} goal + safe, mean return {s['score']['mean_return']:.2f}; "
          f"cloned policy {s['bc_score']['clean']}/{s['bc_score']['cells']}, "
          f"{s['bc_score']['mean_return']:.2f}) -> {a.out}")
    return 0
