"""What every learner shares: minibatches per member, the update loop with per-member failure,
Adam slices per member, and the soft target update."""

from __future__ import annotations

import torch

from pdrl.schema import AlgoConfig
from pdrl.train.components import Population
from pdrl.train.guards import Divergence, check_losses
from pdrl.train.timing import Timings

SAMPLE_CHUNK = 16  # minibatches per replay gather (see Learner.samples)


def optim_slice(
    optim: torch.optim.Optimizer, tensors: list[torch.Tensor], i: int | None
) -> list[dict[str, torch.Tensor]]:
    """One member's Adam state for its ``tensors``: one dict per tensor, copied. ``i``: the
    member's row when ``tensors`` are stacked over members (``step`` is shared), ``None`` when
    they are the member's own."""
    return [
        {
            k: (val if k == "step" or i is None else val[i]).detach().clone()
            for k, val in optim.state[t].items()
        }
        for t in tensors
    ]


def load_optim_slice(
    optim: torch.optim.Optimizer,
    tensors: list[torch.Tensor],
    i: int | None,
    state: list[dict[str, torch.Tensor]],
) -> None:
    """Put an :func:`optim_slice` back."""
    if len(state) != len(tensors):
        raise ValueError(f"optimiser state of {len(state)} tensors, expected {len(tensors)}")
    for t, entry in zip(tensors, state, strict=True):
        if not entry:
            continue
        if i is None:
            optim.state[t] = {k: val.to(t.device).clone() for k, val in entry.items()}
            continue
        slot = optim.state[t]
        for k, val in entry.items():
            if k == "step":
                slot[k] = val.to(t.device).clone()
            else:
                slot.setdefault(k, torch.zeros_like(t))[i].copy_(val)


def adam(tensors: list[torch.Tensor], lr: float, device: str) -> torch.optim.Adam:
    """One Adam over every member's ``tensors`` (fused where torch has the kernel): Adam is
    elementwise, so it equals one Adam per member."""
    fused = torch.device(device).type in ("cpu", "cuda")
    return torch.optim.Adam(tensors, lr=lr, fused=fused)


class Learner:
    """Gradient updates of every live member: sample -> losses + backward -> Adam -> targets.

    A subclass provides :meth:`losses` (per-member critic and actor losses ``(N,)``),
    :meth:`update_targets`, the optimisers ``actor_optim`` / ``critic_optim`` and
    ``policy_delay`` (critic updates per actor and target update; 1 = every update).
    The replay keeps the env's rewards; the losses see them times ``reward_scale`` (so ``Q``
    is in scaled units). ``timings`` accumulates seconds per phase.
    """

    policy_delay = 1
    actor_optim: torch.optim.Optimizer
    critic_optim: torch.optim.Optimizer

    def __init__(self, population: Population, algo: AlgoConfig) -> None:
        self.pop = population
        self.algo = algo
        self.updates = 0
        self.timings = Timings()

    # ------------------------------------------------------------------ to implement
    def losses(self, batch: dict, with_actor: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``(N,)`` critic losses and, if ``with_actor``, ``(N,)`` actor losses (a failed
        member's entries may be anything: the caller masks them)."""
        raise NotImplementedError

    def update_targets(self) -> None:
        """Soft-update every member's target networks by ``tau``."""
        raise NotImplementedError

    def state_dict(self, i: int) -> dict:
        """Member ``i``'s learner state (owned copies)."""
        raise NotImplementedError

    def load_state_dict(self, i: int, state: dict) -> None:
        raise NotImplementedError

    # ------------------------------------------------------------------ shared
    def samples(self, n: int):
        """Yield ``n`` minibatches ``{key: (N, B, ...)}``, drawn ``SAMPLE_CHUNK`` at a time,
        rewards scaled.

        The buffer does not change during an episode's updates, so drawing ``c`` batches of
        ``B`` i.i.d. indices at once is the same distribution as ``c`` separate draws.
        """
        pop, size, scale = self.pop, self.algo.batch_size, self.algo.reward_scale
        for first in range(0, n, SAMPLE_CHUNK):
            c = min(SAMPLE_CHUNK, n - first)
            big = pop.replay.sample(pop.generators, c * size)
            if scale != 1.0:
                big[("next", "reward")] = big[("next", "reward")] * scale
            for i in range(c):
                yield {key: val[:, i * size : (i + 1) * size] for key, val in big.items()}

    def update(self, n: int, episode: int) -> tuple[list[float | None], list[float | None]]:
        """Run ``n`` updates; return each member's mean critic and actor loss (``None`` for a
        member that is failed at the end).

        A member whose loss is non-finite is marked failed (message naming the loss, the
        episode and the update) before the optimiser step, and leaves the sum.
        """
        pop, timed = self.pop, self.timings.phase
        critic_sum = torch.zeros(pop.size, device=pop.device)
        actor_sum = torch.zeros(pop.size, device=pop.device)
        actor_updates = 0
        samples = self.samples(n)
        live = torch.tensor(pop.alive, device=pop.device)  # rebuilt only when a member fails
        for _ in range(n):
            with timed("sample"):
                batch = next(samples)
            if not any(pop.alive):
                break
            with_actor = self.updates % self.policy_delay == 0
            with timed("loss_backward"):
                values, actors = self.losses(batch, with_actor)
                per_member = values if actors is None else values + actors
                bad = live & ~torch.isfinite(per_member)
                if bool(bad.any()):
                    live = live & ~bad
                    self._fail(bad, values, actors, episode)
                self.critic_optim.zero_grad(set_to_none=True)
                self.actor_optim.zero_grad(set_to_none=True)
                if any(pop.alive):
                    torch.where(live, per_member, 0.0).sum().backward()
            with timed("optimizer"):
                self.critic_optim.step()
                if with_actor:
                    self.actor_optim.step()
            with timed("target_update"):
                if with_actor:
                    self.update_targets()
            self.updates += 1
            critic_sum += torch.where(live, values.detach(), 0.0)
            if actors is not None:
                actor_sum += torch.where(live, actors.detach(), 0.0)
                actor_updates += 1
        critic = (critic_sum * (1.0 / max(n, 1))).tolist()
        actor = (actor_sum * (1.0 / max(actor_updates, 1))).tolist()
        return (
            [c if pop.alive[i] else None for i, c in enumerate(critic)],
            [a if pop.alive[i] else None for i, a in enumerate(actor)],
        )

    def _fail(self, bad: torch.Tensor, values, actors, episode: int) -> None:
        for j in bad.nonzero().flatten().tolist():
            losses = {"critic loss": values[j]}
            if actors is not None:
                losses["actor loss"] = actors[j]
            try:
                check_losses(losses, episode, self.updates + 1)
            except Divergence as err:
                self.pop.fail(j, str(err))
