"""Score a trained actor on its run's env or on another actuator layout, beside the references.

    python -m pdrl.evaluate RUN_DIR [--action-dim K] [--jitter SIGMA] [--layout-seed S]
        [--episodes N] [--seed S] [--gif PATH] [--structure] [--device cpu]

Loads ``RUN_DIR/actor.pt`` and the env of ``RUN_DIR/config.yaml`` and prints the actor's mean
reward per step next to the zero action, the best constant action and the proportional
controller, all on the same episodes (default: the run's own evaluation episodes,
``train.eval_episodes`` episodes of ``train.eval_seed``, so the actor's row repeats the run's
``eval_mean_reward`` of the final policy).

Another layout (zero-shot): ``--action-dim K`` puts ``K`` actuators on the run's grid (the
env's layout for ``K``, :func:`pdrl.envs.actuators.layout_for`); ``--jitter SIGMA`` moves every
actuator centre by ``N(0, SIGMA^2)`` per coordinate (normalised units, seed ``--layout-seed``, kept
inside the room) and re-partitions the floor among them (Voronoi). Only a descriptor actor
(``ddpg_ad``, ``td3_ad``), which reads the descriptors, runs on another layout; the others
have ``k`` fixed outputs and are refused. ``--gif PATH`` writes the first episode of the
actor (field, actuator partition, reward per step). ``--structure`` also prints where the
spatial pattern of the actor's (and the proportional controller's) actions comes from
(:func:`action_structure`). Exit status 0, or 2 with one ``error:`` line for bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
import yaml

from pdrl.agents.io import actor_from_payload
from pdrl.algorithms import ALGORITHMS
from pdrl.baselines import (
    ConstantAction,
    best_constant,
    proportional,
    region_means,
    score,
    zero_action,
)
from pdrl.envs import PDEModelEnv, make_env
from pdrl.envs.actuators import Layout, voronoi_layout
from pdrl.envs.base import FieldControlEnv
from pdrl.train.diagnostics import along_share, nan_mean, rowwise_pearson, shared_share

EXIT_BAD_INPUT = 2
JITTER_MARGIN = 0.01  # jittered centres are kept in [margin, 1 - margin]^2


class BadInput(ValueError):
    """A command-line value or a run folder that cannot be evaluated (exit status 2)."""


def read_run(run_dir: Path) -> tuple[dict, dict]:
    """The run's resolved config and its ``actor.pt`` payload."""
    config_path, actor_path = run_dir / "config.yaml", run_dir / "actor.pt"
    for path in (config_path, actor_path):
        if not path.is_file():
            raise BadInput(
                f"{path} does not exist: RUN_DIR must be a finished pdrl run folder "
                "(config.yaml and actor.pt)"
            )
    try:
        config = yaml.safe_load(config_path.read_text())
        payload = torch.load(actor_path, map_location="cpu", weights_only=True)
    except (OSError, yaml.YAMLError, RuntimeError, EOFError) as err:
        raise BadInput(f"cannot read the run in {run_dir}: {err}") from err
    if not isinstance(config, dict) or "env" not in config:
        raise BadInput(f"{config_path} holds no env config")
    return config, payload


def build_env(
    config: dict,
    payload: dict,
    action_dim: int | None,
    jitter: float,
    layout_seed: int,
    episodes: int,
    seed: int,
    device: str,
) -> FieldControlEnv:
    """The run's env with ``episodes`` envs, on the trained or the requested layout."""
    name = config["env"]["name"]
    constants = {k: v for k, v in config["env"].items() if k != "name"}
    trained_k = int(config["action_dim"])
    k = trained_k if action_dim is None else action_dim
    if (k != trained_k or jitter > 0) and payload.get("actor") != "descriptor":
        transfers = [a.name for a in ALGORITHMS.values() if a.reads_descriptors]
        raise BadInput(
            f"--action-dim {k} / --jitter {jitter}: a {payload['algo']} actor has {trained_k} "
            f"fixed outputs and runs only on its training layout; only the descriptor actors "
            f"({', '.join(transfers)}) read the action descriptors and run on another layout"
        )
    field_shape = tuple(payload["field_shape"])
    if constants.get("grid_size", 0) is None:  # PDE Model: keep the trained grid for any k
        constants["grid_size"] = field_shape[0]
    try:
        env = make_env(name, k, num_envs=episodes, device=device, seed=seed, **constants)
        if jitter > 0:
            env.set_layout(jittered(env.layout, jitter, layout_seed))
    except (ValueError, TypeError) as err:
        raise BadInput(f"env={name} with action_dim={k}: {err}") from err
    return env


