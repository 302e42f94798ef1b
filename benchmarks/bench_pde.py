"""Throughput of the Heat Invader integrator (pdrl.pde) against FiPy, measured in one run.

Prints one table: env-steps/s of ``ConvectionDiffusionSolver`` (50 x 50, 1/Pe = 0.01, env dt 0.1,
circulation fan at peak 0.5 switched on, moving Gaussian invader + random per-env actuator
source) for batch 1, 16, 256, 1024 and both methods, each with 1 CPU thread and with all of
torch's threads (and on CUDA when available), and the achieved rates against two rooflines
measured in the same run:

- memory: one env step must at least read ``T`` and ``S`` and write ``T_next``, i.e.
  ``3 * H * W * itemsize`` bytes (30 kB in float32 at 50 x 50), against the copy bandwidth of a
  64 MiB tensor.  The solver makes many more passes, but its chunks stay in cache, so this
  fraction is small: memory bandwidth is not what limits it.
- compute (exponential method): the dense eigenbasis products, 3 transforms of
  ``2 H W (H + W)`` flops each per env step (1.5 MFLOP), against a large square float32 GEMM.

Ratios to FiPy come from a second, interleaved measurement (:func:`interleaved`): for batch 1,
30 and 256, each repeat times FiPy's step, the bare solver's step and the whole env's step
(``HeatInvaderEnv.step`` with k=100 actuators: adapter, solver, reward, fan switch, TensorDict
I/O) one after the other, on one thread; the table gives min and median of the per-repeat
ratios. The last line is the verdict against issue 2's target, >= 1000x FiPy at batch 256,
for the env (the median ratio).

Usage: ``python benchmarks/bench_pde.py [--quick] [--threads 1,2]``.  Timings take the best of
many short repeats (the machine may be shared with other jobs; a multi-thread OpenMP kernel
stalls whenever any of its cores is taken, which is why 1 thread is measured too).
"""

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "pde"))
import heat_invader_fipy as hi  # noqa: E402  (the shared problem definition + FiPy reference)

from pdrl.pde import ConvectionDiffusionSolver  # noqa: E402

BATCHES = (1, 16, 256, 1024)
METHODS = ("exponential", "euler")
TARGET_BATCH, TARGET_RATIO = 256, 1000.0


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


def gemm_peak(device: str, repeats: int, sync: Callable[[], None]) -> float:
    """Flop/s of a large square float32 matrix product."""
    n = 1024 if device == "cpu" else 8192
    a, b = torch.rand(n, n, device=device), torch.rand(n, n, device=device)
    out = torch.empty(n, n, device=device)
    seconds = best_time(lambda: torch.mm(a, b, out=out), 3, repeats, sync)
    return 2 * n**3 * 3 / seconds


def gemm_flops_per_step(method: str) -> int:
    """Dense-product flops of one env step (3 eigenbasis transforms; 0 for Euler)."""
    ny, nx = hi.grid().shape
    return 3 * 2 * nx * ny * (nx + ny) if method == "exponential" else 0


