"""Hypothesis property tests on the numerics (``pdrl.pde``) and the actuator adapters.

For random grid sizes, layouts (``rows x cols`` grids that divide the solver grid or not, Voronoi
partitions of random centres), batch shapes and fields:

- every solver cell belongs to exactly one actuator region, the region a layout says it does
  (the rectangle containing its centre, or the nearest centre);
- the partition adapter conserves the commanded source, ``sum_z I(C, u)(z) |cell| ==
  sum_i u_i |A_i|``, and the Gaussian adapter is a partition of unity;
- the integrator stays finite and obeys the discrete maximum principle where it applies (no
  source; Neumann walls keep ``T`` in ``[min T0, max T0]``, Dirichlet walls in
  ``[min(min T0, 0), max(max T0, 0)]``; with or without the divergence-free circulation; both
  time methods) and, with Neumann walls, conserves the total heat;
- batched results equal per-element results.  *Bitwise* where the computation is elementwise or
  a gather (partition adapter, explicit Euler stencil updates): each batch element goes through
  exactly the same floating-point operations, so nothing but a bug can make them differ.  *To a
  tolerance* (1e-6 relative in float32, 1e-12 in float64) where a matmul is involved (exponential
  method, Gaussian adapter): BLAS may block and order the products of a batched matmul
  differently from a single one, so bitwise equality is not a property the code promises (on this
  CPU it happens to hold).

Bounded for a shared 2-core machine: small grids, few examples, ``derandomize=True`` (the same
examples every run) and no example database on disk.
"""

import itertools
import math
from fractions import Fraction

import pytest
import torch
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from pdrl.envs.actuators import (
    GaussianAdapter,
    Layout,
    PartitionAdapter,
    grid_layout,
    pixel_centres,
    voronoi_layout,
)
from pdrl.pde import ConvectionDiffusionSolver, Grid, circulation_velocity

PROPERTY = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
SOLVER = settings(PROPERTY, max_examples=100)

FIELD_KINDS = ("noise", "constant", "spike", "checkerboard", "step")
RTOL = {torch.float32: 1e-6, torch.float64: 1e-12}


# ---------------------------------------------------------------- strategies


def _divisors(n: int) -> list[int]:
    return [d for d in range(1, n + 1) if n % d == 0]


@st.composite
def grid_layouts(draw, max_side: int = 24) -> tuple[Layout, int, int]:
    """``(layout, rows, cols)``: a ``rows x cols`` grid layout on a random ``H x W`` grid; half
    the time ``rows | H`` and ``cols | W`` (even split), otherwise any fitting counts."""
    h = draw(st.integers(1, max_side), label="H")
    w = draw(st.integers(1, max_side), label="W")
    if draw(st.booleans(), label="divides"):
        rows = draw(st.sampled_from(_divisors(h)), label="rows")
        cols = draw(st.sampled_from(_divisors(w)), label="cols")
    else:
        rows = draw(st.integers(1, h), label="rows")
        cols = draw(st.integers(1, w), label="cols")
    return grid_layout(rows, cols, (h, w)), rows, cols


unit = st.floats(0.0, 1.0, allow_nan=False)


@st.composite
def voronoi_inputs(draw, max_side: int = 16, max_k: int = 12) -> tuple[torch.Tensor, int, int]:
    """``(centres (k, 2) float64, H, W)`` with random centres in the unit square (possibly
    coincident or too close to own a cell: the builder must then refuse them)."""
    h = draw(st.integers(1, max_side), label="H")
    w = draw(st.integers(1, max_side), label="W")
    k = draw(st.integers(1, min(max_k, h * w)), label="k")
    pts = draw(st.lists(st.tuples(unit, unit), min_size=k, max_size=k), label="centres")
    return torch.tensor(pts, dtype=torch.float64), h, w


