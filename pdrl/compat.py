"""Every private API of torch / tensordict / TorchRL that pdrl uses, wrapped in one place.

A private API may change or vanish in any release; ``tests/test_compat.py`` pins the behaviour
each wrapper relies on, so an upgrade that breaks one fails there, by name, and not deep in a
rollout. Each wrapper falls back to the public equivalent where one exists.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict
from torch import Tensor

# TensorDict._new_unsafe: the constructor without the per-entry batch-size / device checks
_new_unsafe = getattr(TensorDict, "_new_unsafe", TensorDict)
# torch._foreach_lerp_: Tensor.lerp_ over lists of tensors in one multi-tensor kernel
_foreach_lerp_ = getattr(torch, "_foreach_lerp_", None)


def new_tensordict(
    source: dict[str, Tensor], batch_size: torch.Size | Sequence[int], device: torch.device
) -> TensorDict:
    """``TensorDict(source, batch_size=batch_size, device=device)`` without its checks.

    Private API: ``TensorDict._new_unsafe`` (the public, checked constructor if a release
    drops it). The caller guarantees what the checks would verify: every value of ``source``
    already lies on ``device`` and its shape starts with ``batch_size``.
    """
    return _new_unsafe(source, batch_size=batch_size, device=device)


def lerp_(targets: Sequence[Tensor], sources: Sequence[Tensor], weight: float) -> None:
    """In place, for every pair: ``target += weight * (source - target)`` (Polyak averaging of
    target networks, ``weight = tau``), in one fused multi-tensor kernel.

    Private API: ``torch._foreach_lerp_`` (a loop of the public ``Tensor.lerp_`` if a release
    drops it). ``targets`` and ``sources`` are equally long lists of tensors of equal shapes,
    pairwise on one device and dtype.
    """
    if _foreach_lerp_ is None:
        for target, source in zip(targets, sources, strict=True):
            target.lerp_(source, weight)
    else:
        _foreach_lerp_(targets, sources, weight)
