"""Exploration noise: annealing schedule, scale relative to the action box, clipping, OU."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from pdrl.agents import NoiseConfig, make_exploration, noise_sigma


def _action_td(value: float, n: int = 4000, k: int = 8) -> TensorDict:
    return TensorDict({"action": torch.full((n, k), value)}, [n])


def test_gaussian_noise_scale_anneal_and_clip():
    spec = Bounded(-0.5, 0.0, shape=(8,))  # half-range 0.25
    noise = make_exploration(NoiseConfig("gaussian", 0.4, 0.1, anneal_frames=30), spec)
    torch.manual_seed(0)
    with set_exploration_type(ExplorationType.RANDOM):
        out = noise(_action_td(-0.25))["action"]
    assert bool(((out >= -0.5) & (out <= 0.0)).all())
    assert abs(float(out.std()) - 0.4 * 0.25) < 0.005  # sigma in units of the half-range
    assert noise_sigma(noise) == pytest.approx(0.4)
    noise.step(15)
    assert noise_sigma(noise) == pytest.approx(0.25, abs=1e-6)
    noise.step(100)
    assert noise_sigma(noise) == pytest.approx(0.1, abs=1e-6)


def test_noise_is_off_in_deterministic_mode():
    spec = Bounded(-1.0, 1.0, shape=(8,))
    noise = make_exploration(NoiseConfig("gaussian", 0.5, 0.5, anneal_frames=1), spec)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = noise(_action_td(0.3, n=10))["action"]
    assert torch.equal(out, torch.full((10, 8), 0.3))


def test_ou_noise_is_correlated_in_time_and_restarts_with_is_init():
    spec = Bounded(-1.0, 1.0, shape=(8,))
    noise = make_exploration(NoiseConfig("ou", 1.0, 1.0, anneal_frames=1, ou_dt=0.05), spec)
    torch.manual_seed(0)
    td = TensorDict({"action": torch.zeros(2000, 8)}, [2000])
    steps = []
    with set_exploration_type(ExplorationType.RANDOM):
        for t in range(6):
            td["action"] = torch.zeros(2000, 8)
            td["is_init"] = torch.full((2000, 1), t in (0, 5))  # episodes start at t=0 and 5
            td = noise(td)
            steps.append(td["action"].clone())
    corr = torch.corrcoef(torch.stack([steps[3].flatten(), steps[4].flatten()]))[0, 1]
    assert corr > 0.5  # consecutive OU samples are strongly correlated
    assert float(steps[5].std()) < 0.7 * float(steps[4].std())  # the process restarted at 0


def test_unknown_noise_kind_is_rejected():
    with pytest.raises(ValueError, match="noise.kind='uniform'"):
        make_exploration(NoiseConfig("uniform"), Bounded(-1.0, 1.0, shape=(2,)))


def test_spatially_correlated_noise_keeps_the_scale_and_correlates_neighbours():
    centres = torch.tensor([[0.1, 0.5], [0.2, 0.5], [0.9, 0.5]])  # two close, one far
    spec = Bounded(-1.0, 1.0, shape=(3,))
    cfg = NoiseConfig("gaussian", 0.2, 0.2, anneal_frames=1, correlation_length=0.1)
    noise = make_exploration(cfg, spec, centres=centres)
    torch.manual_seed(0)
    with set_exploration_type(ExplorationType.RANDOM):
        out = noise(TensorDict({"action": torch.zeros(20000, 3)}, [20000]))["action"]
    std = out.std(dim=0)
    torch.testing.assert_close(std, torch.full((3,), 0.2), atol=0.006, rtol=0)
    corr = torch.corrcoef(out.T)
    expected_near = math.exp(-(0.1**2) / (2 * 0.1**2))  # exp(-1/2)
    assert abs(float(corr[0, 1]) - expected_near) < 0.03
    assert abs(float(corr[0, 2])) < 0.03  # 0.8 apart: exp(-32), independent
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        still = noise(TensorDict({"action": torch.zeros(4, 3)}, [4]))["action"]
    assert torch.equal(still, torch.zeros(4, 3))


def test_correlated_noise_needs_gaussian_and_centres():
    spec = Bounded(-1.0, 1.0, shape=(2,))
    with pytest.raises(ValueError, match="correlation_length=0.1 needs noise.kind='gaussian'"):
        make_exploration(NoiseConfig("ou", correlation_length=0.1), spec, torch.rand(2, 2))
    with pytest.raises(ValueError, match="the actuator centres"):
        make_exploration(NoiseConfig("gaussian", correlation_length=0.1), spec)
