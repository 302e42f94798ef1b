"""DDPG's update for a seed population (ddpg, ddpg_sep, ddpg_ad), written out.

TorchRL's ``DDPGLoss`` owns one actor-critic pair and its own functional parameter copies, so
``N`` members would be ``N`` losses and ``N`` optimiser steps, and it cannot run under
``vmap`` over stacked members. The maths here is DDPGLoss's with the TD(0) value estimator
(a test pins it to DDPGLoss): ``y = r + gamma (1 - terminated) Q'(x', mu'(x'))``, critic loss
``mean (Q(x, u) - y)^2``, actor loss ``-mean Q(x, mu(x))`` with the critic's parameters
detached; the ``N`` members' losses are summed, so one backward pass gives each member its
own gradient. ``train.member_batching``: ``loop`` runs each member's modules in turn; ``vmap``
runs one ``torch.func.vmap`` over the stacked weights (see :mod:`pdrl.train.components`).
"""

from __future__ import annotations

import copy

import torch
from torch.func import functional_call

from pdrl import compat
from pdrl.schema import AlgoConfig
from pdrl.train.components import Population, StackedWeights
from pdrl.train.learners.base import Learner, adam, load_optim_slice, optim_slice


def _owned(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """``state`` with every tensor in its own storage (a member's weights are views of the
    stacked tensors, and ``torch.save`` of a view writes its whole base)."""
    return {k: t.detach().clone() for k, t in state.items()}


class DDPGLearner(Learner):
    """DDPG for every member: its critic, target actor and target critic, two Adams."""

    def __init__(self, population: Population, algo: AlgoConfig) -> None:
        super().__init__(population, algo)
        pop = population
        self.stacked = pop.batching == "vmap"
        self.target_actors = [copy.deepcopy(a.module).requires_grad_(False) for a in pop.actors]
        self.target_critics = [copy.deepcopy(c.module).requires_grad_(False) for c in pop.critics]
        self.critic_weights = StackedWeights([c.module for c in pop.critics], self.stacked)
        self.target_actor_weights = StackedWeights(self.target_actors, trainable=False)
        self.target_critic_weights = StackedWeights(self.target_critics, trainable=False)
        self.actor_optim = adam(self._trained(pop.actor_weights), algo.actor_lr, pop.device)
        self.critic_optim = adam(self._trained(self.critic_weights), algo.critic_lr, pop.device)
        # detached views of the critics' weights (they follow the in-place optimiser steps):
        # the actor loss differentiates Q through the action only
        if self.stacked:
            self._frozen = {name: t.detach() for name, t in self.critic_weights.tensors.items()}
        else:
            self._frozen = [
                {name: p.detach() for name, p in c.module.named_parameters()} for c in pop.critics
            ]
        online = (pop.actor_weights, self.critic_weights)
        self._sources = [t.detach() for w in online for t in w.tensors.values()]
        self._targets = [
            t
            for w in (self.target_actor_weights, self.target_critic_weights)
            for t in w.tensors.values()
        ]

    def update_targets(self) -> None:
        """One ``foreach`` lerp over every member's stacked target tensors."""
        compat.lerp_(self._targets, self._sources, self.algo.tau)

    def _trained(self, weights: StackedWeights) -> list[torch.Tensor]:
        """What an optimiser steps: the stacked tensors (vmap) or the modules' parameters."""
        if self.stacked:
            return list(weights.tensors.values())
        return [p for m in weights.modules for p in m.parameters()]

    def _member_losses(self, i: int, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Member ``i``'s critic and actor losses (scalars) through its own modules."""
        pop = self.pop
        obs, action = batch["observation"][i], batch["action"][i]
        next_obs = batch[("next", "observation")][i]
        alive = 1.0 - batch[("next", "terminated")][i].float()
        with torch.no_grad():
            next_action = pop.act(i, next_obs, self.target_actors[i])
            next_q = self.target_critics[i](next_obs, next_action)
            target = batch[("next", "reward")][i] + self.algo.gamma * alive * next_q
        critic = pop.critics[i].module
        loss_value = (critic(obs, action) - target).square().mean()
        q_policy = functional_call(critic, self._frozen[i], (obs, pop.act(i, obs)))
        return loss_value, -q_policy.mean()

    def _stacked_losses(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Every member's critic and actor losses ``(N,)`` in one vmap call each."""
        pop, critic = self.pop, self.critic_weights
        obs, action = batch["observation"], batch["action"]
        next_obs = batch[("next", "observation")]
        alive = 1.0 - batch[("next", "terminated")].float()
        with torch.no_grad():
            next_action = pop.act_all(next_obs, self.target_actor_weights)
            next_q = self.target_critic_weights(next_obs, next_action)
            target = batch[("next", "reward")] + self.algo.gamma * alive * next_q
        loss_value = (critic(obs, action) - target).square().mean(dim=(1, 2))
        q_policy = critic(obs, pop.act_all(obs), params=self._frozen)
        return loss_value, -q_policy.mean(dim=(1, 2))

    def losses(self, batch: dict, with_actor: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """``(N,)`` critic and actor losses (DDPG updates the actor at every step); a failed
        member's are 0 under ``loop`` (not computed)."""
        pop = self.pop
        if self.stacked:
            return self._stacked_losses(batch)
        zero = torch.zeros((), device=pop.device)
        pairs = [
            self._member_losses(i, batch) if pop.alive[i] else (zero, zero) for i in range(pop.size)
        ]
        return torch.stack([c for c, _ in pairs]), torch.stack([a for _, a in pairs])

    def _optimised(self, weights: StackedWeights, i: int) -> tuple[list[torch.Tensor], int | None]:
        if self.stacked:
            return list(weights.tensors.values()), i
        return list(weights.modules[i].parameters()), None

    def state_dict(self, i: int) -> dict:
        pop = self.pop
        return {
            "critic": _owned(pop.critics[i].module.state_dict()),
            "target_actor": _owned(self.target_actors[i].state_dict()),
            "target_critic": _owned(self.target_critics[i].state_dict()),
            "actor_optim": optim_slice(self.actor_optim, *self._optimised(pop.actor_weights, i)),
            "critic_optim": optim_slice(
                self.critic_optim, *self._optimised(self.critic_weights, i)
            ),
        }

    def load_state_dict(self, i: int, state: dict) -> None:
        pop = self.pop
        pop.critics[i].module.load_state_dict(state["critic"])
        self.target_actors[i].load_state_dict(state["target_actor"])
        self.target_critics[i].load_state_dict(state["target_critic"])
        load_optim_slice(
            self.actor_optim, *self._optimised(pop.actor_weights, i), state["actor_optim"]
        )
        load_optim_slice(
            self.critic_optim, *self._optimised(self.critic_weights, i), state["critic_optim"]
        )
