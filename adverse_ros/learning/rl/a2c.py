"""CARLA's RL baseline learned from reward alone: A2C, the synchronous form of the paper's A3C
(stable-baselines3), on the env's gray84 observation (the network reads the two newest 84 x 84
grey frames, speed and route command: the driver contract's, so it drives through the graph),
the baseline's 9 discrete actions and its reward (``adverse_ros.envs.carla_reward``), from
scratch, on every route of the training towns (--towns: CARLA's Town01 and town_a, one per
actor by turns) in the three weathers, each episode starting somewhere along the first half
of its route (--start-spread).

    python -m adverse_ros.learning.rl.a2c --steps 3000000 --minutes 60     (make train-rl-reward)

One step budget across runs: the checkpoint holds the env steps done, and a run in the same
--run folder continues it until --steps, this run's --minutes, or Ctrl-C (the checkpoint is
saved every --checkpoint-every steps and on the way out). Every --snapshot-every steps, and
when a run stops, the policy is exported and scored deterministically on twelve
training-town cells (evaluate.snapshot_cells); the best snapshot (--ship best) or the newest becomes
the driver's weights file, run/rl_a2c.pt (copy it to weights/rl.pt and ``--driver rl``
drives it). On every exit the episode log and result.json are rewritten, and with --docs the
learning curve (return and outcome shares against env steps, the snapshots' scores beneath).

The paper's agent (Dosovitskiy et al. 2017): A3C, 10 actors, 10 million steps, learning rate
7e-4. Here: ``--envs`` actors (one process each), the same learning rate annealed linearly to
zero as A3C's, SB3's A2C defaults otherwise (RMSprop, 5-step rollouts, gamma 0.99), entropy
0.01 as A3C's, and advantages normalised per update.

``--reward carla_level`` trains the ablation that charges the sidewalk and the opposite lane
per step instead of per change (envs/carla_reward.py); it is not the paper's victim.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import torch
from gymnasium import spaces
from stable_baselines3 import A2C
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from tqdm import tqdm

from ...drivers.a2c import A2CAgent, GrayEncoder, load_agent
from ...drivers.models import save_weights
from ...envs.carla_reward import REWARD_VERSIONS
from ...errors import AdverseError, ConfigError
from ...envs.driving import CARLA_LANES, EnvConfig, route_names
from ...world.scene import view_texture_mb
from ...world.simulator import WorldConfig
from ...world.towns import load_town
from .curves import plot_rewards
from .evaluate import snapshot_cells
from .evaluate import a2c_env_config as env_config
from .lock import RunLock
from .policy import renamed
from .ppo import Checkpoint, close_vec_env, log_episodes, make_vec_env, save_atomic, trim_log
from .snapshots import SnapshotBook, SnapshotEvery, best

TOWNS = ("carla_town01", "town_a")      # the paper's town first: snapshots are scored there
START_SPREAD = 0.5
# A3C bootstraps no value past an episode's end, the frame limit's included. Bootstrapping
# there (SB3's rule for truncation) leaves the crawl only discounting to pay: a run with it
# reached 21 % of episodes at the frame limit by 412,000 steps, one without it at most 9 %
# to 500,000 (docs/model-card.md).
TIME_LIMIT = "terminate"
AGENT_PREFIXES = {"features_extractor.encoder.": "encoder.", "action_net.": "action_net."}


@dataclass(frozen=True)
class A2CConfig:
    learning_rate: float = 7e-4         # the paper's
    n_steps: int = 5                    # per env per update (A3C's t_max)
    gamma: float = 0.99
    ent_coef: float = 0.01              # A3C's entropy bonus
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    # Against the swing into the crawl (docs/model-card.md): A3C as published anneals its
    # learning rate linearly to zero over the step budget; advantages are normalised per
    # update so one rollout's scale does not set the step size.
    anneal_lr: bool = True
    normalize_advantage: bool = True

    def __post_init__(self):
        checks = {"learning_rate": (1e-6, 1e-2), "n_steps": (1, 1024), "gamma": (0.5, 1.0),
                  "ent_coef": (0.0, 1.0), "vf_coef": (0.0, 10.0), "max_grad_norm": (0.01, 100.0)}
        for name, (lo, hi) in checks.items():
            if not lo <= getattr(self, name) <= hi:
                raise ConfigError(f"a2c {name}={getattr(self, name)} is out of range [{lo}, {hi}]")

    def sb3(self) -> dict:
        """SB3 A2C's keyword arguments. SB3 counts progress over the whole step budget on
        resumed runs too, so the annealed rate is the same function of env steps."""
        kw = {k: v for k, v in self.__dict__.items() if k != "anneal_lr"}
        if self.anneal_lr:
            kw["learning_rate"] = LinearToZero(self.learning_rate)
        return kw


@dataclass(frozen=True)
class LinearToZero:
    """SB3 schedule: start * the fraction of the step budget left."""
    start: float

    def __call__(self, progress_remaining: float) -> float:
        return self.start * progress_remaining


class GrayFeatures(BaseFeaturesExtractor):
    """SB3's view of the driver's encoder (drivers/a2c.py): the frames (scaled to [0, 1] by
    SB3), speed and one-hot command; the env's distance_to_goal is not read (no driver gets
    it through the contract)."""

    def __init__(self, observation_space: spaces.Dict, features_dim: int = 512):
        super().__init__(observation_space, features_dim)
        self.encoder = GrayEncoder(features_dim)

    def forward(self, obs: dict) -> torch.Tensor:
        return self.encoder(obs["image"], obs["speed"], obs["command"])


def export_agent(model: A2C, path: Path, meta: dict) -> Path:
    """The acting half of the policy as an a2c weights file (float16, weights_only), with
    the env steps it learned from."""
    agent = A2CAgent(model.policy.features_extractor.encoder.features_dim)
    agent.load_state_dict(renamed(model.policy.state_dict(), AGENT_PREFIXES))
    return save_weights(agent, path, {**meta, "env_steps": int(model.num_timesteps),
                                      "features_dim": agent.encoder.features_dim})


def make_a2c(env, cfg: A2CConfig, seed: int = 0) -> A2C:
    return A2C("MultiInputPolicy", env, **cfg.sb3(), seed=seed, device="cpu", verbose=0,
               policy_kwargs=dict(features_extractor_class=GrayFeatures, net_arch=[]))


def actor_config(town: str, start_spread: float, reward_kind: str = "carla") -> EnvConfig:
    """An actor's env: its texture cap a quarter above what the town's routes show, so it
    never rebuilds its pybullet client. Town01's fifteen routes show 224 tiles (504 MB):
    under WorldConfig's 300 MB an actor rebuilt every ~5 episodes, 1-2 s that stalled all
    the actors (bench/rl_train_speed.py: 99 steps/s with ten against 155 with the cap)."""
    t = load_town(town)
    need = view_texture_mb(t, [t.route(r).route.xy for r in route_names(town)])
    world = WorldConfig(max_texture_mb=max(WorldConfig.max_texture_mb, 1.25 * need))
    return replace(env_config(town), start_spread=start_spread, world=world,
                   time_limit=TIME_LIMIT, reward_kind=reward_kind)


class StepBudget(BaseCallback):
    """A progress bar over the whole step budget (resumed runs start part-way), the episode
    log, and a stop at the budget or the wall-clock deadline."""

    def __init__(self, log: Path, budget: int, deadline: float):
        super().__init__()
        self.log, self.budget, self.deadline = log, budget, deadline
        self.recent: list[dict] = []

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.budget, initial=self.num_timesteps, desc="a2c", unit="step",
                        file=sys.stderr, dynamic_ncols=True)

    def _on_step(self) -> bool:
        ended = log_episodes(self.log, self.locals, self.num_timesteps)
        if ended:
            self.recent = (self.recent + ended)[-30:]
            goal = sum(r["termination"] == "goal" for r in self.recent) / len(self.recent)
            ret = sum(r["return"] for r in self.recent) / len(self.recent)
            self.bar.set_postfix_str(f"return(30) {ret:.1f} goal(30) {goal:.2f}", refresh=False)
        self.bar.update(min(self.num_timesteps, self.budget) - self.bar.n)   # redraws at tqdm's pace
        return self.num_timesteps < self.budget and time.monotonic() < self.deadline

    def _on_training_end(self) -> None:
        self.bar.close()


@dataclass(frozen=True)
class Snapshots:
    every: int = 100_000                # env steps between scored snapshots
    cells: tuple = ()                   # cells they are scored on; () = snapshot_cells(towns)
    ship: str = "best"                  # best | last: which becomes run/rl_a2c.pt


def train(run_dir: Path, steps: int, minutes: float, n_envs: int = 10, seed: int = 0,
          towns: tuple[str, ...] = TOWNS, checkpoint_every: int = 5000,
          cfg: A2CConfig = A2CConfig(), docs: Path | None = None,
          snapshots: Snapshots = Snapshots(), start_spread: float = START_SPREAD,
          reward_kind: str = "carla") -> dict:
    """Train (or continue) the agent in ``run_dir`` up to ``steps`` env steps in all; the
    result (steps done, episodes, minutes, snapshots, what ships) also lands in
    run_dir/result.json. reward_kind "carla_level" is the lane-level ablation (carla_reward);
    a run continues only with the reward it began with."""
    if reward_kind not in CARLA_LANES:
        raise ConfigError(f"reward {reward_kind!r}; valid: {', '.join(CARLA_LANES)}")
    # One learner thread: its batches are n_envs frames, and more threads beside the env
    # processes made it 5x slower on a loaded 2-core machine (bench/rl_train_speed.py).
    torch.set_num_threads(1)
    run_dir.mkdir(parents=True, exist_ok=True)
    with RunLock(run_dir):
        return _train(run_dir, steps, minutes, n_envs, seed, tuple(towns), checkpoint_every, cfg,
                      docs, snapshots, start_spread, reward_kind)


def _run_reward(run_dir: Path) -> str | None:
    """The reward version a run folder's earlier runs learned from (None: a new folder)."""
    result = run_dir / "result.json"
    return json.loads(result.read_text()).get("reward") if result.exists() else None