def solver_rate(method: str, batch: int, device: str, quick: bool) -> tuple[float, int]:
    """(env-steps/s, substeps) of one solver configuration."""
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
    calls = max(2, (100 if quick else 400) // batch)
    seconds = best_time(lambda: solver(T, source, fan_on), calls, 3 if quick else 15, sync)
    return batch * calls / seconds, solver.substeps


def interleaved(repeats: int, quick: bool) -> dict[int, dict[str, list[float]]]:
    """Per batch: the per-repeat ratios ``solver / FiPy`` and ``env / FiPy`` of env-steps/s,
    FiPy, the solver and the env timed back to back in each repeat, one torch thread."""
    from pdrl.envs import make_env

    torch.set_num_threads(1)
    sim = hi.FipyHeatInvader()
    sources = [hi.source_midpoint(k, hi.ENV_DT).numpy() for k in range(3)]
    fipy_steps = 5 if quick else 20
    grid = hi.grid()
    out: dict[int, dict[str, list[float]]] = {}
    cases = {}
    for batch in (1, 30, 256):
        solver = ConvectionDiffusionSolver(
            grid, hi.DIFFUSIVITY, hi.ENV_DT, "neumann", hi.fan(torch.float32)
        )
        gen = torch.Generator().manual_seed(0)
        source = hi.invader_source(1.0, torch.float32) - 0.5 * torch.rand(
            batch, *grid.shape, generator=gen
        )
        T, fan_on = torch.zeros(batch, *grid.shape), torch.ones(batch)
        env = make_env("heat_invader", 100, num_envs=batch, seed=0)
        td = env.reset()
        action = -0.5 * torch.rand(batch, 100, generator=gen)

        def env_step(env=env, td=td, action=action) -> None:
            td.set("action", action)
            env.step(td)  # TorchRL's public step, as a rollout calls it

        cases[batch] = (lambda s=solver, T=T, src=source, f=fan_on: s(T, src, f), env_step)
        out[batch] = {"solver": [], "env": []}
    sim.step(sources[0], hi.ENV_DT)
    for _ in range(repeats):
        for batch, (solver_step, env_step) in cases.items():
            start = time.perf_counter()
            for k in range(fipy_steps):
                sim.step(sources[k % 3], hi.ENV_DT)
            fipy = fipy_steps / (time.perf_counter() - start)
            calls = max(2, (50 if quick else 200) // batch)
            for name, fn in (("solver", solver_step), ("env", env_step)):
                fn()
                start = time.perf_counter()
                for _ in range(calls):
                    fn()
                rate = batch * calls / (time.perf_counter() - start)
                out[batch][name].append(rate / fipy)
    return out


def measure(device: str, threads: list[int], quick: bool) -> list[dict]:
    """One row per (method, batch): ``runs`` maps the thread count (CPU) or ``"gpu"`` to
    ``(env-steps/s, copy bytes/s, GEMM flop/s)``."""
    sync = torch.cuda.synchronize if device == "cuda" else (lambda: None)
    repeats = 3 if quick else 10
    rows: dict[tuple[str, int], dict] = {}
    for n_threads in threads if device == "cpu" else [torch.get_num_threads()]:
        torch.set_num_threads(n_threads)
        bandwidth, peak = copy_bandwidth(device, repeats, sync), gemm_peak(device, repeats, sync)
        for method in METHODS:
            for batch in BATCHES:
                rate, substeps = solver_rate(method, batch, device, quick)
                row = rows.setdefault(
                    (method, batch),
                    {"device": device, "method": method, "batch": batch, "substeps": substeps},
                )
                row.setdefault("runs", {})[n_threads if device == "cpu" else "gpu"] = (
                    rate,
                    bandwidth,
                    peak,
                )
    return list(rows.values())


def best_run(row: dict) -> tuple[int | str, tuple[float, float, float]]:
    """The fastest run of a row: (thread count or ``"gpu"``, its measurements)."""
    return max(row["runs"].items(), key=lambda item: item[1][0])


def print_table(rows: list[dict], threads: list[int]) -> None:
    """The table: per-thread rates, then the best one against the two rooflines."""
    bytes_per_step = 3 * hi.N_CELLS**2 * torch.tensor([], dtype=torch.float32).element_size()
    rate_cols = " ".join(f"{f'{t} thr/s':>9}" for t in threads)
    print(
        f"{'device':6} {'method':11} {'batch':>5} {'substeps':>8} {rate_cols} {'best':>5} "
        f"{'steps/s':>9} {'GB/s':>6} {'of copy':>7} {'GFLOP/s':>7} {'of GEMM':>7}"
    )
    for row in rows:
        label, (rate, bandwidth, peak) = best_run(row)
        rates = " ".join(
            f"{row['runs'][t][0]:9.0f}" if t in row["runs"] else f"{'-':>9}" for t in threads
        )
        label = f"{label}thr" if row["device"] == "cpu" else label
        flops = rate * gemm_flops_per_step(row["method"])
        gemm = f"{flops / 1e9:7.1f} {flops / peak:7.1%}" if flops else f"{'-':>7} {'-':>7}"
        print(
            f"{row['device']:6} {row['method']:11} {row['batch']:5d} {row['substeps']:8d} "
            f"{rates} {label:>5} {rate:9.0f} {rate * bytes_per_step / 1e9:6.2f} "
            f"{rate * bytes_per_step / bandwidth:7.1%} {gemm}"
        )


def print_interleaved(ratios: dict[int, dict[str, list[float]]]) -> str:
    """The interleaved ratio table; returns the verdict line (env, batch 256, median)."""
    print("interleaved, 1 thread: env-steps/s relative to FiPy's single env (min / median)")
    print(f"{'batch':>5} {'solver / FiPy':>18} {'env / FiPy':>18}")
    for batch, r in ratios.items():
        cols = [f"{min(r[k]):8.0f} / {statistics.median(r[k]):7.0f}" for k in ("solver", "env")]
        print(f"{batch:5d} {cols[0]:>18} {cols[1]:>18}")
    ratio = statistics.median(ratios[TARGET_BATCH]["env"])
    outcome = "MEETS" if ratio >= TARGET_RATIO else "MISSES"
    return (
        f"verdict: the env at batch {TARGET_BATCH} (1 thread, interleaved median) is {ratio:.0f}x "
        f"FiPy -> {outcome} the {TARGET_RATIO:.0f}x target"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls and repeats")
    parser.add_argument(
        "--threads",
        default=f"1,{torch.get_num_threads()}",
        help="comma-separated CPU thread counts to measure (default: 1 and torch's default)",
    )
    args = parser.parse_args()
    threads = sorted({int(t) for t in args.threads.split(",")})
    default_threads = torch.get_num_threads()
    print(f"torch {torch.__version__}, {default_threads} CPU threads by default")
    rows = measure("cpu", threads, args.quick)
    torch.set_num_threads(default_threads)
    if torch.cuda.is_available():
        rows += measure("cuda", [default_threads], args.quick)
    print_table(rows, threads)
    print(
        "GB/s: compulsory traffic (read T and S, write T_next: 30 kB per env step) vs a 64 MiB "
        "copy; GFLOP/s: eigenbasis products (1.5 MFLOP per env step) vs a 1024^2 float32 GEMM"
    )
    line = print_interleaved(interleaved(3 if args.quick else 7, args.quick))
    torch.set_num_threads(default_threads)
    print(line)


if __name__ == "__main__":
    main()
