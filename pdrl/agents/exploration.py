"""Annealed exploration noise for a seed population, each member drawing from its own RNG."""

from __future__ import annotations

import math

import torch

from pdrl.names import NOISE_KINDS
from pdrl.schema import NoiseConfig


def correlation_factor(centres: torch.Tensor, length: float) -> torch.Tensor:
    """``M`` ``(k, k)`` such that ``eps @ M`` (``eps ~ N(0, I_k)``) has unit variance per
    actuator and correlation ``exp(-|c_i - c_j|^2 / (2 l^2))`` (``M = L^T``, ``L`` the
    row-normalised Cholesky factor of that matrix over the centres ``c`` ``(k, 2)``)."""
    c = torch.as_tensor(centres, dtype=torch.float64)
    corr = torch.exp(-torch.cdist(c, c).square() / (2.0 * length**2))
    factor = torch.linalg.cholesky(corr + 1e-6 * torch.eye(len(c), dtype=torch.float64))
    factor = factor / factor.norm(dim=1, keepdim=True)
    return factor.T.to(torch.float32).contiguous()


class PopulationNoise:
    """The noise of ``N`` members x ``E`` envs: ``(N, E, k)`` actions in, noisy actions out.

    In units of the action half-range ``(high - low) / 2``. ``sigma`` falls linearly from
    ``sigma_init`` to ``sigma_end`` over ``anneal_episodes * frames_per_episode`` env frames,
    then stays. ``gaussian``: i.i.d. ``N(0, (sigma * half_range)^2)`` per action dim and step.
    ``ou``: ``sigma`` times an Ornstein-Uhlenbeck process (``ou_theta``, ``ou_dt``, diffusion
    ``half_range``) that restarts at each episode. ``correlation_length`` (Gaussian only;
    normalised length, 0 = i.i.d.): the noise of actuators ``i, j`` has correlation
    ``exp(-|c_i - c_j|^2 / (2 l^2))`` over their ``centres`` ``c``, so it does not average out
    over space. The noisy action is clipped to the bounds.

    Member ``i``'s noise is drawn from ``generators[i]`` only, so it does not depend on the
    other members. The schedule (``step``) is shared: every member has trained the same number
    of frames. State for a checkpoint: :meth:`state_dict` (the annealed frames; the OU process
    restarts each episode, and checkpoints fall between episodes).
    """

    def __init__(
        self,
        noise: NoiseConfig,
        frames_per_episode: int,
        low: torch.Tensor,
        high: torch.Tensor,
        centres: torch.Tensor | None = None,
    ) -> None:
        if noise.kind not in NOISE_KINDS:
            raise ValueError(f"noise.kind={noise.kind!r} is not one of {NOISE_KINDS}")
        self.cfg = noise
        self.low, self.high = low, high
        self.half_range = float(((high - low) / 2).max())
        self.anneal_frames = max(1, noise.anneal_episodes * int(frames_per_episode))
        self.frames = 0
        self.mixing = None
        if noise.correlation_length > 0:
            if noise.kind != "gaussian" or centres is None:
                raise ValueError(
                    f"noise.correlation_length={noise.correlation_length!r} needs noise.kind="
                    f"'gaussian' and the actuator centres, got kind={noise.kind!r}"
                )
            self.mixing = correlation_factor(centres, noise.correlation_length).to(low.device)
        self._ou: torch.Tensor | None = None

    @property
    def sigma(self) -> float:
        """The current scale (``sigma`` of the Gaussian, the OU process's multiplier)."""
        cfg = self.cfg
        drop = self.frames * (cfg.sigma_init - cfg.sigma_end) / self.anneal_frames
        return max(cfg.sigma_end, cfg.sigma_init - drop)

    def step(self, frames: int) -> None:
        """Anneal by ``frames`` env frames."""
        self.frames += int(frames)

    def start_episode(self) -> None:
        """Restart the OU process (every env starts an episode)."""
        self._ou = None

    def __call__(self, action: torch.Tensor, generators: list[torch.Generator]) -> torch.Tensor:
        """``action`` ``(N, E, k)`` -> noisy action clipped to the bounds, same shape."""
        shape = action.shape[1:]
        eps = torch.stack(
            [torch.randn(shape, generator=g, device=action.device) for g in generators]
        )
        if self.cfg.kind == "ou":
            x = torch.zeros_like(action) if self._ou is None else self._ou
            dt = self.cfg.ou_dt
            x = x - self.cfg.ou_theta * x * dt + self.half_range * math.sqrt(dt) * eps
            self._ou = x
            noise = self.sigma * x
        else:
            if self.mixing is not None:
                eps = eps @ self.mixing
            noise = (self.sigma * self.half_range) * eps
        return torch.maximum(torch.minimum(action + noise, self.high), self.low)

    def state_dict(self) -> dict[str, int]:
        return {"frames": self.frames}

    def load_state_dict(self, state: dict[str, int]) -> None:
        self.frames = int(state["frames"])
