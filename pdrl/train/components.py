"""Assemble the TorchRL pieces of one run: envs, actor/critic, noise, DDPG loss, replay.

:class:`Components` owns everything whose state a checkpoint must hold; :class:`DDPGUpdater`
runs gradient updates and keeps a per-phase time breakdown (used by the trainer's
throughput log and by ``benchmarks/bench_train.py``).
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, RandomSampler, ReplayBuffer
from torchrl.envs import EnvBase, InitTracker, TransformedEnv
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

from pdrl.agents import NoiseConfig, make_actor, make_critic, make_exploration
from pdrl.agents.factory import DESCRIPTOR_KEY
from pdrl.config import RunSpec
from pdrl.envs import make_env
from pdrl.train.guards import FiniteActionCheck, check_losses

SAMPLE_CHUNK = 16  # minibatches per replay-buffer call (see DDPGUpdater._samples)
REPLAY_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "truncated"),
)


class FusedSoftUpdate(SoftUpdate):
    """TorchRL's ``SoftUpdate`` (``target <- target + tau (source - target)``, bitwise the
    same ``lerp_``), with its per-step TensorDict traversal replaced by one cached
    ``torch._foreach_lerp_`` over all parameter tensors: 0.65 -> 0.13 ms per update measured
    at k=256 on one thread, i.e. ~7 % of a training run. The cache holds the tensors
    themselves, which stay valid because optimisers and ``load_state_dict`` update them in
    place.
    """

    def step(self) -> None:
        cache = self.__dict__.get("_fused_cache")
        if cache is None:
            sources, targets = [], []
            for key, source in self._sources.items(True, True):
                key = key if isinstance(key, tuple) else (key,)
                sources.append(source.data)
                targets.append(self._targets[("target_" + key[0], *key[1:])].data)
            cache = self.__dict__["_fused_cache"] = (targets, sources)
        torch._foreach_lerp_(cache[0], cache[1], 1 - self.eps)


def build_env(spec: RunSpec, num_envs: int, seed: int) -> EnvBase:
    """``make_env`` from the spec; wrapped with ``InitTracker`` when OU noise needs ``is_init``."""
    env = make_env(
        spec.env_name,
        spec.action_dim,
        num_envs=num_envs,
        device=spec.device,
        seed=seed,
        **spec.env_constants,
    )
    if spec.algo.noise.kind == "ou":
        env = TransformedEnv(env, InitTracker())
    return env


@dataclass
class Components:
    """The live objects of a run (see :func:`build_components`)."""

    env: EnvBase
    eval_env: EnvBase
    actor: TensorDictModule
    critic: TensorDictModule
    exploration: TensorDictModule
    action_check: FiniteActionCheck
    policy: TensorDictSequential
    eval_policy: TensorDictSequential
    loss: DDPGLoss
    target_updater: FusedSoftUpdate
    actor_optim: torch.optim.Optimizer
    critic_optim: torch.optim.Optimizer
    replay: ReplayBuffer
    uses_descriptors: bool
    field_shape: tuple[int, int]
    descriptor_dim: int
    frames_per_episode: int
    batch_size: int
    reward_scale: float
    device: str


def build_components(spec: RunSpec) -> Components:
    """Build every piece from ``spec``. Draws network initialisations from torch's global RNG."""
    env = build_env(spec, spec.train.num_envs, spec.seed)
    eval_env = build_env(spec, spec.train.eval_episodes, spec.train.eval_seed)
    field_shape = tuple(env.observation_spec["observation"].shape[-2:])
    action_spec = env.action_spec
    descriptor_dim = env.observation_spec[DESCRIPTOR_KEY].shape[-1]
    actor = make_actor(spec.algo.name, field_shape, action_spec, spec.model, descriptor_dim)
    critic = make_critic(field_shape, action_spec, spec.model, action_field=env.adapter)
    actor.to(spec.device)
    critic.to(spec.device)
    frames = spec.horizon * spec.train.num_envs
    noise = spec.algo.noise
    exploration = make_exploration(
        NoiseConfig(
            kind=noise.kind,
            sigma_init=noise.sigma_init,
            sigma_end=noise.sigma_end,
            anneal_frames=noise.anneal_episodes * frames,
            ou_theta=noise.ou_theta,
            ou_dt=noise.ou_dt,
            correlation_length=noise.correlation_length,
        ),
        env.action_spec_unbatched.to(spec.device),
        centres=env.layout.centres,
    )
    check = FiniteActionCheck()
    policy = TensorDictSequential(actor, exploration, check)
    loss = DDPGLoss(actor, critic, delay_actor=True, delay_value=True)
    loss.make_value_estimator(ValueEstimators.TD0, gamma=spec.algo.gamma)
    updater = FusedSoftUpdate(loss, tau=spec.algo.tau)
    fused = torch.device(spec.device).type in ("cpu", "cuda")
    actor_optim = torch.optim.Adam(
        list(loss.actor_network_params.values(True, True)), lr=spec.algo.actor_lr, fused=fused
    )
    critic_optim = torch.optim.Adam(
        list(loss.value_network_params.values(True, True)), lr=spec.algo.critic_lr, fused=fused
    )
    # Never more slots than the run has transitions: same content, no 20 GB reservation
    # for a 1e6-transition buffer of 50x50 fields.
    capacity = min(spec.algo.buffer_size, spec.train.episodes * frames)
    replay = ReplayBuffer(
        storage=LazyTensorStorage(capacity, device=spec.device),
        sampler=RandomSampler(),  # batch size given per call (DDPGUpdater._samples)
    )
    return Components(
        env=env,
        eval_env=eval_env,
        actor=actor,
        critic=critic,
        exploration=exploration,
        action_check=check,
        policy=policy,
        eval_policy=TensorDictSequential(actor, FiniteActionCheck()),
        loss=loss,
        target_updater=updater,
        actor_optim=actor_optim,
        critic_optim=critic_optim,
        replay=replay,
        uses_descriptors=spec.algo.name == "ddpg_ad",
        field_shape=field_shape,
        descriptor_dim=descriptor_dim,
        frames_per_episode=frames,
        batch_size=spec.algo.batch_size,
        reward_scale=spec.algo.reward_scale,
        device=spec.device,
    )


