"""Env throughput next to the bare integrator: env steps/s for both envs at several batch sizes.

"env" = the full TorchRL step as a collector runs it (``step_and_maybe_reset``: action check
and clipping, adapter, sources, solver, reward, done flags, TensorDict packing, and the partial
resets at the horizon). "bare" = ``env.solver(T, source, fan)`` alone on the same shapes. The
ratio env/bare is the plumbing overhead (target < 2 at 256 envs); "ms" columns are per
batched step. Where the bare step is tiny (PDE Model's 10 x 10 grid: ~0.1 ms for 256 envs), the
fixed ~0.5-1 ms of Python per TorchRL step dominates the ratio.

    python benchmarks/bench_envs.py [--device cuda] [--steps 50] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import torch

from pdrl.envs import make_env

CASES = [("pde_model", 100, 0.1), ("heat_invader", 100, -0.1)]  # (env, k, constant action)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _rates(fns, steps: int, num_envs: int, device: torch.device, repeats: int) -> list[float]:
    """Env steps per second of each ``fn`` (one batched step per call): the best of
    ``repeats`` interleaved timings of ``steps`` calls, after a warm-up (robust to a busy,
    shared machine)."""
    best = [float("inf")] * len(fns)
    for fn in fns:
        for _ in range(5):
            fn()
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            _sync(device)
            start = time.perf_counter()
            for _ in range(steps):
                fn()
            _sync(device)
            best[i] = min(best[i], time.perf_counter() - start)
    return [steps * num_envs / t for t in best]


@torch.no_grad()
def bench(
    name: str, k: int, value: float, num_envs: int, steps: int, device: str, repeats: int
) -> list[float]:
    env = make_env(name, k, num_envs=num_envs, device=device, seed=0)
    td = env.reset()
    action = torch.full((num_envs, k), value, device=env.device)

    def env_step():
        nonlocal td
        td["action"] = action
        _, td = env.step_and_maybe_reset(td)

    field = env.field.clone()
    source = env.adapter(action)
    fan = torch.zeros(num_envs, device=env.device) if env.solver.has_velocity else None

    def bare_step():
        env.solver(field, source, fan)

    return _rates([bare_step, env_step], steps, num_envs, env.device, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--num-envs", type=int, nargs="*", default=[1, 64, 256])
    args = parser.parse_args()
    print(
        f"device={args.device}  torch threads={torch.get_num_threads()}  "
        f"best of {args.repeats} x {args.steps} steps"
    )
    header = (
        "env",
        "k",
        "num_envs",
        "bare steps/s",
        "env steps/s",
        "bare ms",
        "env ms",
        "env/bare",
    )
    print("{:<13} {:>4} {:>8} {:>13} {:>12} {:>8} {:>8} {:>8}".format(*header))
    for name, k, value in CASES:
        for n in args.num_envs:
            bare, full = bench(name, k, value, n, args.steps, args.device, args.repeats)
            ms = [1e3 * n / bare, 1e3 * n / full]  # per batched step
            print(
                f"{name:<13} {k:>4} {n:>8} {bare:>13,.0f} {full:>12,.0f} "
                f"{ms[0]:>8.3f} {ms[1]:>8.3f} {bare / full:>8.2f}"
            )


if __name__ == "__main__":
    main()