@st.composite
def layouts(draw, max_side: int = 16) -> Layout:
    """Grid layouts, or Voronoi layouts whose centres are distinct cell centres (always valid)."""
    if draw(st.booleans(), label="grid"):
        return draw(grid_layouts(max_side))[0]
    h = draw(st.integers(1, max_side), label="H")
    w = draw(st.integers(1, max_side), label="W")
    cells = st.integers(0, h * w - 1)
    picks = draw(st.lists(cells, min_size=1, max_size=12, unique=True), label="centre cells")
    return voronoi_layout(pixel_centres((h, w)).reshape(-1, 2)[picks], (h, w))


batch_shapes = st.lists(st.integers(1, 3), min_size=0, max_size=2).map(tuple)
dtypes = st.sampled_from([torch.float32, torch.float64])


def make_field(
    kind: str, shape: tuple[int, ...], seed: int, amplitude: float, dtype: torch.dtype
) -> torch.Tensor:
    """A random field of ``shape`` (``(..., H, W)``) of one of :data:`FIELD_KINDS`."""
    gen = torch.Generator().manual_seed(seed)
    h, w = shape[-2:]
    if kind == "noise":
        base = torch.randn(shape, generator=gen, dtype=torch.float64)
    elif kind == "constant":
        base = torch.full(shape, 1.0, dtype=torch.float64) * (
            torch.rand(shape[:-2] + (1, 1), generator=gen, dtype=torch.float64) * 2 - 1
        )
    elif kind == "spike":
        base = torch.zeros(shape, dtype=torch.float64)
        i, j = torch.randint(h, (1,), generator=gen), torch.randint(w, (1,), generator=gen)
        base[..., i, j] = 1.0
    elif kind == "checkerboard":
        i, j = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
        base = ((i + j) % 2 * 2 - 1).to(torch.float64).expand(shape).clone()
    else:  # step
        cut = int(torch.randint(w + 1, (1,), generator=gen))
        base = torch.zeros(shape, dtype=torch.float64)
        base[..., :, cut:] = 1.0
        base[..., :, :cut] = -0.5
    return (amplitude * base).to(dtype)


# ---------------------------------------------------------------- layouts


