"""Optimal-control reference: the ``ddpg_ad`` actor trained by backpropagation through time.

The env's differentiable step (:meth:`~pdrl.envs.base.FieldControlEnv.differentiable_step`,
the solver's autograd path) makes a whole ``horizon``-step rollout one differentiable
function of the actor's parameters, so the actor can be trained by gradient ascent on the
(surrogate) return itself, with no critic: an upper reference for what the actor class can
reach on a domain when the dynamics are known, beside the baselines of :mod:`pdrl.baselines`.

Choices (ours): Adam; each iteration a batch of fresh training episodes (env seeded from
``seed``; the next episode of every env slot per iteration, never the evaluation episodes);
the loss is minus the mean surrogate reward per step over the batch and the horizon; the
gradient is clipped to norm :data:`MAX_GRAD_NORM` (the gradient of a ``horizon``-step rollout
can spike when the dynamics amplify a perturbation, and clipping keeps single steps bounded);
the actor is initialised from torch's RNG seeded with ``seed`` inside ``fork_rng``, so the
caller's global RNG is untouched. The trained actor is scored by its TRUE reward on the
evaluation episodes, the same as :func:`pdrl.baselines.reference_scores` and
:func:`pdrl.baselines.score` use.

``python -m pdrl.bptt --env heat_invader --action-dim 100 --iterations 200 --out PATH.json``
trains, prints the score beside the reference controllers and writes a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule
from torch import Tensor, nn
from tqdm import tqdm

from pdrl.agents import make_actor
from pdrl.baselines import reference_scores, score
from pdrl.config import RunSpec, compose_spec
from pdrl.envs import ENV_NAMES, make_env
from pdrl.envs.base import FieldControlEnv
from pdrl.train.rundir import atomic_write_bytes
from pdrl.validation import check_int, check_number

#: Gradient-norm clip of every update (ours).
MAX_GRAD_NORM = 1.0
#: Defaults (ours): training episodes per iteration, Adam step size, surrogate width.
BATCH_EPISODES = 8
LR = 3e-3
SMOOTHING = 0.05
DEFAULT_EVAL_SEED = 1000003

Actor = Callable[[Tensor, Tensor], Tensor]  # (B, H, W), (B, k, 2) -> (B, k) inside the bounds


@dataclass
class BPTTResult:
    """What :func:`train_bptt` measured; rewards are mean rewards per step.

    ``surrogate``: per iteration, the mean surrogate reward per step of that iteration's
    training batch (before its update); ``score`` / ``initial_score``: the TRUE mean reward per
    step of the trained / initial actor on the evaluation episodes; ``seconds``: training wall
    time (excluding the two evaluations); ``local_channels``: the actor's local read-out
    channels; ``actor``: the trained ``TensorDictModule``.
    """

    env: str
    action_dim: int
    iterations: int
    batch_episodes: int
    lr: float
    smoothing: float
    seed: int
    eval_seed: int
    eval_episodes: int
    score: float
    initial_score: float
    seconds: float
    local_channels: int = 0
    surrogate: list[float] = field(default_factory=list)
    actor: TensorDictModule | None = field(default=None, repr=False)

    @property
    def iterations_per_second(self) -> float:
        return self.iterations / self.seconds if self.seconds > 0 else math.inf

    def to_dict(self) -> dict:
        """JSON-ready summary (everything but the actor); ``"bptt"`` is ``score``."""
        out = {k: v for k, v in asdict(self).items() if k not in ("actor", "score")}
        return {"bptt": self.score, **out, "iterations_per_second": self.iterations_per_second}


def surrogate_return(env: FieldControlEnv, actor: Actor, smoothing: float) -> Tensor:
    """Reset ``env`` (fresh episodes) and roll ``actor`` out for ``env.horizon`` differentiable
    steps; returns the mean surrogate reward per step over the batch and the horizon, a
    differentiable scalar tensor."""
    td = env.reset()
    obs, descriptors = td.get("observation"), td.get("action_descriptors")
    total = obs.new_zeros(())
    for _ in range(env.horizon):
        obs, reward = env.differentiable_step(actor(obs, descriptors), smoothing)
        total = total + reward.mean()
    return total / env.horizon


def actor_spec(env_name: str, action_dim: int, overrides: tuple[str, ...] = ()) -> RunSpec:
    """The training config of ``algo=ddpg_ad`` on ``env_name`` with ``overrides``: its
    descriptor actor is the one BPTT trains, started at the mid-action (``initial_action``
    null, as the committed references were computed) unless ``overrides`` say otherwise."""
    return compose_spec(
        f"env={env_name}",
        f"action_dim={action_dim}",
        "algo=ddpg_ad",
        "logger=none",
        "model.initial_action=null",
        *overrides,
    )


def build_actor(env: FieldControlEnv, spec: RunSpec, seed: int, device: str) -> TensorDictModule:
    """The ``ddpg_ad`` actor for ``env``, initialised from ``seed`` (global RNG untouched)."""
    descriptor_dim = env.observation_spec["action_descriptors"].shape[-1]
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        actor = make_actor(
            spec.algorithm.actor,
            env.grid_shape,
            env.action_spec,
            spec.model,
            descriptor_dim,
            **spec.algo.actor_settings(),
        )
    return actor.to(device)


def optimise(
    env: FieldControlEnv, actor: nn.Module, steps: tqdm, lr: float, smoothing: float
) -> list[float]:
    """One Adam update of ``actor`` per item of the ``steps`` bar (its postfix: the surrogate),
    each maximising :func:`surrogate_return` on a fresh batch of ``env``'s episodes, the
    gradient clipped to norm :data:`MAX_GRAD_NORM`; returns each batch's surrogate reward."""
    optimiser = torch.optim.Adam(actor.parameters(), lr=lr)
    surrogate = []
    for _ in steps:
        objective = surrogate_return(env, actor, smoothing)
        optimiser.zero_grad(set_to_none=True)
        (-objective).backward()
        torch.nn.utils.clip_grad_norm_(actor.parameters(), MAX_GRAD_NORM)
        optimiser.step()
        surrogate.append(float(objective.detach()))
        steps.set_postfix(surrogate=f"{surrogate[-1]:.4f}")
    return surrogate