def layout_descriptors(batch: TensorDictBase) -> torch.Tensor:
    """The ``(k, p)`` action descriptors of a collected batch (one layout: the same in every
    env and step), as a standalone tensor for :attr:`DDPGUpdater.descriptors`."""
    desc = batch.get(DESCRIPTOR_KEY)
    return desc.reshape(-1, *desc.shape[-2:])[0].clone()


def make_collector(parts: Components, episodes: int, random_episodes: int = 0) -> Collector:
    """A ``Collector`` whose every batch is one whole episode of each env.

    ``random_episodes``: leading episodes with uniform random actions (warm-up). Each batch
    starts with a reset (``reset_at_each_iter``), so a caller may re-seed the env between
    batches to fix the next episode's initial condition.
    """
    frames = parts.frames_per_episode
    return Collector(
        parts.env,
        parts.policy,
        frames_per_batch=frames,
        total_frames=episodes * frames,
        init_random_frames=random_episodes * frames or None,
        reset_at_each_iter=True,
        device=parts.device,
        auto_register_policy_transforms=False,  # InitTracker is added by build_env for OU
    )


@dataclass
class DDPGUpdater:
    """Gradient updates on replay samples: sample -> loss+backward -> Adam -> soft target update.

    ``descriptors`` ``(k, p)``: attached to every sample (the replay stores none; they are
    constant within a layout) when the actor reads them. The replay keeps the env's rewards;
    the loss sees them times ``parts.reward_scale`` (so ``Q`` is in scaled units). ``timings``
    accumulates seconds per phase: ``sample``, ``loss_backward``, ``optimizer``,
    ``target_update``.
    """

    parts: Components
    descriptors: torch.Tensor | None = None
    timings: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    updates: int = 0

    def _samples(self, n: int):
        """Yield ``n`` minibatches, drawn ``SAMPLE_CHUNK`` at a time with one replay call.

        The buffer does not change during an episode's updates, so drawing ``c`` batches of
        ``B`` i.i.d. indices at once is the same distribution as ``c`` separate draws, at a
        fraction of the replay buffer's per-call overhead.
        """
        p, size = self.parts, self.parts.batch_size
        for first in range(0, n, SAMPLE_CHUNK):
            c = min(SAMPLE_CHUNK, n - first)
            big = p.replay.sample(batch_size=c * size)
            if p.reward_scale != 1.0:
                big.set(("next", "reward"), big.get(("next", "reward")) * p.reward_scale)
            if p.uses_descriptors:
                if self.descriptors is None:
                    raise RuntimeError("DDPGUpdater.descriptors must be set for ddpg_ad")
                desc = self.descriptors.expand(big.shape[0], *self.descriptors.shape)
                big.set(DESCRIPTOR_KEY, desc)
                big.set(("next", DESCRIPTOR_KEY), desc)
            for i in range(c):
                yield big[i * size : (i + 1) * size]

    def update(self, n: int, episode: int) -> tuple[float, float]:
        """Run ``n`` updates; return the mean critic and actor losses (floats).

        Raises :class:`~pdrl.train.guards.Divergence` before the optimiser step of the first
        update whose loss is non-finite, naming the loss, the episode and the update count.
        """
        p, tm = self.parts, self.timings
        critic_sum = torch.zeros((), device=p.device)
        actor_sum = torch.zeros((), device=p.device)
        clock = time.perf_counter
        samples = self._samples(n)
        for _ in range(n):
            t0 = clock()
            batch = next(samples)
            t1 = clock()
            out = p.loss(batch)
            loss_value, loss_actor = out["loss_value"], out["loss_actor"]
            total = loss_value + loss_actor
            if not bool(torch.isfinite(total)):
                check_losses(
                    {"critic loss": loss_value, "actor loss": loss_actor}, episode, self.updates + 1
                )
            p.critic_optim.zero_grad(set_to_none=True)
            p.actor_optim.zero_grad(set_to_none=True)
            total.backward()
            t2 = clock()
            p.critic_optim.step()
            p.actor_optim.step()
            t3 = clock()
            p.target_updater.step()
            t4 = clock()
            self.updates += 1
            critic_sum += loss_value.detach()
            actor_sum += loss_actor.detach()
            tm["sample"] += t1 - t0
            tm["loss_backward"] += t2 - t1
            tm["optimizer"] += t3 - t2
            tm["target_update"] += t4 - t3
        return float(critic_sum) / max(n, 1), float(actor_sum) / max(n, 1)
