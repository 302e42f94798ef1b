"""Layouts and adapters (paper section 3, eq. 3 and 4) checked against their definitions."""

import math

import pytest
import torch

from pdrl.envs.actuators import (
    PAPER_LAYOUTS,
    GaussianAdapter,
    Layout,
    PartitionAdapter,
    grid_layout,
    layout_for,
    make_adapter,
    most_square_factorisation,
    pixel_centres,
    voronoi_layout,
)

HEAT_INVADER_DIMS = {25: (5, 5), 50: (5, 10), 100: (10, 10), 200: (10, 20)}
PDE_MODEL_DIMS = {36: 6, 100: 10, 256: 16}


def _contains(layout: Layout, rows: int, cols: int) -> None:
    """Every cell's centre lies inside the half-open rectangle of its region, in exact integer
    arithmetic: ``c / cols <= (j + 1/2) / W < (c + 1) / cols``, and likewise for rows."""
    h, w = layout.grid_shape
    i, j = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
    r, c = layout.labels // cols, layout.labels % cols
    assert ((2 * c * w <= (2 * j + 1) * cols) & ((2 * j + 1) * cols < 2 * (c + 1) * w)).all()
    assert ((2 * r * h <= (2 * i + 1) * rows) & ((2 * i + 1) * rows < 2 * (r + 1) * h)).all()


