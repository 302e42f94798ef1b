"""Config composition and validation: every env x algo builds; bad input fails fast and clearly."""

from __future__ import annotations

import pytest
import torch
from hydra.errors import HydraException
from train_helpers import TINY, compose_config

from pdrl.algorithms import ALGO_NAMES
from pdrl.config import ConfigError, validate_config
from pdrl.envs import ENV_NAMES
from pdrl.train.components import PopulationPolicy, build_population

ALGOS = ALGO_NAMES
PAPER_K = {"pde_model": 36, "heat_invader": 25}


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("env", ENV_NAMES)
def test_every_env_algo_composition_builds(env, algo):
    config = compose_config(f"env={env}", f"algo={algo}", f"action_dim={PAPER_K[env]}")
    assert config["logger"]["group"] == f"{env}-k{PAPER_K[env]}-{algo}"
    spec = validate_config(config)
    assert (spec.env_name, spec.algo.name, spec.action_dim) == (env, algo, PAPER_K[env])
    pop = build_population(spec)
    td = PopulationPolicy(pop)(pop.env.reset())
    assert td["action"].shape == (1, PAPER_K[env])
    assert pop.env.action_spec.is_in(td["action"])


def test_defaults_are_the_ddpg_papers_but_for_the_per_env_agent_settings():
    algo = validate_config(compose_config("algo.tau=0.001")).algo
    assert (algo.actor_lr, algo.critic_lr, algo.gamma, algo.batch_size) == (1e-4, 1e-3, 0.99, 64)
    for env, scale, start in (("pde_model", 10.0, None), ("heat_invader", 0.1, -0.05)):
        spec = validate_config(compose_config(f"env={env}", "action_dim=25"))
        # conf/agent_defaults/<env>.yaml: the same for every algorithm
        assert (spec.algo.tau, spec.algo.reward_scale) == (0.005, scale)
        assert (spec.algo.warmup_episodes, spec.model.initial_action) == (5, start)
        assert spec.model.critic == "field"
        spec_ddpg = validate_config(compose_config(f"env={env}", "action_dim=25", "algo=ddpg"))
        assert spec_ddpg.algo.reward_scale == scale
    # a command-line override still wins over the per-env setting
    assert validate_config(compose_config("algo.tau=0.02")).algo.tau == 0.02


