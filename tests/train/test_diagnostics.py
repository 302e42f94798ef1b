"""The credit-assignment diagnostic on hand-built critics whose dQ/du is known in closed form,
and the shares of an action pattern on actions built from known parts.

Expected values are computed here with numpy (region means from explicit cell masks,
correlations with ``np.corrcoef``), independently of ``pdrl.baselines.region_means`` and of
the correlation code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from pdrl.train.diagnostics import (
    along_share,
    credit_assignment,
    credit_diagnostics,
    critic_action_gradient,
    rowwise_pearson,
    shared_share,
)

# a 4x4 grid split into k = 4 regions of uneven sizes (2, 6, 4 and 4 cells)
LABELS = torch.tensor([[0, 0, 1, 1], [1, 1, 1, 1], [2, 2, 3, 3], [2, 2, 3, 3]])
K = 4


def region_means_by_hand(obs: np.ndarray, labels: np.ndarray, k: int) -> np.ndarray:
    """(N, H, W) -> (N, k), one explicit mask per region."""
    return np.stack([obs[:, labels == i].mean(axis=1) for i in range(k)], axis=1)


class BilinearCritic(nn.Module):
    """``Q(x, u) = sign * sum_i u_i * Tbar_i(x) + 7``, so ``dQ/du_i = sign * Tbar_i``.

    A learnable weight (unused in Q's gradient w.r.t. u) checks that no parameter gets a
    ``.grad``."""

    def __init__(self, labels: torch.Tensor, k: int, sign: float) -> None:
        super().__init__()
        onehot = nn.functional.one_hot(labels.flatten(), k).double()
        self.register_buffer("mean_op", onehot / onehot.sum(0))
        self.sign = sign
        self.offset = nn.Parameter(torch.tensor(7.0, dtype=torch.float64))

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        tbar = observation.flatten(-2) @ self.mean_op
        return (self.sign * (action * tbar).sum(-1) + self.offset).unsqueeze(-1)


class QuadraticCritic(nn.Module):
    """``Q(x, u) = -0.5 * sum_i (u_i - c_i)^2 * (1 + Tbar_i^2)`` with fixed ``c``:
    ``dQ/du_i = (c_i - u_i) * (1 + Tbar_i^2)``."""

    def __init__(self, labels: torch.Tensor, k: int, c: torch.Tensor) -> None:
        super().__init__()
        onehot = nn.functional.one_hot(labels.flatten(), k).double()
        self.register_buffer("mean_op", onehot / onehot.sum(0))
        self.register_buffer("c", c.double())

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        tbar = observation.flatten(-2) @ self.mean_op
        return (-0.5 * ((action - self.c) ** 2 * (1 + tbar**2)).sum(-1)).unsqueeze(-1)


def as_critic(net: nn.Module) -> TensorDictModule:
    return TensorDictModule(net, in_keys=["observation", "action"], out_keys=["state_action_value"])


def rollout_of(obs: torch.Tensor, action: torch.Tensor) -> TensorDict:
    """A rollout-shaped TensorDict, batch (E, T), with a "next" entry and descriptors."""
    e, t = obs.shape[:2]
    return TensorDict(
        {
            "observation": obs,
            "action": action,
            "action_descriptors": torch.rand(e, t, K, 2, dtype=torch.float64),
            "next": {"observation": obs + 1.0, "reward": torch.zeros(e, t, 1)},
        },
        batch_size=[e, t],
    )


def np_corr(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a, b)[0, 1])


@pytest.fixture
def states():
    gen = torch.Generator().manual_seed(0)
    obs = torch.rand(2, 3, 4, 4, generator=gen, dtype=torch.float64) * 2 - 0.5
    action = torch.rand(2, 3, K, generator=gen, dtype=torch.float64) * 2 - 1
    return obs, action


@pytest.mark.parametrize(("sign", "expected"), [(-1.0, 1.0), (1.0, -1.0)])
def test_bilinear_critic_gradient_is_minus_or_plus_region_means(states, sign, expected):
    obs, action = states
    critic = as_critic(BilinearCritic(LABELS, K, sign))
    rollout = rollout_of(obs, action)
    rng_before = torch.get_rng_state()
    out = credit_diagnostics(critic, rollout, LABELS.flatten(), K)
    assert torch.equal(torch.get_rng_state(), rng_before)  # no global RNG drawn
    assert critic.module.offset.grad is None  # only the action was differentiated
    assert out["credit_corr"] == pytest.approx(expected, abs=1e-12)

    tbar = region_means_by_hand(obs.reshape(-1, 4, 4).numpy(), LABELS.numpy(), K)
    u = action.reshape(-1, K).numpy()
    want = np.mean([np_corr(u[n], -tbar[n]) for n in range(len(u))])
    assert out["action_corr"] == pytest.approx(want, abs=1e-12)

    grad = critic_action_gradient(critic, rollout.exclude("next").reshape(-1))
    np.testing.assert_allclose(grad.numpy(), sign * tbar, atol=1e-12)


def test_quadratic_critic_matches_numpy_correlations(states):
    obs, action = states
    c = torch.tensor([0.3, -0.2, 0.9, -0.7])
    critic = as_critic(QuadraticCritic(LABELS, K, c))
    out = credit_diagnostics(critic, rollout_of(obs, action), LABELS, K)  # (H, W) labels too

    tbar = region_means_by_hand(obs.reshape(-1, 4, 4).numpy(), LABELS.numpy(), K)
    u = action.reshape(-1, K).numpy()
    dq = (c.numpy() - u) * (1 + tbar**2)
    want = np.mean([np_corr(dq[n], -tbar[n]) for n in range(len(u))])
    assert out["credit_corr"] == pytest.approx(want, abs=1e-12)
    assert -1 < out["credit_corr"] < 1


def test_states_with_a_constant_vector_are_skipped_and_all_skipped_is_nan():
    tbar = torch.tensor([[1.0, 2.0, 3.0, 4.0], [5.0, 5.0, 5.0, 5.0], [4.0, 1.0, 2.0, 3.0]])
    dq = torch.tensor([[-1.0, -2.0, -3.0, -4.0], [1.0, 2.0, 3.0, 4.0], [0.0, 3.0, 2.0, 1.0]])
    # state 0: dq = -tbar (corr 1); state 1: uniform field (skipped); state 2: corr 1
    constant_u = torch.full((3, 4), -0.5)
    out = credit_assignment(dq, constant_u, tbar)
    assert out["credit_corr"] == pytest.approx(1.0)
    assert math.isnan(out["action_corr"])  # every state has a constant action

    u = torch.tensor([[0.0, 1.0, 0.0, 1.0], [1.0, 0.0, 1.0, 0.0], [-0.5, -0.5, -0.5, -0.5]])
    out = credit_assignment(dq, u, tbar)
    assert out["action_corr"] == pytest.approx(np_corr(u[0].numpy(), -tbar[0].numpy()))

    # round-off around a constant (float32 sums of equal cells) counts as constant
    wobble = torch.tensor([[0.1, 0.1 + 1e-9, 0.1, 0.1 - 1e-9]])
    assert torch.isnan(rowwise_pearson(wobble, torch.tensor([[1.0, 2.0, 3.0, 4.0]]))).all()


def test_rowwise_pearson_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="one shape"):
        rowwise_pearson(torch.zeros(2, 3), torch.zeros(2, 4))


def _orthonormal_centred(n: int, k: int, seed: int) -> np.ndarray:
    """``n`` orthonormal vectors of length ``k``, each with zero mean (so centring keeps them)."""
    rng = np.random.default_rng(seed)
    basis = np.linalg.qr(np.column_stack([np.ones(k), rng.normal(size=(k, n))]))[0]
    return basis[:, 1:].T


def test_shared_share_splits_a_common_pattern_from_per_episode_parts():
    e, t, k = 4, 3, 9
    vecs = _orthonormal_centred(e + 1, k, seed=0)
    common, own = vecs[0], vecs[1:]  # own[i] is episode i's, orthogonal to common and the rest
    a, b = 2.0, 0.5
    action = np.stack([[a * common + b * own[i] + 7.0 for _ in range(t)] for i in range(e)])
    # per state ||c||^2 = a^2 + b^2; the episode mean is a*common + b*mean(own)
    shared = e * (a**2 + b**2 / e)
    expected = shared / (e * (a**2 + b**2))
    assert shared_share(torch.tensor(action)) == pytest.approx(expected, rel=1e-12)
    assert shared_share(torch.tensor(np.stack([[common] * t] * e))) == pytest.approx(1.0)
    assert math.isnan(shared_share(torch.full((e, t, k), 3.0)))  # no spatial variation at all
    with pytest.raises(ValueError, match="E >= 2"):
        shared_share(torch.zeros(1, t, k))


def test_along_share_is_the_squared_cosine_weighted_by_variance():
    k = 8
    d1, d2, w = _orthonormal_centred(3, k, seed=1)
    # state 0: -3 d1 + 4 w (share 9/25 along d1); state 1: exactly along d2 (share 1)
    action = torch.tensor(np.stack([-3 * d1 + 4 * w, 2 * d2]) + 1.5)
    direction = torch.tensor(np.stack([10 * d1 - 4.0, -d2]))  # sign, length, offset do not matter
    expected = (9.0 + 4.0) / (25.0 + 4.0)
    assert along_share(action, direction) == pytest.approx(expected, rel=1e-12)
    flat = torch.tensor(np.stack([np.full(k, 2.0), -d2]))  # a constant direction has no share
    assert along_share(action, flat) == pytest.approx(4.0 / 29.0, rel=1e-12)
    assert math.isnan(along_share(torch.ones(2, k), direction))