@pytest.mark.parametrize("k", sorted(HEAT_INVADER_DIMS))
def test_heat_invader_paper_layouts(k):
    rows, cols = HEAT_INVADER_DIMS[k]
    layout = layout_for(k, (50, 50))
    assert PAPER_LAYOUTS[k] == (rows, cols)
    assert layout.k == k and layout.centres.shape == (k, 2)
    _contains(layout, rows, cols)
    # descriptors are the rectangle centres, row-major
    expected = torch.tensor(
        [[(c + 0.5) / cols, (r + 0.5) / rows] for r in range(rows) for c in range(cols)]
    )
    torch.testing.assert_close(layout.centres, expected)
    # each region holds floor/ceil of the even split: 50 cells into 20 columns -> 2 or 3
    sizes = layout.region_sizes.view(rows, cols)
    assert set(sizes.flatten().tolist()) <= {
        a * b
        for a in (50 // rows, math.ceil(50 / rows))
        for b in (50 // cols, math.ceil(50 / cols))
    }


def test_uneven_split_is_exact():
    layout = layout_for(200, (50, 50))
    col_of_cell = layout.labels[0] % 20  # first row of cells: the 20 column regions
    counts = torch.bincount(col_of_cell, minlength=20)
    assert counts.sum() == 50 and set(counts.tolist()) == {2, 3}
    assert counts.tolist() == [2, 3] * 10  # centre (j + 1/2)/50 == 1/20 for j = 2 goes right


@pytest.mark.parametrize("k", sorted(PDE_MODEL_DIMS))
def test_pde_model_layouts_one_cell_per_actuator(k):
    d = PDE_MODEL_DIMS[k]
    layout = layout_for(k, (d, d))
    assert torch.equal(layout.labels.flatten(), torch.arange(k))
    torch.testing.assert_close(layout.centres.view(d, d, 2), pixel_centres((d, d)).float())


@pytest.mark.parametrize("k", [1, 6, 12, 30, 49, 64, 120, 500])
def test_each_cell_in_exactly_one_region(k):
    layout = layout_for(k, (50, 50))
    w = PartitionAdapter(layout).weight
    assert w.shape == (k, 2500)
    assert torch.equal(w.sum(0), torch.ones(2500))  # exactly one region per cell
    assert (w.sum(1) >= 1).all()  # no empty region
    rows, cols = most_square_factorisation(k)
    assert rows * cols == k and rows <= cols
    _contains(layout, rows, cols)


def test_most_square_factorisation():
    assert most_square_factorisation(12) == (3, 4)
    assert most_square_factorisation(200) == (10, 20)
    assert most_square_factorisation(7) == (1, 7)
    assert all(most_square_factorisation(k) == v for k, v in PAPER_LAYOUTS.items())


@pytest.mark.parametrize("k", [25, 50, 200, 7])
def test_partition_adapter_conserves_source(k):
    layout = layout_for(k, (50, 50))
    adapter = PartitionAdapter(layout)
    u = torch.randn(4, k, generator=torch.Generator().manual_seed(k), dtype=torch.float64)
    field = adapter(u)
    assert field.shape == (4, 50, 50)
    cell_area = 1.0 / 2500
    total = field.sum(dim=(-2, -1)) * cell_area
    expected = (u * layout.region_sizes.double()).sum(-1) * cell_area  # sum_i u_i |A_i|
    torch.testing.assert_close(total, expected, rtol=1e-12, atol=1e-12)
    # the gather equals the matmul with the (k, H*W) indicator matrix, bitwise
    assert torch.equal(field.flatten(1), u @ adapter.weight.double())
    # and is piecewise constant: the value on region i is u_i
    assert torch.equal(field.flatten(1), u[:, layout.labels.flatten()])


def test_gaussian_adapter_shape_and_normalisation():
    layout = layout_for(25, (50, 50))
    adapter = GaussianAdapter(layout, sigma=0.1)
    assert adapter.weight.shape == (25, 2500)
    torch.testing.assert_close(adapter.weight.sum(0), torch.ones(2500))  # partition of unity
    field = adapter(torch.full((3, 25), -0.3))
    assert field.shape == (3, 50, 50)
    torch.testing.assert_close(field, torch.full((3, 50, 50), -0.3))
    # the raw eq. 3 weights: w_i(z) = exp(-|z - c_i|^2 / (2 sigma^2))
    raw = GaussianAdapter(layout, sigma=0.1, normalize=False)
    z = pixel_centres((50, 50)).reshape(-1, 2)
    d2 = ((z[None] - layout.centres.double()[:, None]) ** 2).sum(-1)
    torch.testing.assert_close(raw.weight, torch.exp(-d2 / 0.02).float())
    # tiny sigma far from every centre still normalises (softmax, no 0/0)
    sharp = GaussianAdapter(layout, sigma=1e-3)
    assert torch.isfinite(sharp.weight).all()
    torch.testing.assert_close(sharp.weight.sum(0), torch.ones(2500))


def test_gaussian_adapter_is_one_matmul_and_linear():
    layout = layout_for(50, (50, 50))
    adapter = make_adapter("gaussian", layout)
    assert adapter.sigma == pytest.approx(0.5 / math.sqrt(50))
    u = torch.rand(6, 50)
    torch.testing.assert_close(adapter(u).flatten(1), u @ adapter.weight)
    torch.testing.assert_close(adapter(2 * u + 1), 2 * adapter(u) + adapter(torch.ones(6, 50)))


def test_voronoi_layout_nearest_centre():
    centres = torch.tensor([[0.2, 0.2], [0.8, 0.3], [0.5, 0.9]])
    layout = voronoi_layout(centres, (40, 40))
    assert layout.k == 3 and torch.equal(layout.centres, centres)
    z = pixel_centres((40, 40))
    d = ((z[..., None, :] - centres.double()) ** 2).sum(-1)  # (H, W, k)
    chosen = d.gather(-1, layout.labels[..., None]).squeeze(-1)
    assert (chosen <= d.min(-1).values).all()
    assert layout.region_sizes.sum() == 1600


def test_bad_layouts_raise():
    with pytest.raises(ValueError, match="empty region"):
        voronoi_layout(torch.tensor([[0.5, 0.5], [0.5, 0.5]]), (10, 10))
    with pytest.raises(ValueError, match="unit square"):
        voronoi_layout(torch.tensor([[1.5, 0.5]]), (10, 10))
    with pytest.raises(ValueError, match="unsupported action_dim=53"):
        layout_for(53, (50, 50))  # prime: 1 x 53 columns on 50 cells
    with pytest.raises(ValueError, match=r"^action_dim=0 is invalid: must be an integer >= 1$"):
        layout_for(0, (50, 50))
    with pytest.raises(ValueError, match="does not fit"):
        grid_layout(7, 7, (6, 6))
    with pytest.raises(ValueError, match="empty region"):
        Layout(centres=torch.rand(3, 2), labels=torch.zeros(4, 4, dtype=torch.long))
    with pytest.raises(ValueError, match=r"^adapter='spline' is invalid: allowed values are"):
        make_adapter("spline", layout_for(4, (4, 4)))
    with pytest.raises(ValueError, match=r"^sigma=0\.0 is invalid: must be a finite number > 0$"):
        GaussianAdapter(layout_for(4, (4, 4)), sigma=0.0)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 4\)"):
        PartitionAdapter(layout_for(4, (4, 4)))(torch.zeros(2, 5))