def _train(run_dir, steps, minutes, n_envs, seed, towns, checkpoint_every, cfg, docs,
           snaps: Snapshots, start_spread: float, reward_kind: str) -> dict:
    ckpt, log = run_dir / "a2c.zip", run_dir / "episodes.jsonl"
    t0, interrupted = time.monotonic(), False
    version = REWARD_VERSIONS[CARLA_LANES[reward_kind]]
    before = _run_reward(run_dir) if ckpt.exists() else None
    if before not in (None, version):
        raise ConfigError(f"{run_dir} learned from reward {before}, not {version}: continue it "
                          f"with the reward it began with, or use a new --run folder")
    meta = {"stage": "A2C from reward, from scratch", "reward": version,
            "observation": "gray84", "actions": "carla9", "towns": list(towns),
            "start_spread": start_spread, "time_limit": TIME_LIMIT, "config": cfg.__dict__}
    book = SnapshotBook(run_dir, snaps.cells or snapshot_cells(towns), env_config(towns[0]),
                        export_agent, "a2c")
    env = make_vec_env(n_envs, seed, [actor_config(t, start_spread, reward_kind) for t in towns])
    try:
        if ckpt.exists():
            model = A2C.load(ckpt, env=env, device="cpu", **cfg.sb3())
        else:
            model = make_a2c(env, cfg, seed)
        trim_log(log, model.num_timesteps)
        book.trim(model.num_timesteps)
        left = steps - model.num_timesteps
        if left > 0:
            deadline = t0 + 60.0 * minutes
            callbacks = CallbackList([StepBudget(log, steps, deadline),
                                      Checkpoint(ckpt, checkpoint_every),   # before a snapshot
                                      SnapshotEvery(book, snaps.every, deadline, meta)])
            try:
                model.learn(total_timesteps=left, callback=callbacks, reset_num_timesteps=False)
            except KeyboardInterrupt:
                interrupted = True
            save_atomic(model, ckpt)
    finally:
        close_vec_env(env)
        book.close()
    episodes = [json.loads(ln) for ln in log.read_text().splitlines() if ln.strip()] \
        if log.exists() else []
    result = {**meta, "env_steps": int(model.num_timesteps), "budget_steps": steps,
              "episodes": len(episodes), "envs": n_envs,
              "this_run_minutes": (time.monotonic() - t0) / 60.0}
    rows = book.rows()
    if rows:
        chosen = best(rows) if snaps.ship == "best" else rows[-1]
        result["shipped"] = {"rule": snaps.ship, "label": chosen["label"],
                             "timesteps": chosen["timesteps"], "score": chosen["score"]}
        result["snapshots"] = [{k: r[k] for k in ("label", "timesteps", "score")} for r in rows]
        agent, shipped_meta = load_agent(chosen["weights"])
        save_weights(agent, run_dir / "rl_a2c.pt", {**shipped_meta, "selection": result["shipped"]})
        book.prune([best(rows), rows[-1]])             # what either rule can ship later
    else:                                              # nothing learned this run: the model
        export_agent(model, run_dir / "rl_a2c.pt", meta)
    (run_dir / "result.json").write_text(json.dumps(result, indent=1))
    if docs is not None and episodes:
        plot_rewards(episodes, docs / "rl_a2c_reward.png", rows,
                     title="A2C from reward (CARLA's reward, 9 actions, gray 84x84; "
                           f"{' + '.join(towns)})")
    if interrupted:
        raise KeyboardInterrupt
    return result


