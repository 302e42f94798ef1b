"""Is a trained actor's fixed spatial pattern the one it started with?

    python docs/results/fig1_structure/initial_pattern.py RUNS/pde_model/k36/ddpg/seed{5..10}

For each run folder of seed ``s`` (a run with default settings: only its env, action_dim,
algo and seed are read): the initial actor of the single run ``seed=s`` (what
``build_population`` builds, which member ``s`` of a population also starts from) and the
trained ``actor.pt``, on the same 16 evaluation episodes. Prints the spatial std of each one's
shared pattern (the actions centred across actuators, averaged over episodes and steps) and
the correlation of the two patterns.
"""

import sys
from pathlib import Path

import numpy as np
import torch

from pdrl.agents.io import actor_from_payload
from pdrl.config import compose_spec
from pdrl.evaluate import build_env, read_run
from pdrl.train.components import build_population


def shared_pattern(env, policy, seed: int) -> np.ndarray:
    env.set_seed(seed)
    with torch.no_grad():
        rollout = env.rollout(env.horizon, policy, break_when_any_done=False)
    u = rollout.get("action").double()
    return (u - u.mean(-1, keepdim=True)).mean(dim=(0, 1)).numpy()


torch.set_num_threads(1)
for run in map(Path, sys.argv[1:]):
    config, payload = read_run(run)
    eval_seed = int(config["train"]["eval_seed"])
    env = build_env(config, payload, None, 0.0, 0, 16, eval_seed, "cpu")
    overrides = [f"env={config['env']['name']}", f"action_dim={config['action_dim']}"]
    overrides += [f"algo={payload['algo']}", f"seed={config['seed']}", "logger=none"]
    initial = shared_pattern(env, build_population(compose_spec(*overrides)).actors[0], eval_seed)
    trained = shared_pattern(env, actor_from_payload(payload), eval_seed)
    print(
        f"{run}: spatial std initial {initial.std():.3f}, trained {trained.std():.3f}; "
        f"correlation {np.corrcoef(initial, trained)[0, 1]:+.2f}"
    )