# (overrides, regex the message must match): each names the key, the value and what is allowed
BAD = [
    (["algo.name=sac"], r"algo.name='sac' is invalid: allowed values are \['ddpg'"),
    (["env.name=wave"], r"env.name='wave' is invalid: allowed values are \['pde_model'"),
    (["action_dim=37"], r"action_dim=37.*square action_dim"),
    (["env=heat_invader", "action_dim=53"], r"unsupported action_dim=53 on a 50x50 grid"),
    (["action_dim=0"], r"action_dim=0 is invalid: must be an integer >= 1"),
    (["action_dim=-4"], r"action_dim=-4 is invalid: must be an integer >= 1"),
    (["action_dim=abc"], r"action_dim='abc' is invalid: must be an integer"),
    (["action_dim=6.5"], r"action_dim=6.5 is invalid: must be an integer"),
    (["seed=-1"], r"seed=-1 is invalid: must be an integer >= 0"),
    (["algo.actor_lr=-1e-4"], r"algo.actor_lr=-0.0001 is invalid: must be a finite number > 0"),
    (["algo.critic_lr=0"], r"algo.critic_lr=0 is invalid: must be a finite number > 0"),
    (["algo.actor_lr=nan"], r"algo.actor_lr=nan is invalid: must be a finite number"),
    (["algo.critic_lr=fast"], r"algo.critic_lr='fast' is invalid: must be a finite number"),
    (["algo.batch_size=-64"], r"algo.batch_size=-64 is invalid: must be an integer >= 1"),
    (["algo.batch_size=0"], r"algo.batch_size=0 is invalid: must be an integer >= 1"),
    (["algo.buffer_size=10"], r"algo.buffer_size=10 is invalid: must be an integer >= 16"),
    (["algo.gamma=1.0"], r"algo.gamma=1.0 is invalid: must be a finite number >= 0.0 and < 1.0"),
    (["algo.gamma=-0.1"], r"algo.gamma=-0.1 is invalid"),
    (["algo.tau=0"], r"algo.tau=0 is invalid: must be a finite number > 0.0 and <= 1.0"),
    (["algo.tau=1.5"], r"algo.tau=1.5 is invalid"),
    (["algo.updates_per_step=0"], r"algo.updates_per_step=0 is invalid: must be a finite"),
    (["algo.warmup_episodes=-1"], r"algo.warmup_episodes=-1 is invalid: must be an integer >= 0"),
    (["algo.warmup_episodes=5"], r"algo.warmup_episodes=5 is invalid: must be < train.episodes=5"),
    (["algo.reward_scale=0"], r"algo.reward_scale=0 is invalid: must be a finite number > 0"),
    (["model.critic=mlp"], r"model.critic='mlp' is invalid: allowed values are \['field', 'conc"),
    (["model.critic_channels=0"], r"model.critic_channels=0 is invalid: must be an integer >= 1"),
    (["model.initial_action=2.0"], r"model.initial_action=2.0 is invalid: must lie strictly ins"),
    (["model.initial_action=x"], r"model.initial_action='x' is invalid: must be a finite number"),
    (["env=heat_invader", "action_dim=25", "model.initial_action=0.0"], r"\(-0.5, 0.0\)"),
    (["algo=ddpg_ad", "algo.local_channels=-1"], r"algo.local_channels=-1 is invalid: must be"),
    (["algo.noise.correlation_length=-1"], r"algo.noise.correlation_length=-1 is invalid"),
    (
        ["algo.noise.kind=ou", "algo.noise.correlation_length=0.1"],
        r"algo.noise.correlation_length=0.1 is invalid with algo.noise.kind='ou'",
    ),
    (["algo=td3", "algo.policy_delay=0"], r"algo.policy_delay=0 is invalid: must be an integer"),
    (["algo=td3_ad", "algo.noise_clip=-1"], r"algo.noise_clip=-1 is invalid: must be a finite"),
    (
        ["algo=td3", "train.member_batching=vmap"],
        r"train.member_batching='vmap' is invalid with algo.name='td3': its learner supports",
    ),
    (["algo.noise.kind=uniform"], r"algo.noise.kind='uniform' is invalid: allowed values"),
    (["algo.noise.sigma_end=0.9"], r"algo.noise.sigma_end=0.9 is invalid: .*<= 0.5"),
    (["algo.noise.anneal_episodes=0"], r"algo.noise.anneal_episodes=0 is invalid"),
    (["train.episodes=0"], r"train.episodes=0 is invalid: must be an integer >= 1"),
    (["train.episodes=true"], r"train.episodes=True is invalid: must be an integer"),
    (["train.num_envs=0"], r"train.num_envs=0 is invalid"),
    (["train.eval_every=-1"], r"train.eval_every=-1 is invalid"),
    (["train.eval_episodes=0"], r"train.eval_episodes=0 is invalid"),
    (["train.checkpoint_every=0"], r"train.checkpoint_every=0 is invalid"),
    (["train.progress=maybe"], r"train.progress='maybe' is invalid: must be true or false"),
    (["device=tpu"], r"device='tpu' is invalid: allowed values are cpu, cuda"),
    (["num_threads=0"], r"num_threads=0 is invalid: must be an integer >= 1"),
    (["model.encoder=conv"], r"model.encoder='conv' is invalid: allowed values"),
    (["model.hidden=0"], r"model.hidden=0 is invalid"),
    (["model.head_hidden=-8"], r"model.head_hidden=-8 is invalid"),
    (["algo=ddpg_sep", "algo.sep_hidden=0"], r"algo.sep_hidden=0 is invalid"),
    (["algo=ddpg_ad", "algo.descriptor_features=sine"], r"algo.descriptor_features='sine'"),
    (["logger=wandb", "logger.mode=live"], r"logger.mode='live' is invalid: allowed values"),
    (["logger=wandb", "logger.job_type=3"], r"logger.job_type=3 is invalid: must be a non-emp"),
    (["plot=maybe"], r"plot='maybe' is invalid: must be true or false"),
    (["+train.episode=5"], r"unknown config key\(s\) \['train.episode'\]"),
    (["+foo=1"], r"unknown config key\(s\) \['foo'\]"),
    (
        ["env.dt=-0.05"],
        r"env=pde_model with action_dim=4: dt=-0.05 is invalid: must be a finite number > 0",
    ),
    (["env.diffusivity=nan"], r"diffusivity=nan is invalid: must be a finite number"),
    (["env.horizon=0"], r"horizon=0 is invalid: must be an integer >= 1"),
    (["+env.wind=1.0"], r"unknown constant\(s\) \['wind'\] for env 'pde_model'"),
]


