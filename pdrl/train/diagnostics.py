"""Spatial credit assignment of a critic, measured on the deterministic evaluation's states.

On both domains cooling pays where it is hot, so a critic that knows *which* actuator to use
has, at the policy's action, a gradient ``dQ/du_i`` that grows with ``-Tbar_i``, the negated
mean temperature of actuator ``i``'s region (more action where it is cold, less where it is
hot); a good policy's action ``u_i`` does the same (the proportional controller
``u_i = -gain * Tbar_i`` has correlation 1 until it saturates). Two numbers per evaluation:

- ``credit_corr``: mean over states of the Pearson correlation across actuators between
  ``dQ/du_i`` and ``-Tbar_i``;
- ``action_corr``: the same between ``u_i`` and ``-Tbar_i``.

Both lie in ``[-1, 1]``; a critic (policy) without spatial credit assignment, whose
``dQ/du_i`` (``u_i``) does not follow the region's temperature, sits near 0. A state where
either vector is constant across actuators (a saturated policy, a uniform field) has no
correlation and is left out of the mean; with no state left the value is NaN.

Where a policy's spatial pattern comes from (``python -m pdrl.evaluate RUN --structure``, not
logged in training), with ``u`` centred across actuators in every state:

- ``shared_share``: the share of its spatial variance that is one pattern common to every
  evaluation episode at that step (state-independent); 1 when every episode gets the same
  pattern, about ``1/E`` for ``E`` episodes with unrelated patterns;
- ``along_share``: the share along a given direction per state, e.g. ``-S_o``, PDE Model's
  disturbance, which a policy that cancels it follows.

A state-independent pattern heats or cools its own regions, so the temperature then follows
the action and ``action_corr`` turns negative although nothing in it reacts to the state.

:func:`credit_assignment` is the arithmetic on tensors; :func:`critic_action_gradient` and
:func:`credit_diagnostics` take the critic and the evaluation rollout. Nothing here draws
from a random number generator, and the critic's parameters get no gradient.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor

from pdrl.baselines import region_means

OBS_KEY = "observation"
ACTION_KEY = "action"
VALUE_KEY = "state_action_value"
DIAGNOSTIC_COLUMNS = ("credit_corr", "action_corr")
"""The ``metrics.csv`` columns written at each evaluation (empty elsewhere)."""
FLAT_RTOL = 1e-6
"""A vector counts as constant when its centred norm is at most ``FLAT_RTOL`` times its norm
(about 8 float32 rounding steps), so round-off in an exactly uniform vector is no signal."""


def rowwise_pearson(a: Tensor, b: Tensor, rtol: float = FLAT_RTOL) -> Tensor:
    """Pearson correlation of each row of ``a`` with the same row of ``b``.

    Args:
        a, b: ``(N, k)``, ``k >= 2`` entries per row (any float dtype; computed in float64).
        rtol: a row whose centred norm is ``<= rtol * ||row||`` counts as constant.
    Returns:
        ``(N,)`` float64 in ``[-1, 1]``; NaN for a row where ``a`` or ``b`` is constant.
    """
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"a and b must be (N, k) of one shape, got {a.shape} and {b.shape}")
    a, b = a.double(), b.double()
    ac, bc = a - a.mean(dim=1, keepdim=True), b - b.mean(dim=1, keepdim=True)
    na, nb = ac.norm(dim=1), bc.norm(dim=1)
    flat = (na <= rtol * a.norm(dim=1)) | (nb <= rtol * b.norm(dim=1))
    corr = (ac * bc).sum(dim=1) / (na * nb).clamp_min(torch.finfo(torch.float64).tiny)
    return torch.where(flat, torch.full_like(corr, math.nan), corr.clamp(-1.0, 1.0))


def nan_mean(values: Tensor) -> float:
    """Mean of the non-NaN entries of ``values`` (any shape); NaN if there is none."""
    kept = values[~torch.isnan(values)]
    return float(kept.mean()) if kept.numel() else math.nan


def credit_assignment(dq_du: Tensor, action: Tensor, region_temp: Tensor) -> dict[str, float]:
    """``credit_corr`` and ``action_corr`` (see the module docstring) of ``N`` states.

    Args:
        dq_du: ``(N, k)`` gradient of the critic w.r.t. the action, at ``action``.
        action: ``(N, k)`` the policy's action ``u`` in each state.
        region_temp: ``(N, k)`` ``Tbar_i``, each actuator region's mean temperature.
    Returns:
        ``{"credit_corr": float, "action_corr": float}``, each the mean over the states
        where both vectors vary across actuators, NaN when none does.
    """
    target = -region_temp
    return {
        "credit_corr": nan_mean(rowwise_pearson(dq_du, target)),
        "action_corr": nan_mean(rowwise_pearson(action, target)),
    }


def _centred(values: Tensor) -> Tensor:
    """``values`` (float64) minus its mean over the last dim."""
    values = values.double()
    return values - values.mean(dim=-1, keepdim=True)


def shared_share(action: Tensor) -> float:
    """Share of the actions' spatial variance common to all episodes, step by step.

    Args:
        action: ``(E, T, k)``, ``E >= 2`` episodes of ``T`` steps, ``k >= 2`` actuators.
    Returns:
        ``sum_t E * ||mean_e c[e, t]||^2 / sum_{e,t} ||c[e, t]||^2`` in ``[0, 1]`` with ``c`` the
        actions centred across actuators; NaN when no action varies across actuators.
    """
    if action.ndim != 3 or action.shape[0] < 2:
        raise ValueError(f"action must be (E >= 2, T, k), got {tuple(action.shape)}")
    centred = _centred(action)
    total = centred.square().sum()
    if total == 0:
        return math.nan
    shared = centred.mean(dim=0).square().sum() * action.shape[0]
    return float(shared / total)


def along_share(action: Tensor, direction: Tensor) -> float:
    """Share of the actions' spatial variance along ``direction``, state by state.

    Args:
        action: ``(..., k)``.
        direction: broadcastable to ``action``; each state's vector, centred across actuators,
            is the direction (its sign and length do not matter).
    Returns:
        ``sum (c . d)^2 / ||d||^2 / sum ||c||^2`` in ``[0, 1]`` over the states, ``c`` and ``d``
        centred; states where ``d`` is constant count with no share; NaN when no action varies.
    """
    centred = _centred(action)
    axis = _centred(direction).expand_as(centred)
    total = centred.square().sum()
    if total == 0:
        return math.nan
    norm2 = axis.square().sum(dim=-1)
    along = (centred * axis).sum(dim=-1).square() / norm2.clamp_min(torch.finfo(torch.float64).tiny)
    return float(torch.where(norm2 > 0, along, 0.0).sum() / total)


def critic_action_gradient(critic: TensorDictModuleBase, states: TensorDictBase) -> Tensor:
    """``dQ/du`` ``(N, k)`` of ``critic`` at the ``"action"`` of each of ``N`` states.

    ``states``: a flat TensorDict (batch ``(N,)``) holding the critic's in_keys
    (``"observation"`` ``(N, H, W)``, ``"action"`` ``(N, k)``, and ``"action_descriptors"``
    when the critic reads them); ``critic`` writes ``"state_action_value"`` ``(N, 1)``. Each
    state's value depends on its own action only, so the gradient of the sum is the per-state
    gradient. Only the action is differentiated: no parameter ``.grad`` is touched.
    """
    keys = [k for k in critic.in_keys if k in states.keys(True)]
    inputs = states.select(*keys)
    action = inputs.get(ACTION_KEY).detach().clone().requires_grad_(True)
    inputs.set(ACTION_KEY, action)
    with torch.enable_grad():
        value = critic(inputs).get(VALUE_KEY)
        (grad,) = torch.autograd.grad(value.sum(), action)
    return grad


def credit_diagnostics(
    critic: TensorDictModuleBase, rollout: TensorDictBase, labels: Tensor, k: int
) -> dict[str, float]:
    """``credit_corr`` and ``action_corr`` on every state of an evaluation ``rollout``.

    Args:
        critic: ``Q(x, u)`` as above.
        rollout: the deterministic rollout (batch ``(E, T)`` or any shape), with
            ``"observation"`` ``(..., H, W)`` and the policy's ``"action"`` ``(..., k)``.
        labels: ``(H*W,)`` (or ``(H, W)``) actuator region of each grid cell, in ``[0, k)``.
        k: number of actuators.
    """
    states = rollout.exclude("next").reshape(-1)
    obs, action = states.get(OBS_KEY), states.get(ACTION_KEY).detach()
    region_temp = region_means(obs.detach(), labels.flatten().to(obs.device), k)
    dq_du = critic_action_gradient(critic, states)
    return credit_assignment(dq_du, action, region_temp)
