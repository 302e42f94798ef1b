"""TD3's update for a seed population (td3, td3_ad), through TorchRL's ``TD3Loss``.

Each member has its own ``TD3Loss`` over its actor and its two critics (initialised from the
member's seed, one after the other), with TD(0) targets, MSE critic losses, target policy
smoothing and clipped double-Q. The members' losses are summed for one backward pass and one
Adam step per optimiser; every ``policy_delay``-th update also steps the actors and
soft-updates each member's target actor and critics (TorchRL's ``SoftUpdate``). TD3Loss draws
its smoothing noise from torch's global RNG; each member's call runs with the global RNG set
to the member's own generator (:func:`member_rng`), so a member's draws do not depend on the
others and member ``s`` is the single run ``seed=s``. ``TD3Loss`` owns functional copies of
one member's networks and cannot run under ``vmap`` over members, so this learner runs
``member_batching=loop`` only. The reported critic loss is TD3Loss's: the sum of the two
critics' mean squared TD errors.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.objectives import SoftUpdate, TD3Loss, ValueEstimators

from pdrl.algorithms import TD3Config
from pdrl.train.components import Population
from pdrl.train.learners.base import Learner, adam, load_optim_slice, optim_slice


@contextmanager
def member_rng(generator: torch.Generator) -> Iterator[None]:
    """Run the block with torch's default generator of ``generator``'s device in
    ``generator``'s state, then hand the advanced state back to ``generator`` and restore the
    default one."""
    device = generator.device
    default = (
        torch.cuda.default_generators[device.index or 0]
        if device.type == "cuda"
        else torch.default_generator
    )
    saved = default.get_state()
    default.set_state(generator.get_state())
    try:
        yield
    finally:
        generator.set_state(default.get_state())
        default.set_state(saved)


def _trained(params: TensorDict) -> list[nn.Parameter]:
    return [p for p in params.values(True, True) if isinstance(p, nn.Parameter)]


class TD3Learner(Learner):
    """TD3 for every member: a ``TD3Loss`` each, two Adams over all of them."""

    def __init__(self, population: Population, algo: TD3Config) -> None:
        super().__init__(population, algo)
        pop = population
        half_range = float(((pop.high - pop.low) / 2).max())
        self.policy_delay = algo.policy_delay
        self.member_losses = []
        for i in range(pop.size):
            loss = TD3Loss(
                pop.actors[i],
                [pop.critics[i], *pop.twins[i]],
                bounds=(pop.low, pop.high),
                num_qvalue_nets=1 + len(pop.twins[i]),
                policy_noise=algo.policy_noise * half_range,
                noise_clip=algo.noise_clip * half_range,
                loss_function="l2",
            )
            loss.make_value_estimator(ValueEstimators.TD0, gamma=algo.gamma)
            self._share_critics(loss, [pop.critics[i], *pop.twins[i]])
            self.member_losses.append(loss)
        self.actor_optim = adam(
            [p for loss in self.member_losses for p in _trained(loss.actor_network_params)],
            algo.actor_lr,
            pop.device,
        )
        self.critic_optim = adam(
            [p for loss in self.member_losses for p in _trained(loss.qvalue_network_params)],
            algo.critic_lr,
            pop.device,
        )
        self.target_updaters = [SoftUpdate(loss, tau=algo.tau) for loss in self.member_losses]

    def update_targets(self) -> None:
        """TorchRL's ``SoftUpdate`` of each member's target actor and critics."""
        for updater in self.target_updaters:
            updater.step()

    @staticmethod
    def _share_critics(loss: TD3Loss, critics: list[nn.Module]) -> None:
        """Make each critic module's parameters views of its slice of the loss's stacked Q
        networks (the loss trains stacked copies), so the member's modules are the trained
        ones (``critics[0]`` is what the diagnostics read)."""
        stacked = loss.qvalue_network_params.flatten_keys(".")
        for j, critic in enumerate(critics):
            for name, p in critic.named_parameters():
                p.data = stacked.get(name).data[j]

    def _member_td(self, i: int, batch: dict) -> TensorDict:
        """Member ``i``'s minibatch as the TensorDict ``TD3Loss`` reads (descriptors added for
        a descriptor actor; ``done`` = ``terminated``: truncation is bootstrapped)."""
        pop = self.pop
        size = batch["observation"].shape[1]
        terminated = batch[("next", "terminated")][i]
        td = TensorDict(
            {
                "observation": batch["observation"][i],
                "action": batch["action"][i],
                "next": {
                    "observation": batch[("next", "observation")][i],
                    "reward": batch[("next", "reward")][i],
                    "terminated": terminated,
                    "done": terminated,
                },
            },
            batch_size=[size],
        )
        if pop.algorithm.reads_descriptors:
            descriptors = pop.descriptors.expand(size, *pop.descriptors.shape)
            td.set("action_descriptors", descriptors)
            td.set(("next", "action_descriptors"), descriptors)
        return td

    def losses(self, batch: dict, with_actor: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
        pop = self.pop
        zero = torch.zeros((), device=pop.device)
        values, actors = [], []
        for i, loss in enumerate(self.member_losses):
            if not pop.alive[i]:
                values.append(zero)
                actors.append(zero)
                continue
            td = self._member_td(i, batch)
            with member_rng(pop.generators[i]):
                values.append(loss.value_loss(td)[0])
            actors.append(loss.actor_loss(td)[0] if with_actor else zero)
        return torch.stack(values), torch.stack(actors) if with_actor else None

    def _actor_params(self, i: int) -> list[nn.Parameter]:
        return _trained(self.member_losses[i].actor_network_params)

    def _critic_params(self, i: int) -> list[nn.Parameter]:
        return _trained(self.member_losses[i].qvalue_network_params)

    def state_dict(self, i: int) -> dict:
        loss = self.member_losses[i]
        return {
            "loss": {k: t.detach().clone() for k, t in loss.state_dict().items()},
            "actor_optim": optim_slice(self.actor_optim, self._actor_params(i), None),
            "critic_optim": optim_slice(self.critic_optim, self._critic_params(i), None),
        }

    def load_state_dict(self, i: int, state: dict) -> None:
        self.member_losses[i].load_state_dict(state["loss"])
        load_optim_slice(self.actor_optim, self._actor_params(i), None, state["actor_optim"])
        load_optim_slice(self.critic_optim, self._critic_params(i), None, state["critic_optim"])