@pytest.mark.parametrize(("overrides", "message"), BAD, ids=[" ".join(o) for o, _ in BAD])
def test_bad_input_is_rejected_with_a_message_naming_key_value_and_allowed(overrides, message):
    config = compose_config(*TINY, *overrides)
    with pytest.raises(ConfigError, match=message):
        validate_config(config)


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a GPU")
def test_cuda_without_gpu_is_rejected():
    with pytest.raises(ConfigError, match=r"device='cuda' is invalid: no CUDA GPU is available"):
        validate_config(compose_config(*TINY, "device=cuda"))


@pytest.mark.parametrize(("group", "name"), [("algo", "sac"), ("env", "wave"), ("logger", "tb")])
def test_unknown_group_option_names_the_available_ones(group, name):
    with pytest.raises(HydraException, match=rf"Could not find '{group}/{name}'") as err:
        compose_config(f"{group}={name}")
    assert "Available options" in str(err.value)


def test_optional_keys_default_and_accept_their_values():
    spec = validate_config(compose_config(*TINY, "logger=wandb"))
    assert spec.plot is True and spec.logger["job_type"] is None
    spec = validate_config(
        compose_config(*TINY, "logger=wandb", "logger.job_type=fig1", "plot=false")
    )
    assert spec.plot is False and spec.logger["job_type"] == "fig1"


@pytest.mark.parametrize("algo", ALGOS)
def test_every_composed_key_is_documented_once_in_the_schema(algo):
    """``python -m pdrl.config`` lists every key a composed config holds (but ``env.*``, whose
    constants are the env's parameters dataclass, and ``hydra``), each with its documentation."""
    from pdrl.config import schema_table

    table = {key: doc for key, _, doc in schema_table()}
    assert len(table) == len(schema_table())  # each key once
    assert all(doc for doc in table.values())

    def keys(node: dict, prefix: str = "") -> list[str]:
        out = []
        for k, v in node.items():
            if isinstance(v, dict) and k != "tags":
                out += keys(v, f"{prefix}{k}.")
            else:
                out.append(f"{prefix}{k}")
        return out

    config = compose_config(f"algo={algo}", "logger=wandb")
    composed = [k for k in keys(config) if not k.startswith(("env.", "hydra."))]
    assert sorted(set(composed) - set(table)) == []


def test_a_new_algo_setting_is_one_field():
    """TD3's own settings exist only in its dataclass and its yaml, and are validated."""
    from pdrl.algorithms import TD3Config

    spec = validate_config(compose_config(*TINY, "algo=td3", "algo.policy_delay=3"))
    assert isinstance(spec.algo, TD3Config) and spec.algo.policy_delay == 3
    with pytest.raises(ConfigError, match=r"unknown config key\(s\) \['algo.policy_delay'\]"):
        validate_config(compose_config(*TINY, "algo=ddpg", "+algo.policy_delay=3"))
