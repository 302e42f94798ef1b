"""Stable-Baselines3 DDPG beside pdrl ``ddpg`` on the same env and network sizes.

    python benchmarks/bench_sb3.py              # PDE Model k=36, 3 interleaved repeats
    python benchmarks/bench_sb3.py --episodes 40 --action-dim 100

Both train DDPG with one gradient update per env step, batch 64, on ``pdrl/PDEModel-v0``
(SB3 through the Gymnasium env, pdrl through its own batched env), with the paper-literal
critic on the pdrl side (``model.critic=concat``, a flat critic like SB3's). Actor
``field -> 128 -> 128 -> 32 -> k`` on both sides; critic ``[field -> 128 -> 128, u] -> 128 ->
1`` (pdrl) and ``[field, u] -> 128 -> 128 -> 128 -> 1`` (SB3 joins the action at its input);
tau 5e-3; Adam (SB3: 1e-4 for both networks, pdrl: 1e-4 / 1e-3); Gaussian noise 0.5 x the
half-range (SB3 keeps it fixed, pdrl anneals it); one thread. Printed:

- throughput: seconds per (env step + update), min and median over ``--repeats`` repeats of
  one episode each, interleaved (SB3, pdrl, SB3, ...);
- learning: each library trains ``--episodes`` episodes from scratch (seed 0), then its
  deterministic policy is scored on pdrl's 5 fixed evaluation episodes, beside the zero
  action. One seed: a sanity check that both learn, not a comparison of the algorithms.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import gymnasium
import numpy as np
import torch
from common import build, collect, run_spec
from stable_baselines3 import DDPG
from stable_baselines3.common.noise import NormalActionNoise
from tensordict.nn import TensorDictModule

import pdrl.envs  # noqa: F401 - registers the Gymnasium ids
from pdrl.baselines import score as evaluate
from pdrl.train.components import PopulationPolicy

HORIZON = 50


class SB3Actor(torch.nn.Module):
    """SB3's deterministic actor as a pdrl policy (fields ``(B, H, W)`` -> actions ``(B, k)``)."""

    def __init__(self, model: DDPG) -> None:
        super().__init__()
        self.actor = model.actor

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.actor(observation.flatten(1))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--action-dim", type=int, default=36)
    parser.add_argument("--episodes", type=int, default=20, help="training episodes each")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    k = args.action_dim
    overrides = (
        "env=pde_model",
        f"action_dim={k}",
        "algo=ddpg",
        "model.critic=concat",
        f"train.episodes={args.episodes}",
        "algo.warmup_episodes=1",
    )
    spec = run_spec(*overrides)

    def sb3_model() -> DDPG:
        env = gymnasium.make("pdrl/PDEModel-v0", action_dim=k)
        noise = NormalActionNoise(np.zeros(k), 0.5 * np.ones(k))  # half-range of [-1, 1] is 1
        return DDPG(
            "MlpPolicy",
            env,
            learning_rate=1e-4,
            buffer_size=args.episodes * HORIZON,
            learning_starts=HORIZON,  # one warm-up episode, as pdrl's
            batch_size=64,
            tau=spec.algo.tau,
            gamma=spec.algo.gamma,
            action_noise=noise,
            policy_kwargs={"net_arch": {"pi": [128, 128, 32], "qf": [128, 128, 128]}},
            seed=0,
            device="cpu",
        )

    # ---------------------------------------------------------------- throughput
    sb3 = sb3_model()
    sb3.learn(total_timesteps=2 * HORIZON)  # warm-up episode + one learning episode
    pop, upd = build(spec)
    collect(pop, PopulationPolicy(pop, mode="random"), HORIZON)
    explore = PopulationPolicy(pop)
    times: dict[str, list[float]] = {"sb3": [], "pdrl": []}
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        sb3.learn(total_timesteps=HORIZON, reset_num_timesteps=False)
        times["sb3"].append((time.perf_counter() - t0) / HORIZON)
        t0 = time.perf_counter()
        collect(pop, explore, HORIZON)
        upd.update(HORIZON, episode=2)
        times["pdrl"].append((time.perf_counter() - t0) / HORIZON)
    print(f"pde_model k={k}; torch threads {torch.get_num_threads()}; ms per env step + update")
    print(f"{'library':8s} {'min':>7s} {'median':>7s}")
    for name, t in times.items():
        print(f"{name:8s} {1e3 * min(t):7.2f} {1e3 * statistics.median(t):7.2f}")
    ratio = statistics.median(times["sb3"]) / statistics.median(times["pdrl"])
    print(f"SB3 / pdrl time per step (medians): {ratio:.2f}")

    # ---------------------------------------------------------------- learning
    sb3 = sb3_model()
    sb3.learn(total_timesteps=args.episodes * HORIZON)
    pop, upd = build(spec)
    explore = PopulationPolicy(pop)
    collect(pop, PopulationPolicy(pop, mode="random"), HORIZON)
    for episode in range(2, args.episodes + 1):
        collect(pop, explore, HORIZON)
        pop.noise.step(HORIZON)
        upd.update(HORIZON, episode)
    env, seed = pop.eval_env, spec.train.eval_seed
    scores = {
        "zero": evaluate(
            env,
            TensorDictModule(lambda o: torch.zeros(o.shape[0], k), ["observation"], ["action"]),
            seed,
        ),
        "sb3": evaluate(env, TensorDictModule(SB3Actor(sb3), ["observation"], ["action"]), seed),
        "pdrl": evaluate(env, pop.actors[0], seed),
    }
    print(f"eval mean reward per step after {args.episodes} episodes (seed 0):")
    for name, value in scores.items():
        print(f"  {name:5s} {value:.5f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
