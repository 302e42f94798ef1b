"""The cell-centred finite-volume grid on the rectangle ``[0, lx] x [0, ly]``."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from pdrl.validation import check_int, check_number


@dataclass(frozen=True)
class Grid:
    """A uniform cell-centred grid of ``ny x nx`` cells; fields are ``(..., H, W) = (..., ny, nx)``.

    Axis ``-1`` (``W``, index ``j``) is ``x``; axis ``-2`` (``H``, index ``i``) is ``y``.  Cell
    ``(i, j)`` covers ``[j dx, (j+1) dx] x [i dy, (i+1) dy]`` and its value is the cell average,
    approximated to second order by the value at the centre ``((j+1/2) dx, (i+1/2) dy)``.

    Args:
        nx: number of cells along ``x`` (``W``), an int >= 1.
        ny: number of cells along ``y`` (``H``), an int >= 1.
        lx: domain length along ``x`` (length units), > 0.
        ly: domain length along ``y`` (length units), > 0.
    """

    nx: int
    ny: int
    lx: float = 1.0
    ly: float = 1.0

    def __post_init__(self) -> None:
        check_int("nx", self.nx, low=1)
        check_int("ny", self.ny, low=1)
        check_number("lx", self.lx, gt=0)
        check_number("ly", self.ly, gt=0)

    @property
    def dx(self) -> float:
        """Cell width along ``x``."""
        return self.lx / self.nx

    @property
    def dy(self) -> float:
        """Cell height along ``y``."""
        return self.ly / self.ny

    @property
    def shape(self) -> tuple[int, int]:
        """Field shape ``(H, W) = (ny, nx)``."""
        return (self.ny, self.nx)

    def cell_centres(
        self, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32
    ) -> torch.Tensor:
        """Cell-centre coordinates, ``(H, W, 2)`` with ``[..., 0] = x`` and ``[..., 1] = y``.

        The coordinates are physical (in ``[0, lx] x [0, ly]``; ``[0, 1]^2`` for the default unit
        square).
        """
        x = (torch.arange(self.nx, device=device, dtype=torch.float64) + 0.5) * self.dx
        y = (torch.arange(self.ny, device=device, dtype=torch.float64) + 0.5) * self.dy
        yy, xx = torch.meshgrid(y, x, indexing="ij")
        return torch.stack((xx, yy), dim=-1).to(dtype)