def jittered(layout: Layout, sigma: float, seed: int) -> Layout:
    """``layout``'s centres moved by ``N(0, sigma^2)`` (seeded), Voronoi re-partitioned."""
    noise = torch.randn(layout.centres.shape, generator=torch.Generator().manual_seed(seed))
    centres = (layout.centres.double() + sigma * noise.double()).clamp(
        JITTER_MARGIN, 1.0 - JITTER_MARGIN
    )
    return voronoi_layout(centres, layout.grid_shape)


def scores(env: FieldControlEnv, config: dict, actor, seed: int) -> dict[str, float]:
    """Mean reward per step of the actor and the references on the same episodes."""
    constants = {k: v for k, v in config["env"].items() if k != "name"}
    # a constant action is the same source field on any layout: tune it on the run's own
    value = best_constant(
        config["env"]["name"],
        int(config["action_dim"]),
        episodes=env.num_envs,
        seed=seed,
        device=str(env.device),
        **constants,
    )
    policies = {
        "actor": actor,
        "zero action": zero_action(env),
        f"best constant (u={value:.3g})": ConstantAction(env, value),
        "proportional": proportional(env),
    }
    return {label: score(env, policy, seed) for label, policy in policies.items()}


def action_structure(env: FieldControlEnv, policy, seed: int) -> dict[str, float]:
    """Where the spatial variation of ``policy``'s actions comes from, on the env's episodes of
    ``seed`` (every step; see :mod:`pdrl.train.diagnostics`): ``shared_share`` (one pattern
    common to all episodes), ``action_corr`` (with ``-Tbar``) and, on PDE Model,
    ``disturbance_share`` (along ``-S_o``, the episode's stationary disturbance)."""
    env.set_seed(seed)
    with torch.no_grad():
        rollout = env.rollout(env.horizon, policy, break_when_any_done=False)
    action = rollout.get("action")  # (E, T, k)
    k = env.action_dim
    labels = env.layout.labels.flatten().to(env.device)
    region_temp = region_means(rollout.get("observation").flatten(0, 1), labels, k)
    out = {
        "shared_share": shared_share(action),
        "action_corr": nan_mean(rowwise_pearson(action.flatten(0, 1), -region_temp)),
    }
    if isinstance(env, PDEModelEnv):  # the disturbance stays until the next reset
        out["disturbance_share"] = along_share(
            action, -region_means(env.disturbance, labels, k)[:, None]
        )
    return out


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--action-dim", type=int, default=None, help="default: the run's k")
    parser.add_argument("--jitter", type=float, default=0.0, help="centre noise std (0: none)")
    parser.add_argument("--layout-seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=None, help="default: the run's")
    parser.add_argument("--seed", type=int, default=None, help="default: the run's eval seed")
    parser.add_argument("--gif", type=Path, default=None)
    parser.add_argument(
        "--structure", action="store_true", help="also print where the action pattern comes from"
    )
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args(argv)
    try:
        if args.action_dim is not None and args.action_dim < 1:
            raise BadInput(f"--action-dim must be >= 1, got {args.action_dim}")
        if not args.jitter >= 0:
            raise BadInput(f"--jitter must be >= 0, got {args.jitter}")
        config, payload = read_run(args.run_dir)
        episodes = args.episodes or int(config["train"]["eval_episodes"])
        seed = int(config["train"]["eval_seed"]) if args.seed is None else args.seed
        if episodes < 1 or seed < 0:
            raise BadInput(f"--episodes must be >= 1 and --seed >= 0, got {episodes}, {seed}")
        if args.structure and episodes < 2:
            raise BadInput(
                f"--structure compares episodes: it needs --episodes >= 2, got {episodes}"
            )
        env = build_env(
            config,
            payload,
            args.action_dim,
            args.jitter,
            args.layout_seed,
            episodes,
            seed,
            args.device,
        )
        try:
            actor = actor_from_payload(payload, device=args.device)
        except ValueError as err:  # e.g. the payload of an older pdrl
            raise BadInput(f"{args.run_dir / 'actor.pt'}: {err}") from err
    except BadInput as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)
    results = scores(env, config, actor, seed)
    layout = f"k={env.action_dim}" + (f", jitter {args.jitter}" if args.jitter else "")
    print(
        f"{payload['algo']} actor of {args.run_dir} on {config['env']['name']} ({layout}): "
        f"mean reward per step over {episodes} episodes of seed {seed}"
    )
    for label, value in results.items():
        print(f"  {label:<28} {value:10.5f}")
    if args.structure:
        print("the actions' spatial pattern (shares of its variance; action_corr: with -Tbar):")
        for label, policy in (("actor", actor), ("proportional", proportional(env))):
            parts = ", ".join(
                f"{n} {v:.3f}" for n, v in action_structure(env, policy, seed).items()
            )
            print(f"  {label:<28} {parts}")
    if args.gif is not None:
        from pdrl.render import write_episode

        env.set_seed(seed)
        print(f"wrote {write_episode(env, actor, args.gif)}")
    return results


if __name__ == "__main__":
    main()
