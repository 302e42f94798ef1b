"""Throughput of the Heat Invader integrator (pdrl.pde) against FiPy, measured in one run.

Prints one table: env-steps/s of ``ConvectionDiffusionSolver`` (50 x 50, 1/Pe = 0.01, env dt 0.1,
circulation fan at peak 0.5 switched on, moving Gaussian invader + random actuator source) for
batch 1, 16, 256, 1024, both methods (and CUDA when available); FiPy's single-env step rate
(the paper's solver, the same equation and dt); this machine's memory copy bandwidth; and the
achieved bytes/s as a fraction of it.

Byte-count model (compulsory traffic): one env step must at least read ``T`` and ``S`` and write
``T_next``, i.e. ``3 * H * W * itemsize`` bytes per env (30 kB in float32 at 50 x 50).  The
solver makes many more passes (GEMMs, stencil sweeps), so this fraction says how far the step is
from the pure streaming roofline, not how well each kernel streams.

Usage: ``python benchmarks/bench_pde.py [--quick]``.  Timings take the best of several repeats
(the machine may be shared); no thread settings are changed.
"""

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "pde"))
import heat_invader_fipy as hi  # noqa: E402  (the shared problem definition + FiPy reference)

from pdrl.pde import ConvectionDiffusionSolver  # noqa: E402

BATCHES = (1, 16, 256, 1024)


def best_time(
    fn: Callable[[], object], calls: int, repeats: int, sync: Callable[[], None]
) -> float:
    """Best wall time of ``calls`` consecutive calls over ``repeats`` repeats (seconds)."""
    fn()
    sync()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        sync()
        best = min(best, time.perf_counter() - start)
    return best


def copy_bandwidth(device: str, repeats: int, sync: Callable[[], None]) -> float:
    """Bytes/s of a large tensor copy (counting read + write)."""
    src = torch.rand(64 * 1024 * 1024 // 4, device=device)  # 64 MiB, well beyond L2
    dst = torch.empty_like(src)
    seconds = best_time(lambda: dst.copy_(src), 5, repeats, sync)
    return 2 * src.numel() * src.element_size() * 5 / seconds


def solver_rate(method: str, batch: int, device: str, quick: bool) -> tuple[float, int, int]:
    """(env-steps/s, substeps, bytes per env step) of one solver configuration."""
    grid = hi.grid()
    solver = ConvectionDiffusionSolver(
        grid, hi.DIFFUSIVITY, hi.ENV_DT, "neumann", hi.fan(torch.float32), method=method
    ).to(device)
    gen = torch.Generator().manual_seed(0)
    actuators = -0.5 * torch.rand(batch, *grid.shape, generator=gen)
    source = (hi.invader_source(1.0, torch.float32) + actuators).to(device)
    T = torch.zeros(batch, *grid.shape, device=device)
    fan_on = torch.ones(batch, device=device)
    sync = torch.cuda.synchronize if device == "cuda" else (lambda: None)
    calls = max(2, (200 if quick else 2000) // batch)
    seconds = best_time(lambda: solver(T, source, fan_on), calls, 2 if quick else 5, sync)
    bytes_per_step = 3 * grid.nx * grid.ny * T.element_size()
    return batch * calls / seconds, solver.substeps, bytes_per_step


def fipy_rate(quick: bool) -> float:
    """FiPy single-env steps/s on the same problem (implicit Euler, env dt)."""
    sim = hi.FipyHeatInvader()
    sources = [hi.source_midpoint(k, hi.ENV_DT).numpy() for k in range(3)]
    steps = 10 if quick else 40
    sim.step(sources[0], hi.ENV_DT)
    best = float("inf")
    for _ in range(2 if quick else 3):
        start = time.perf_counter()
        for k in range(steps):
            sim.step(sources[k % 3], hi.ENV_DT)
        best = min(best, time.perf_counter() - start)
    return steps / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls and repeats")
    args = parser.parse_args()
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    fipy = fipy_rate(args.quick)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} CPU threads")
    print(f"FiPy (single env, implicit Euler, dt={hi.ENV_DT}): {fipy:.1f} steps/s")
    header = (
        f"{'device':6} {'method':11} {'batch':>5} {'substeps':>8} {'env-steps/s':>12} "
        f"{'x FiPy':>8} {'GB/s':>7} {'of copy BW':>10}"
    )
    for device in devices:
        sync = torch.cuda.synchronize if device == "cuda" else (lambda: None)
        bandwidth = copy_bandwidth(device, 2 if args.quick else 5, sync)
        print(f"{device} copy bandwidth (read + write): {bandwidth / 1e9:.1f} GB/s")
        print(header)
        for method in ("exponential", "euler"):
            for batch in BATCHES:
                rate, substeps, nbytes = solver_rate(method, batch, device, args.quick)
                achieved = rate * nbytes
                print(
                    f"{device:6} {method:11} {batch:5d} {substeps:8d} {rate:12.0f} "
                    f"{rate / fipy:8.0f} {achieved / 1e9:7.2f} {achieved / bandwidth:10.1%}"
                )


if __name__ == "__main__":
    main()
