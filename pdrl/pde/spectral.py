"""Exact eigen-decomposition of the 1-D discrete Laplacians built by :mod:`pdrl.pde.stencil`.

With ``n`` cells of size ``d`` and cell centres ``x_i = (i + 1/2) d`` the 1-D operator
``(T[i-1] - 2 T[i] + T[i+1]) / d^2`` with ghost cells ``T[-1] = g T[0]``, ``T[n] = g T[n-1]``
has the orthonormal eigenvectors and eigenvalues (``m`` indexes the mode):

- Dirichlet (``g = -1``, DST-II): ``v_m[i] ∝ sin(pi k x_i / L)``, ``k = m + 1 = 1..n``;
- Neumann (``g = +1``, DCT-II): ``v_m[i] ∝ cos(pi k x_i / L)``, ``k = m = 0..n-1``;

both with ``lambda_k = -(4 / d^2) sin^2(pi k / (2 n))``.  The eigenvectors are the continuous
eigenfunctions sampled at the cell centres, so the only discretisation error of a pure mode is
``lambda_k - (-(pi k / L)^2) = O(d^2)``.  The 2-D operator is the Kronecker sum, so its
eigenvectors are outer products and its eigenvalues are ``lambda_y[p] + lambda_x[q]``.
"""

from __future__ import annotations

import math

import torch

from pdrl.pde.stencil import BOUNDARY_CONDITIONS
from pdrl.validation import check_choice


def laplacian_eigenbasis_1d(n: int, d: float, bc: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Orthonormal eigenvectors ``V (n, n)`` (columns = modes) and eigenvalues ``(n,)``, float64.

    ``V @ diag(lam) @ V.T`` is the 1-D discrete Laplacian with the ghost cells of ``bc``.
    """
    check_choice("bc", bc, BOUNDARY_CONDITIONS)
    centres = torch.arange(n, dtype=torch.float64) + 0.5
    k = torch.arange(n, dtype=torch.float64) + (1.0 if bc == "dirichlet" else 0.0)
    phase = math.pi * centres[:, None] * k[None, :] / n
    basis = torch.sin(phase) if bc == "dirichlet" else torch.cos(phase)
    basis = basis / basis.norm(dim=0, keepdim=True)
    eigenvalues = -(4.0 / d**2) * torch.sin(math.pi * k / (2 * n)) ** 2
    return basis, eigenvalues


def phi1(z: torch.Tensor) -> torch.Tensor:
    """``phi1(z) = (exp(z) - 1) / z`` with ``phi1(0) = 1`` (accurate for small ``|z|``)."""
    zero = z == 0
    safe = torch.where(zero, torch.ones_like(z), z)
    return torch.where(zero, torch.ones_like(z), torch.expm1(safe) / safe)


def drop_negligible(matrix: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """Zero the entries below ``eps(dtype)^2 * max|matrix|`` (far below ``dtype``'s rounding).

    Decayed bases ``V diag(exp(t lam))`` of stiff modes fall into the subnormal range; products
    with subnormals are processed tens of times slower by x86 CPUs.
    """
    cutoff = torch.finfo(dtype).eps ** 2 * matrix.abs().max()
    return torch.where(matrix.abs() < cutoff, torch.zeros_like(matrix), matrix)