def _sigterm_as_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adverse_ros.learning.rl.a2c",
                                 description="Train CARLA's RL baseline from reward (A2C).")
    ap.add_argument("--run", default="runs/rl_a2c", help="checkpoint, episode log, result")
    ap.add_argument("--steps", type=int, default=3_000_000, help="env steps in all, over resumes")
    ap.add_argument("--minutes", type=float, default=60.0, help="wall clock of this run")
    # A3C's 10 actors; on 2 cores 10 processes also learn 1.9x faster than 2, since the
    # learner's forward pass batches over them (docs/bench/rl_train_speed.txt).
    ap.add_argument("--envs", type=int, default=10, help="env processes (A3C's actors)")
    ap.add_argument("--towns", type=lambda v: tuple(t for t in v.split(",") if t),
                    default=TOWNS, help="training towns, comma-separated (actors take them by "
                    "turns; snapshots drive the first in clear noon)")
    ap.add_argument("--start-spread", type=float, default=START_SPREAD,
                    help="episodes start in [0, x] of their route's length")
    ap.add_argument("--checkpoint-every", type=int, default=5000)
    ap.add_argument("--snapshot-every", type=int, default=Snapshots.every,
                    help="env steps between snapshots scored on training-town cells")
    ap.add_argument("--ship", choices=("best", "last"), default=Snapshots.ship,
                    help="which snapshot becomes run/rl_a2c.pt")
    ap.add_argument("--docs", default=None, help="also draw the curve as DOCS/rl_a2c_reward.png "
                    "(docs/training holds the shipped agent's: pass it when shipping)")
    ap.add_argument("--reward", choices=tuple(CARLA_LANES), default="carla",
                    help="carla: CARLA's (the paper's victim); carla_level: its lane and "
                    "sidewalk terms charged per step (an ablation)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    for name, lo in (("steps", 1), ("minutes", 0.1), ("envs", 1), ("checkpoint_every", 1),
                     ("snapshot_every", 1)):
        if getattr(a, name) < lo:
            ap.error(f"--{name.replace('_', '-')}={getattr(a, name)} must be >= {lo}")
    signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        r = train(Path(a.run), a.steps, a.minutes, a.envs, a.seed, a.towns, a.checkpoint_every,
                  docs=Path(a.docs) if a.docs else None, snapshots=Snapshots(a.snapshot_every, ship=a.ship),
                  start_spread=a.start_spread, reward_kind=a.reward)
    except KeyboardInterrupt:
        print("interrupted: the checkpoint is saved; run again to continue", file=sys.stderr)
        return 130
    except AdverseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{r['env_steps']} of {r['budget_steps']} env steps, {r['episodes']} episodes; "
          f"run again to continue" if r["env_steps"] < r["budget_steps"] else "budget done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