@PROPERTY
@given(grid_layouts())
def test_grid_layout_puts_every_cell_in_the_rectangle_holding_its_centre(case):
    layout, rows, cols = case
    h, w = layout.grid_shape
    k = rows * cols
    event("even split" if h % rows == 0 and w % cols == 0 else "uneven split")
    assert layout.k == k and layout.labels.shape == (h, w)
    # exactly one region per cell: the indicator matrix has a single 1 in every column
    weight = PartitionAdapter(layout).weight
    assert weight.shape == (k, h * w)
    assert set(weight.unique().tolist()) <= {0.0, 1.0}
    assert torch.equal(weight.sum(0), torch.ones(h * w))
    # ... and it is the half-open rectangle [c/cols, (c+1)/cols) x [r/rows, (r+1)/rows) that
    # contains the cell centre ((j + 1/2)/W, (i + 1/2)/H), checked in exact rationals
    for i in range(h):
        y = Fraction(2 * i + 1, 2 * h)
        for j in range(w):
            x = Fraction(2 * j + 1, 2 * w)
            r, c = divmod(int(layout.labels[i, j]), cols)
            assert Fraction(r, rows) <= y < Fraction(r + 1, rows), (i, j, r)
            assert Fraction(c, cols) <= x < Fraction(c + 1, cols), (i, j, c)
    # region sizes: floor or ceil of the even split along each axis, no region empty
    sizes = layout.region_sizes.view(rows, cols)
    assert int(sizes.sum()) == h * w and bool((sizes >= 1).all())
    allowed = {
        a * b for a in (h // rows, math.ceil(h / rows)) for b in (w // cols, math.ceil(w / cols))
    }
    assert set(sizes.flatten().tolist()) <= allowed
    # descriptors: rectangle centres, row-major, in the unit square; the region centroid when
    # the split is even
    r, c = torch.meshgrid(torch.arange(rows), torch.arange(cols), indexing="ij")
    expected = torch.stack([(c.flatten() + 0.5) / cols, (r.flatten() + 0.5) / rows], dim=-1)
    torch.testing.assert_close(layout.centres, expected.float())
    if h % rows == 0 and w % cols == 0:
        z = pixel_centres((h, w)).reshape(-1, 2)
        centroid = (weight.double() @ z) / weight.double().sum(1, keepdim=True)
        torch.testing.assert_close(layout.centres.double(), centroid, rtol=0, atol=1e-6)


@PROPERTY
@given(voronoi_inputs())
def test_voronoi_layout_assigns_every_cell_to_its_nearest_centre(case):
    centres, h, w = case
    z = pixel_centres((h, w)).reshape(-1, 2)
    dist = torch.cdist(z, centres)  # (H*W, k), computed independently of the builder
    nearest = dist.min(dim=-1, keepdim=True).values
    # a centre that is nobody's strict first choice under the lowest-index tie rule owns no cell
    owners = dist.argmin(dim=-1)
    owns_a_cell = torch.bincount(owners, minlength=len(centres)) > 0
    if not bool(owns_a_cell.all()):
        event("voronoi refused: a centre owns no cell")
        with pytest.raises(ValueError, match="empty region"):
            voronoi_layout(centres, (h, w))
        return
    layout = voronoi_layout(centres, (h, w))
    labels = layout.labels.flatten()
    assert layout.k == len(centres) and layout.grid_shape == (h, w)
    assert bool(((labels >= 0) & (labels < layout.k)).all())
    # every cell is in exactly one region, and that region's centre is (one of) the nearest
    weight = PartitionAdapter(layout).weight
    assert torch.equal(weight.sum(0), torch.ones(h * w))
    own = dist.gather(-1, labels[:, None])
    assert bool((own <= nearest + 1e-12).all())
    # ties go to the lower index
    tied = (dist <= nearest + 1e-12).float().argmax(dim=-1)
    assert bool((labels <= tied).all())
    assert int(layout.region_sizes.sum()) == h * w and bool((layout.region_sizes >= 1).all())


# ---------------------------------------------------------------- adapters


@PROPERTY
@given(
    layout=layouts(),
    batch=batch_shapes,
    dtype=dtypes,
    seed=st.integers(0, 2**31 - 1),
    scale=st.floats(1e-3, 1e3),
)
def test_partition_adapter_conserves_the_commanded_source(layout, batch, dtype, seed, scale):
    h, w = layout.grid_shape
    gen = torch.Generator().manual_seed(seed)
    u = (scale * (2 * torch.rand(*batch, layout.k, generator=gen, dtype=torch.float64) - 1)).to(
        dtype
    )
    adapter = PartitionAdapter(layout)
    field = adapter(u)
    assert field.shape == (*batch, h, w) and field.dtype == dtype
    # pointwise: I(C, u)(z) = u_{label(z)}, exactly
    assert torch.equal(field.flatten(-2), u[..., layout.labels.flatten()])
    # the total: sum_z I(C, u)(z) |cell| == sum_i u_i |A_i|  (areas in the unit square)
    cell_area = 1.0 / (h * w)
    total_field = (field.double() * cell_area).sum((-2, -1))
    region_area = layout.region_sizes.double() * cell_area
    total_command = (u.double() * region_area).sum(-1)
    torch.testing.assert_close(total_field, total_command, rtol=1e-12, atol=1e-12 * scale)
    # the documented equivalence with the (k, H*W) indicator matmul is bitwise
    assert torch.equal((u @ adapter.weight.to(dtype)).unflatten(-1, (h, w)), field)
    # batched == per element, bitwise (a gather: the same operation on every element)
    for element in itertools.product(*map(range, batch)):
        assert torch.equal(adapter(u[element]), field[element])


@PROPERTY
@given(
    layout=layouts(),
    batch=st.integers(1, 4),
    seed=st.integers(0, 2**31 - 1),
    sigma=st.floats(0.02, 1.0),
)
def test_gaussian_adapter_is_a_partition_of_unity(layout, batch, seed, sigma):
    adapter = GaussianAdapter(layout, sigma)
    h, w = layout.grid_shape
    weight = adapter.weight
    assert bool((weight >= 0).all())
    torch.testing.assert_close(weight.sum(0), torch.ones(h * w), rtol=0, atol=1e-6)
    gen = torch.Generator().manual_seed(seed)
    value = 2 * torch.rand(batch, 1, generator=gen) - 1
    constant = adapter(value.expand(batch, layout.k))  # a constant command -> that constant
    torch.testing.assert_close(constant, value[..., None].expand(batch, h, w), rtol=0, atol=1e-6)
    u = 2 * torch.rand(batch, layout.k, generator=gen) - 1
    field = adapter(u)
    assert bool((field.abs() <= u.abs().amax(-1)[:, None, None] + 1e-6).all())  # convex mixture
    per_element = torch.stack([adapter(u[b]) for b in range(batch)])  # a matmul: tolerance
    torch.testing.assert_close(per_element, field, rtol=RTOL[torch.float32], atol=1e-7)


# ---------------------------------------------------------------- integrator


@st.composite
def solver_cases(draw, max_side: int = 32) -> dict:
    """A solver (random grid, walls, method, diffusivity, dt, dtype, flow) and a field batch."""
    flow = draw(st.booleans(), label="flow")
    low = 2 if flow else 1  # the circulation needs >= 2 cells per axis
    ny = draw(st.integers(low, max_side), label="H")
    nx = draw(st.integers(low, max_side), label="W")
    method = draw(st.sampled_from(["exponential", "euler"]), label="method")
    # euler needs ~dt * 4 kappa / dx^2 sub-steps: keep dt small there so a case stays cheap
    dt_max = 10.0 if method == "exponential" else 0.2
    return {
        "grid": Grid(nx, ny),
        "bc": draw(st.sampled_from(["neumann", "dirichlet"]), label="bc"),
        "method": method,
        "diffusivity": draw(st.floats(1e-3, 0.1), label="diffusivity"),
        "dt": draw(st.floats(1e-3, dt_max), label="dt"),
        "dtype": draw(dtypes, label="dtype"),
        "peak_speed": draw(st.floats(0.05, 2.0), label="peak_speed") if flow else None,
        "batch": draw(st.integers(1, 4), label="batch"),
        "kind": draw(st.sampled_from(FIELD_KINDS), label="field"),
        "seed": draw(st.integers(0, 2**31 - 1), label="seed"),
        "amplitude": draw(st.floats(1e-3, 1e3), label="amplitude"),
        "steps": draw(st.integers(1, 3), label="steps"),
    }


def build(case: dict) -> tuple[ConvectionDiffusionSolver, torch.Tensor, torch.Tensor | None]:
    """The case's solver, initial field ``(B, H, W)`` and per-element fan scale ``(B,)``."""
    grid, dtype = case["grid"], case["dtype"]
    velocity = None
    if case["peak_speed"] is not None:
        velocity = circulation_velocity(grid, case["peak_speed"], dtype=torch.float64)
    solver = ConvectionDiffusionSolver(
        grid,
        case["diffusivity"],
        case["dt"],
        case["bc"],
        velocity=velocity,
        method=case["method"],
        dtype=dtype,
    )
    shape = (case["batch"], *grid.shape)
    field = make_field(case["kind"], shape, case["seed"], case["amplitude"], dtype)
    scale = None
    if velocity is not None:  # a mix of fan off, fan on and partial speeds
        gen = torch.Generator().manual_seed(case["seed"] + 1)
        scale = torch.rand(case["batch"], generator=gen, dtype=dtype)
        scale[0] = 1.0
    return solver, field, scale


def roundoff(solver: ConvectionDiffusionSolver, case: dict, magnitude: torch.Tensor) -> float:
    """A round-off bound for one run: a few ulps per operation on the field's magnitude.

    Each step applies ``2 (H + W)``-term dense sums (exponential) or one 5-term stencil per
    sub-step (Euler); the bound grows linearly with the number of such operations.
    """
    ny, nx = case["grid"].shape
    eps = torch.finfo(case["dtype"]).eps
    ops = case["steps"] * (2 * (ny + nx) + 5 * solver.substeps)
    return float(8 * eps * ops * magnitude)


@SOLVER
@given(solver_cases())
def test_integrator_obeys_the_maximum_principle_and_stays_finite(case):
    solver, T0, scale = build(case)
    if case["peak_speed"] is not None:  # the premise: the flow is discretely divergence-free
        grid = case["grid"]
        velocity = circulation_velocity(grid, case["peak_speed"], dtype=torch.float64)
        rate = case["peak_speed"] / min(grid.dx, grid.dy)
        assert float(velocity.divergence(grid).abs().max()) <= 1e-12 * rate
    lo, hi = T0.amin((-2, -1)).double(), T0.amax((-2, -1)).double()
    if case["bc"] == "dirichlet":  # the walls hold T = 0, so 0 joins the bounds
        lo, hi = lo.clamp(max=0), hi.clamp(min=0)
    tol = roundoff(solver, case, T0.abs().max().double())
    T = T0
    for _ in range(case["steps"]):
        T = solver(T.clone(), None, scale)
        assert T.shape == T0.shape and T.dtype == T0.dtype
        assert bool(torch.isfinite(T).all())
        assert bool((T.amax((-2, -1)).double() <= hi + tol).all()), (T.amax((-2, -1)) - hi).max()
        assert bool((T.amin((-2, -1)).double() >= lo - tol).all()), (lo - T.amin((-2, -1))).max()
    if case["bc"] == "neumann":  # insulated walls, no source, divergence-free flow: heat kept
        heat0, heat = T0.double().sum((-2, -1)), T.double().sum((-2, -1))
        cells = T0.shape[-1] * T0.shape[-2]
        torch.testing.assert_close(heat, heat0, rtol=0, atol=tol * cells)


@SOLVER
@given(solver_cases(), st.booleans(), st.booleans())
def test_integrator_batched_equals_per_element(case, with_source, shared_source):
    solver, T0, scale = build(case)
    source = None
    if with_source:
        shape = T0.shape[-2:] if shared_source else T0.shape
        source = make_field("noise", tuple(shape), case["seed"] + 2, 1.0, case["dtype"])
    batched = solver(T0.clone(), source, scale)
    for b in range(T0.shape[0]):
        src = None if source is None else (source if shared_source else source[b])
        single = solver(T0[b].clone(), src, None if scale is None else scale[b])
        if case["method"] == "euler":  # elementwise stencil updates: bitwise
            assert torch.equal(single, batched[b])
        else:  # dense matmuls through BLAS: equal to round-off
            ref = float(batched[b].abs().max()) + 1e-30
            torch.testing.assert_close(
                single, batched[b], rtol=RTOL[case["dtype"]], atol=RTOL[case["dtype"]] * ref
            )


@SOLVER
@given(solver_cases(), st.sampled_from([math.nan, math.inf, -math.inf]), st.data())
def test_integrator_names_a_non_finite_input(case, bad, data):
    solver, T0, scale = build(case)
    b = data.draw(st.integers(0, T0.shape[0] - 1), label="b")
    i = data.draw(st.integers(0, T0.shape[1] - 1), label="i")
    j = data.draw(st.integers(0, T0.shape[2] - 1), label="j")
    T0[b, i, j] = bad
    where = rf"^T contains .*first at index \({b}, {i}, {j}\)"
    with pytest.raises(FloatingPointError, match=where):
        solver(T0, None, scale)
