"""Seed populations: seed-steps/s of one population of N members against N single runs.

    python benchmarks/bench_population.py                # N = 1, 5, 30, 50 (ddpg_ad, k=100)
    python benchmarks/bench_population.py --quick        # N = 1, 5, 30
    python benchmarks/bench_population.py --device cuda  # the same table on a GPU
    python benchmarks/bench_population.py --quick model.critic=concat algo.local_channels=0

A seed-step is one env step plus one gradient update of one member (the training loop's unit:
``updates_per_step = 1``). For each (env, N) it builds the real pipeline of ``python -m pdrl.run
population=N`` and times one exploring episode of every member (one batched rollout) and
``--updates`` updates of every member. ``N`` sequential single runs cost ``N`` times one single
run (a member's work does not depend on its seed), so the speed-up at N is
``seed-steps/s(N) / seed-steps/s(1)``. Every (env, N) is measured once per repeat, the repeats
interleaved in this one process (the machine's load hits every row alike); the table gives
the min and median over ``--repeats`` and the same torch thread count for every row.

Both ``train.member_batching`` paths are measured, interleaved the same way: ``loop`` (each
member's modules in turn, ``auto``'s choice on CPU) and ``vmap`` (one ``torch.func.vmap`` over
the stacked weights, ``auto``'s choice on CUDA).

The ceiling line bounds what any batching of the members could reach. One single run's update
is also timed at ``algo.batch_size=1``: that time is an upper bound on the update's cost that
does not grow with the batch (Python, dispatch, optimiser bookkeeping), the only part a
population can share among its members. Everything else (the arithmetic and memory traffic of
``batch_size`` samples) each member pays in full. Sharing that fixed cost ``F`` perfectly over
``N`` members, with the population's own measured rollout cost ``R(N)``, gives the bound
``(R(1) + U(1)) / (R(N) + U(1) - F + F / N)``.

Checks (PASS/FAIL, exit status 1 on a FAIL): speed-up at N=30 >= 5x on pde_model k=100 and
>= 2x on heat_invader k=100 (the targets of the seed-population issue).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import torch
from common import build, check, collect, run_spec

from pdrl.train.components import PopulationPolicy

CELLS = (("pde_model", 100), ("heat_invader", 100))
TARGETS = {"pde_model": 5.0, "heat_invader": 2.0}  # speed-up at N=30
BATCHINGS = ("loop", "vmap")  # train.member_batching


class Bench:
    """A population of ``n`` with one warm-up episode in its replay."""

    def __init__(
        self,
        env: str,
        k: int,
        n: int,
        device: str,
        batching: str,
        extra: tuple[str, ...] = (),
        batch_size: int | None = None,
    ) -> None:
        self.spec = spec = run_spec(
            f"env={env}",
            f"action_dim={k}",
            "algo=ddpg_ad",
            f"population={n}",
            f"device={device}",
            f"train.member_batching={batching}",
            "train.episodes=3",  # replay capacity: 3 episodes per member
            "algo.warmup_episodes=1",
            *extra,
            *(() if batch_size is None else (f"algo.batch_size={batch_size}",)),
        )
        self.pop, self.updater = build(spec)
        collect(self.pop, PopulationPolicy(self.pop, mode="random"), spec.horizon)
        self.updater.update(4, episode=1)  # warm-up (allocations, caches)

    def seed_step_seconds(self, updates: int) -> tuple[float, float]:
        """Seconds per seed-step of the rollout, ``rollout / (N T)``, and of the updates,
        ``updates / (N U)``."""
        n, horizon = self.pop.size, self.spec.horizon
        rollout = collect(self.pop, PopulationPolicy(self.pop), horizon)
        t0 = time.perf_counter()
        self.updater.update(updates, episode=2)
        if self.pop.device.startswith("cuda"):
            torch.cuda.synchronize()
        update = time.perf_counter() - t0
        return rollout / (n * horizon), update / (n * updates)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="N = 1, 5, 30 only")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--updates", type=int, default=8, help="updates per member per repeat")
    parser.add_argument(
        "overrides", nargs="*", help="extra config overrides, e.g. model.critic=concat"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    sizes = (1, 5, 30) if args.quick else (1, 5, 30, 50)
    print(
        f"device {args.device}; torch threads {torch.get_num_threads()}; algo ddpg_ad; "
        f"{args.repeats} interleaved repeats of 1 episode + {args.updates} updates per member; "
        f"overrides {args.overrides or 'none'}"
    )
    keys = [(env, k, n, b) for env, k in CELLS for n in sizes for b in BATCHINGS]
    benches = {key: Bench(*key[:3], args.device, key[3], tuple(args.overrides)) for key in keys}
    for env, k in CELLS:  # the single run's update at batch size 1: its batch-free cost
        benches[(env, k, "batch 1")] = Bench(
            env, k, 1, args.device, "loop", tuple(args.overrides), batch_size=1
        )
    parts: dict[tuple, list[tuple[float, float]]] = {key: [] for key in benches}
    for _ in range(args.repeats):
        for key, bench in benches.items():
            parts[key].append(bench.seed_step_seconds(args.updates))
    times = {key: [sum(p) for p in ps] for key, ps in parts.items()}
    header = (
        f"{'env':13s} {'k':>4s} {'N':>3s} {'batching':8s} {'seed-steps/s min':>17s} "
        f"{'median':>8s} {'speed-up min':>13s} {'median':>7s}"
    )
    print(header)
    print("-" * len(header))
    ok = True
    for env, k in CELLS:
        single = times[(env, k, 1, "loop")]  # one run: what N sequential runs repeat N times
        for n in sizes:
            for b in BATCHINGS:
                t = times[(env, k, n, b)]
                up_min = min(single) / min(t)
                up_median = statistics.median(single) / statistics.median(t)
                print(
                    f"{env:13s} {k:4d} {n:3d} {b:8s} {1 / min(t):17.1f} "
                    f"{1 / statistics.median(t):8.1f} {up_min:12.2f}x {up_median:6.2f}x"
                )
        if 30 in sizes:
            fixed = statistics.median(u for _, u in parts[(env, k, "batch 1")])
            single_update = statistics.median(u for _, u in parts[(env, k, 1, "loop")])
            rollout = min(
                statistics.median(r for r, _ in parts[(env, k, 30, b)]) for b in BATCHINGS
            )
            bound = statistics.median(single) / (rollout + single_update - fixed + fixed / 30)
            print(
                f"  {env} update {1e3 * single_update:.1f} ms, of it at most {1e3 * fixed:.1f} ms "
                f"batch-free (batch_size=1); ceiling of any batching at N=30: {bound:.2f}x"
            )
            best = max(
                statistics.median(single) / statistics.median(times[(env, k, 30, b)])
                for b in BATCHINGS
            )
            ok &= check(
                best >= TARGETS[env],
                f"  {env} speed-up at N=30 (median, best batching): {best:.2f}x "
                f"(target >= {TARGETS[env]:.0f}x)",
            )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