def train_bptt(
    env_name: str,
    action_dim: int,
    *,
    actor_overrides: tuple[str, ...] = (),
    iterations: int,
    batch_episodes: int = BATCH_EPISODES,
    lr: float = LR,
    smoothing: float = SMOOTHING,
    seed: int,
    eval_seed: int = DEFAULT_EVAL_SEED,
    eval_episodes: int = 5,
    env_constants: dict | None = None,
    device: str = "cpu",
    progress: bool = True,
) -> BPTTResult:
    """Train the ``ddpg_ad`` actor by BPTT through ``iterations`` Adam steps (see module doc).

    Args:
        env_name / action_dim: the env (one of :data:`pdrl.envs.ENV_NAMES`) and its ``k``.
        actor_overrides: config overrides (``model.hidden=16``, ``algo.local_channels=0``) of
            the actor's sizes; the actor is ``ddpg_ad``'s as training builds it by default.
        iterations: Adam updates, each on one batch of ``batch_episodes`` fresh episodes.
        lr: Adam's learning rate.
        smoothing: the surrogate reward's width (see the env's ``_advance``), > 0.
        seed: training episodes and actor initialisation; must differ from ``eval_seed``.
        eval_seed / eval_episodes: the evaluation episodes (``env.set_seed(eval_seed)`` on an
            env of ``num_envs=eval_episodes``), scored with the true reward and no grad.
        env_constants: overrides of the env's constants (see :func:`pdrl.envs.make_env`).
        progress: show a tqdm bar with the running surrogate reward.
    """
    iterations = check_int("iterations", iterations, low=1)
    batch_episodes = check_int("batch_episodes", batch_episodes, low=1)
    eval_episodes = check_int("eval_episodes", eval_episodes, low=1)
    lr = check_number("lr", lr, gt=0)
    smoothing = check_number("smoothing", smoothing, gt=0)
    if seed == eval_seed:
        raise ValueError(
            f"seed must differ from eval_seed (no training on the evaluation episodes), "
            f"got seed={seed!r} and eval_seed={eval_seed!r}"
        )
    constants = dict(env_constants or {})
    env = make_env(env_name, action_dim, batch_episodes, device, seed, **constants)
    eval_env = make_env(env_name, action_dim, eval_episodes, device, eval_seed, **constants)
    spec = actor_spec(env_name, action_dim, actor_overrides)
    actor = build_actor(env, spec, seed, device)
    initial_score = score(eval_env, actor, eval_seed)
    start = time.perf_counter()
    bar = tqdm(range(iterations), desc=f"bptt {env_name} k={action_dim}", disable=not progress)
    surrogate = optimise(env, actor.module, bar, lr, smoothing)
    seconds = time.perf_counter() - start
    return BPTTResult(
        env=env_name,
        action_dim=action_dim,
        iterations=iterations,
        batch_episodes=batch_episodes,
        lr=lr,
        smoothing=smoothing,
        seed=seed,
        eval_seed=eval_seed,
        eval_episodes=eval_episodes,
        score=score(eval_env, actor, eval_seed),
        initial_score=initial_score,
        seconds=seconds,
        local_channels=spec.algo.local_channels,
        surrogate=surrogate,
        actor=actor,
    )


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=ENV_NAMES, required=True)
    parser.add_argument("--action-dim", type=int, required=True)
    parser.add_argument("--iterations", type=int, default=200)
    parser.add_argument("--batch-episodes", type=int, default=BATCH_EPISODES)
    parser.add_argument("--lr", type=float, default=LR)
    parser.add_argument("--smoothing", type=float, default=SMOOTHING)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-seed", type=int, default=DEFAULT_EVAL_SEED)
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--local-channels",
        type=int,
        default=None,
        help="the actor's local read-out channels (0: the paper's head; default: training's)",
    )
    parser.add_argument("--out", type=Path, default=None, help="JSON summary to write")
    args = parser.parse_args(argv)
    if args.local_channels is not None and args.local_channels < 0:
        parser.error(f"--local-channels must be >= 0, got {args.local_channels}")
    local = () if args.local_channels is None else (f"algo.local_channels={args.local_channels}",)
    given = ("iterations", "batch_episodes", "lr", "smoothing", "seed", "eval_seed")
    result = train_bptt(
        args.env,
        args.action_dim,
        actor_overrides=local,
        eval_episodes=args.eval_episodes,
        device=args.device,
        **{name: getattr(args, name) for name in given},
    )
    refs = reference_scores(
        args.env,
        args.action_dim,
        episodes=args.eval_episodes,
        seed=args.eval_seed,
        device=args.device,
    )
    summary = {**result.to_dict(), "references": refs}
    print(
        f"mean reward per step on {args.eval_episodes} eval episodes (seed {args.eval_seed}): "
        f"bptt {result.score:.4f} (initial {result.initial_score:.4f}), zero {refs['zero']:.4f}, "
        f"best constant {refs['best_constant']:.4f} (u={refs['best_constant_value']:.3g}), "
        f"proportional {refs['proportional']:.4f}; "
        f"{result.iterations_per_second:.2f} iterations/s"
    )
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(args.out, (json.dumps(summary, indent=2) + "\n").encode())
    return summary


if __name__ == "__main__":
    main()
