"""Actuator layouts (action descriptors ``C`` + partition ``A_1..A_k``) and adapters ``I(C, u)``.

Paper section 3. Coordinates are normalised to the unit square ``[0, 1]^2``: ``x`` runs along
the grid's columns (``W``), ``y`` along its rows (``H``); cell ``(i, j)`` of an ``H x W`` grid has
its centre at ``((j + 0.5) / W, (i + 0.5) / H)``, the same convention as ``pdrl.pde.Grid``.

A :class:`Layout` holds the descriptors ``C`` (``(k, 2)``, the normalised actuator centres) and
``labels`` (``(H, W)``), the index of the region each grid cell belongs to. Builders:

- :func:`grid_layout` (``rows x cols`` rectangles; each cell joins the rectangle that contains
  its centre, so uneven splits such as 50 cells into 20 columns are exact),
- :func:`layout_for` (named paper layouts, else the most-square factorisation of ``k``),
- :func:`voronoi_layout` (arbitrary user centres; each cell joins the nearest centre).

Adapters turn action scalars ``u`` (``(..., k)``) into a source field (``(..., H, W)``) through a
``(k, H*W)`` weight matrix: :class:`PartitionAdapter` (eq. 4, indicator weights, the paper's
choice) and :class:`GaussianAdapter` (eq. 3, Gaussian RBF weights). :func:`make_adapter` builds
one by name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from pdrl.validation import check_choice, check_int, check_number, check_shape

#: Named layouts ``k -> (rows, cols)`` for every action dimension in the paper.
#: PDE Model (Fig. 1): ``d x d`` with the action grid equal to the ``d x d`` state grid.
#: Heat Invader (Fig. 2): 5x5, 5x10, 10x10, 10x20 air conditioners on the 50 x 50 floor.
PAPER_LAYOUTS: dict[int, tuple[int, int]] = {
    25: (5, 5),
    36: (6, 6),
    50: (5, 10),
    100: (10, 10),
    200: (10, 20),
    256: (16, 16),
}

ADAPTERS = ("partition", "gaussian")


def pixel_centres(grid_shape: tuple[int, int]) -> Tensor:
    """Cell centres of an ``H x W`` grid in normalised coordinates (the unit square whatever the
    grid's physical size), ``(H, W, 2)`` float64, ``[..., 0] = x``."""
    h, w = check_shape("grid_shape", grid_shape, 2)
    y = (torch.arange(h, dtype=torch.float64) + 0.5) / h
    x = (torch.arange(w, dtype=torch.float64) + 0.5) / w
    yy, xx = torch.meshgrid(y, x, indexing="ij")
    return torch.stack([xx, yy], dim=-1)


@dataclass(frozen=True, eq=False)
class Layout:
    """``k`` actuators on an ``H x W`` grid.

    Attributes:
        centres: ``(k, 2)`` float32 action descriptors, normalised ``(x, y)`` in ``[0, 1]^2``.
        labels: ``(H, W)`` int64, ``labels[i, j]`` = region of cell ``(i, j)``, in ``[0, k)``.
        name: human-readable tag, e.g. ``"grid 10x20"`` or ``"voronoi"``.

    Every region must contain at least one cell (an empty region would be an actuator that
    acts nowhere); a layout with empty regions raises ``ValueError``.
    """

    centres: Tensor
    labels: Tensor
    name: str = "custom"

    def __post_init__(self) -> None:
        centres = torch.as_tensor(self.centres, dtype=torch.float32).detach().cpu()
        labels = torch.as_tensor(self.labels).detach().cpu()
        if centres.ndim != 2 or centres.shape[-1] != 2 or centres.shape[0] < 1:
            raise ValueError(f"centres must have shape (k, 2), k >= 1, got {tuple(centres.shape)}")
        if not torch.isfinite(centres).all() or centres.min() < 0 or centres.max() > 1:
            raise ValueError("centres must be finite and lie in the unit square [0, 1]^2")
        if labels.ndim != 2 or labels.dtype not in (torch.int32, torch.int64):
            raise ValueError(
                f"labels must be an (H, W) integer tensor, got {labels.dtype} {tuple(labels.shape)}"
            )
        k = centres.shape[0]
        labels = labels.long()
        if labels.min() < 0 or labels.max() >= k:
            raise ValueError(f"labels must lie in [0, {k}), got [{labels.min()}, {labels.max()}]")
        sizes = torch.bincount(labels.flatten(), minlength=k)
        empty = (sizes == 0).nonzero().flatten().tolist()
        if empty:
            raise ValueError(
                f"layout {self.name!r} has {len(empty)} empty region(s) (actuators {empty[:10]}"
                f"{'...' if len(empty) > 10 else ''}) on a {tuple(labels.shape)} grid; every "
                "actuator region must contain at least one grid cell centre"
            )
        object.__setattr__(self, "centres", centres)
        object.__setattr__(self, "labels", labels)

    @property
    def k(self) -> int:
        """Number of actuators (the action dimension)."""
        return int(self.centres.shape[0])

    @property
    def grid_shape(self) -> tuple[int, int]:
        """``(H, W)`` of the solver grid the layout partitions."""
        return int(self.labels.shape[0]), int(self.labels.shape[1])

    @property
    def region_sizes(self) -> Tensor:
        """``(k,)`` int64 number of grid cells in each region ``|A_i|`` (in cells)."""
        return torch.bincount(self.labels.flatten(), minlength=self.k)


def grid_layout(rows: int, cols: int, grid_shape: tuple[int, int]) -> Layout:
    """``rows x cols`` rectangular actuators tiling the unit square.

    Rectangle ``(r, c)`` covers ``[c/cols, (c+1)/cols) x [r/rows, (r+1)/rows)``, its descriptor is
    its centre ``((c + 0.5)/cols, (r + 0.5)/rows)`` and its index is ``r * cols + c`` (row-major,
    like the field). Grid cell ``(i, j)`` joins the rectangle containing its centre, computed in
    exact integer arithmetic: ``r = floor((2i + 1) rows / (2H))``.

    Raises:
        ValueError: if ``rows > H`` or ``cols > W`` (some rectangles would hold no cell centre).
    """
    h, w = check_shape("grid_shape", grid_shape, 2)
    rows = check_int("rows", rows, low=1)
    cols = check_int("cols", cols, low=1)
    if rows > h or cols > w:
        raise ValueError(
            f"a {rows}x{cols} actuator grid does not fit a {h}x{w} solver grid: it needs at most "
            f"{h} rows and {w} columns, otherwise some actuator regions contain no grid cell"
        )
    row_of = (2 * torch.arange(h) + 1) * rows // (2 * h)
    col_of = (2 * torch.arange(w) + 1) * cols // (2 * w)
    labels = row_of[:, None] * cols + col_of[None, :]
    cy = (torch.arange(rows, dtype=torch.float64) + 0.5) / rows
    cx = (torch.arange(cols, dtype=torch.float64) + 0.5) / cols
    yy, xx = torch.meshgrid(cy, cx, indexing="ij")
    centres = torch.stack([xx.flatten(), yy.flatten()], dim=-1)
    return Layout(centres=centres, labels=labels, name=f"grid {rows}x{cols}")


def most_square_factorisation(k: int) -> tuple[int, int]:
    """``(rows, cols)``: ``rows * cols == k``, ``rows <= cols``, ``rows`` as large as possible."""
    k = check_int("k", k, low=1)
    rows = max(r for r in range(1, math.isqrt(k) + 1) if k % r == 0)
    return rows, k // rows


def layout_for(k: int, grid_shape: tuple[int, int]) -> Layout:
    """The default layout of ``k`` actuators on an ``H x W`` grid.

    ``k`` in :data:`PAPER_LAYOUTS` (25, 36, 50, 100, 200, 256) uses the paper's named layout;
    any other ``k`` uses its most-square factorisation ``rows x cols`` (``rows <= cols``, with
    the longer side along the grid's longer side).

    Raises:
        ValueError: if the factorisation does not fit the grid (e.g. a prime ``k`` larger than
            ``W``), naming the factorisation and what would fit.
    """
    k = check_int("action_dim", k, low=1)
    h, w = check_shape("grid_shape", grid_shape, 2)
    rows, cols = PAPER_LAYOUTS.get(k) or most_square_factorisation(k)
    if h > w:
        rows, cols = cols, rows
    if rows > h or cols > w:
        raise ValueError(
            f"unsupported action_dim={k} on a {h}x{w} grid: its layout is {rows}x{cols} actuators, "
            f"which needs at most {h} rows and {w} columns of actuators. Allowed: any k whose "
            f"most-square factorisation fits (the paper's k are {sorted(PAPER_LAYOUTS)} where "
            "they fit), or explicit centres through voronoi_layout"
        )
    return grid_layout(rows, cols, (h, w))


def voronoi_layout(centres: Tensor, grid_shape: tuple[int, int]) -> Layout:
    """Actuators at user-given ``centres`` (``(k, 2)`` normalised ``(x, y)``) with the Voronoi
    partition: each grid cell joins the nearest centre (ties go to the lower index).

    Raises:
        ValueError: if a centre lies outside ``[0, 1]^2`` or its Voronoi region holds no cell
            centre (e.g. two coincident centres, or more centres than cells).
    """
    centres = torch.as_tensor(centres, dtype=torch.float64)
    if centres.ndim != 2 or centres.shape[-1] != 2 or centres.shape[0] < 1:
        raise ValueError(f"centres must have shape (k, 2) with k >= 1, got {tuple(centres.shape)}")
    z = pixel_centres(grid_shape).reshape(-1, 2)
    labels = torch.cdist(z, centres).argmin(dim=-1).reshape(grid_shape)
    return Layout(centres=centres, labels=labels, name="voronoi")


class PartitionAdapter(nn.Module):
    """Piecewise-constant adapter (paper eq. 4): ``I(C, u)(z) = sum_i 1{z in A_i} u_i``.

    ``weight`` is the ``(k, H*W)`` indicator matrix. Every column holds exactly one 1, so
    ``u @ weight`` is computed as the (bitwise equal, ~10x cheaper) gather ``u[..., labels]``.
    The total source is conserved: ``sum_z I(C, u)(z) = sum_i u_i |A_i|`` (in cells).
    """

    def __init__(self, layout: Layout, device: torch.device | str | None = None) -> None:
        super().__init__()
        self.k = layout.k
        self.grid_shape = layout.grid_shape
        self.register_buffer("labels", layout.labels.flatten().to(device))

    @property
    def weight(self) -> Tensor:
        """``(k, H*W)`` float32 indicator weights ``w_i(z) = 1{z in A_i}``."""
        return nn.functional.one_hot(self.labels, self.k).T.float()

    def forward(self, u: Tensor) -> Tensor:
        """``u``: ``(..., k)`` -> new source field ``(..., H, W)``, same dtype as ``u``."""
        _check_action_dim(u, self.k)
        return u.index_select(-1, self.labels).unflatten(-1, self.grid_shape)


class GaussianAdapter(nn.Module):
    """Gaussian RBF adapter (paper eq. 3): ``I(C, u)(z) = sum_i w_i(z) u_i`` with
    ``w_i(z) = exp(-|z - c_i|^2 / (2 sigma^2))`` in normalised coordinates.

    ``normalize=True`` (default, ours) divides by ``sum_j w_j(z)`` (a partition of unity,
    computed as a softmax so it never divides by zero): a constant command ``u_i = c`` gives the
    constant field ``c``, as the partition adapter does, and the action bounds keep their
    meaning. ``normalize=False`` is the paper's raw eq. 3. Applied as one ``(..., k) @ (k, H*W)``
    matmul.
    """

    def __init__(
        self,
        layout: Layout,
        sigma: float,
        normalize: bool = True,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        self.sigma = check_number("sigma", sigma, gt=0)
        self.k = layout.k
        self.grid_shape = layout.grid_shape
        z = pixel_centres(layout.grid_shape).reshape(-1, 2)
        logits = -torch.cdist(layout.centres.double(), z).square() / (2 * self.sigma**2)
        weight = torch.softmax(logits, dim=0) if normalize else logits.exp()
        self.register_buffer("weight", weight.float().to(device))

    def forward(self, u: Tensor) -> Tensor:
        """``u``: ``(..., k)`` -> new source field ``(..., H, W)``."""
        _check_action_dim(u, self.k)
        return (u @ self.weight.to(u.dtype)).unflatten(-1, self.grid_shape)


def _check_action_dim(u: Tensor, k: int) -> None:
    if u.ndim < 1 or u.shape[-1] != k:
        raise ValueError(f"action scalars u must have shape (..., {k}), got {tuple(u.shape)}")


def make_adapter(
    kind: str,
    layout: Layout,
    sigma: float | None = None,
    device: torch.device | str | None = None,
) -> PartitionAdapter | GaussianAdapter:
    """Adapter by name: ``"partition"`` (eq. 4) or ``"gaussian"`` (eq. 3, normalised).

    ``sigma`` (Gaussian only, normalised length) defaults to half the mean actuator spacing,
    ``0.5 / sqrt(k)``.
    """
    if check_choice("adapter", kind, ADAPTERS) == "partition":
        return PartitionAdapter(layout, device=device)
    sigma = 0.5 / math.sqrt(layout.k) if sigma is None else sigma
    return GaussianAdapter(layout, sigma, device=device)
