"""Exploration noise: annealing schedule, scale relative to the action box, clipping, OU, and
each member of a population drawing from its own generator only."""

from __future__ import annotations

import math

import pytest
import torch
from agent_helpers import noise_config

from pdrl.agents import PopulationNoise
from pdrl.schema import ConfigError


def _gens(*seeds: int) -> list[torch.Generator]:
    return [torch.Generator().manual_seed(s) for s in seeds]


def _bounds(low: float, high: float, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    return torch.full((k,), low), torch.full((k,), high)


def test_gaussian_noise_scale_anneal_and_clip():
    cfg = noise_config(kind="gaussian", sigma_init=0.4, sigma_end=0.1, anneal_episodes=3)
    noise = PopulationNoise(cfg, 10, *_bounds(-0.5, 0, 8))  # anneals over 3 x 10 frames
    out = noise(torch.full((1, 4000, 8), -0.25), _gens(0))  # half-range 0.25
    assert bool(((out >= -0.5) & (out <= 0.0)).all())
    assert abs(float(out.std()) - 0.4 * 0.25) < 0.005  # sigma in units of the half-range
    assert noise.sigma == pytest.approx(0.4)
    noise.step(15)
    assert noise.sigma == pytest.approx(0.25, abs=1e-6)
    noise.step(100)
    assert noise.sigma == pytest.approx(0.1, abs=1e-6)
    restored = PopulationNoise(noise.cfg, 10, *_bounds(-0.5, 0, 8))
    restored.load_state_dict(noise.state_dict())
    assert restored.sigma == noise.sigma


def test_each_member_draws_from_its_own_generator_only():
    cfg = noise_config(kind="gaussian", sigma_init=0.5, sigma_end=0.5)
    noise = PopulationNoise(cfg, 50, *_bounds(-1, 1, 5))
    action = torch.zeros(3, 2, 5)
    together = noise(action, _gens(10, 11, 12))
    alone = noise(action[1:2], _gens(11))
    assert torch.equal(together[1], alone[0])
    other = noise(action, _gens(99, 11, 12))  # member 0 reseeded: members 1 and 2 unchanged
    assert not torch.equal(other[0], together[0])
    assert torch.equal(other[1:], together[1:])


def test_ou_noise_is_correlated_in_time_and_restarts_each_episode():
    cfg = noise_config(kind="ou", sigma_init=1.0, sigma_end=1.0, anneal_episodes=1, ou_dt=0.05)
    noise = PopulationNoise(cfg, 1, *_bounds(-1, 1, 8))
    gens = _gens(0)
    steps = []
    for t in range(6):
        if t in (0, 5):  # episodes start at t=0 and 5
            noise.start_episode()
        steps.append(noise(torch.zeros(1, 2000, 8), gens))
    corr = torch.corrcoef(torch.stack([steps[3].flatten(), steps[4].flatten()]))[0, 1]
    assert corr > 0.5  # consecutive OU samples are strongly correlated
    assert float(steps[5].std()) < 0.7 * float(steps[4].std())  # the process restarted at 0


def test_unknown_noise_kind_is_rejected():
    with pytest.raises(ValueError, match="noise.kind='uniform'"):
        PopulationNoise(noise_config(kind="uniform"), 50, *_bounds(-1, 1, 2))


def test_spatially_correlated_noise_keeps_the_scale_and_correlates_neighbours():
    centres = torch.tensor([[0.1, 0.5], [0.2, 0.5], [0.9, 0.5]])  # two close, one far
    cfg = noise_config(
        kind="gaussian", sigma_init=0.2, sigma_end=0.2, anneal_episodes=1, correlation_length=0.1
    )
    noise = PopulationNoise(cfg, 1, *_bounds(-1, 1, 3), centres=centres)
    out = noise(torch.zeros(1, 20000, 3), _gens(0))[0]
    std = out.std(dim=0)
    torch.testing.assert_close(std, torch.full((3,), 0.2), atol=0.006, rtol=0)
    corr = torch.corrcoef(out.T)
    expected_near = math.exp(-(0.1**2) / (2 * 0.1**2))  # exp(-1/2)
    assert abs(float(corr[0, 1]) - expected_near) < 0.03
    assert abs(float(corr[0, 2])) < 0.03  # 0.8 apart: exp(-32), independent


def test_correlated_noise_needs_gaussian_and_centres():
    # the config refuses correlated OU noise before any noise is built
    with pytest.raises(ConfigError, match="algo.noise.correlation_length=0.1 is invalid with"):
        noise_config(kind="ou", correlation_length=0.1)
    with pytest.raises(ValueError, match="the actuator centres"):
        PopulationNoise(noise_config(correlation_length=0.1), 50, *_bounds(-1, 1, 2))


def test_noise_config_rejects_a_sigma_end_above_sigma_init():
    with pytest.raises(ValueError, match=r"algo.noise.sigma_end=0.6 is invalid.*<= 0.5"):
        noise_config(sigma_init=0.5, sigma_end=0.6)
