"""Seed populations: seed-steps/s of one population of N members against N single runs.

    python benchmarks/bench_population.py                # N = 1, 5, 30, 50 (ddpg_ad, k=100)
    python benchmarks/bench_population.py --quick        # N = 1, 5, 30
    python benchmarks/bench_population.py --device cuda  # the same table on a GPU

A seed-step is one env step plus one gradient update of one member (the training loop's unit:
``updates_per_step = 1``). For each (env, N) it builds the real pipeline of ``python -m pdrl.run
population=N`` and times one exploring episode of every member (one batched rollout) and
``--updates`` updates of every member. ``N`` sequential single runs cost ``N`` times one single
run (a member's work does not depend on its seed), so the speed-up at N is
``seed-steps/s(N) / seed-steps/s(1)``. Every (env, N) is measured once per repeat, the repeats
interleaved in this one process (the machine's load hits every row alike); the table gives
the min and median over ``--repeats`` and the same torch thread count for every row.

Also measured, interleaved the same way: the networks' forward + backward for N members as N
plain module calls (what the trainer does) against one ``torch.func.vmap`` over their stacked
weights (``stack_module_state`` + ``functional_call``), the alternative the trainer rejects.

Checks (PASS/FAIL, exit status 1 on a FAIL): speed-up at N=30 >= 5x on pde_model k=100 and
>= 2x on heat_invader k=100 (the targets of the seed-population issue).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import torch
from common import collect, run_spec
from torch.func import functional_call, stack_module_state, vmap

from pdrl.train.components import PopulationPolicy, PopulationUpdater, build_population

CELLS = (("pde_model", 100), ("heat_invader", 100))
TARGETS = {"pde_model": 5.0, "heat_invader": 2.0}  # speed-up at N=30


class Bench:
    """A population of ``n`` with one warm-up episode in its replay."""

    def __init__(self, env: str, k: int, n: int, device: str) -> None:
        self.spec = spec = run_spec(
            f"env={env}",
            f"action_dim={k}",
            "algo=ddpg_ad",
            f"population={n}",
            f"device={device}",
            "train.episodes=3",  # replay capacity: 3 episodes per member
            "algo.warmup_episodes=1",
        )
        self.pop = build_population(spec)
        self.updater = PopulationUpdater(self.pop)
        collect(self.pop, PopulationPolicy(self.pop, mode="random"), spec.horizon)
        self.updater.update(4, episode=1)  # warm-up (allocations, caches)

    def seed_step_seconds(self, updates: int) -> float:
        """Seconds per seed-step: (rollout / (N T)) + (updates / (N U))."""
        n, horizon = self.pop.size, self.spec.horizon
        rollout = collect(self.pop, PopulationPolicy(self.pop), horizon)
        t0 = time.perf_counter()
        self.updater.update(updates, episode=2)
        if self.pop.device.startswith("cuda"):
            torch.cuda.synchronize()
        update = time.perf_counter() - t0
        return rollout / (n * horizon) + update / (n * updates)


def networks_loop_vs_vmap(bench: Bench, repeats: int) -> tuple[float, float]:
    """Seconds (min over repeats) of actor + critic forward/backward for every member on one
    batch of 64: as N module calls, and as one vmap over stacked weights."""
    pop = bench.pop
    actors = [a.module for a in pop.actors]
    critics = [c.module for c in pop.critics]
    params_a, _ = stack_module_state(actors)
    params_c, _ = stack_module_state(critics)
    buffers_a = dict(actors[0].named_buffers())
    buffers_c = dict(critics[0].named_buffers())
    obs = torch.randn(pop.size, 64, *pop.field_shape, device=pop.device)
    desc = pop.descriptors

    def loop() -> None:
        total = 0.0
        for i in range(pop.size):
            total = total + critics[i](obs[i], actors[i](obs[i], desc)).mean()
        total.backward()

    def one(pa, pc, o):
        action = functional_call(actors[0], (pa, buffers_a), (o, desc))
        return functional_call(critics[0], (pc, buffers_c), (o, action)).mean()

    def stacked() -> None:
        vmap(one)(params_a, params_c, obs).sum().backward()

    times = {"loop": [], "vmap": []}
    for _ in range(repeats):
        for name, fn in (("loop", loop), ("vmap", stacked)):
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return min(times["loop"]), min(times["vmap"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="N = 1, 5, 30 only")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--updates", type=int, default=8, help="updates per member per repeat")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    sizes = (1, 5, 30) if args.quick else (1, 5, 30, 50)
    print(
        f"device {args.device}; torch threads {torch.get_num_threads()}; algo ddpg_ad; "
        f"{args.repeats} interleaved repeats of 1 episode + {args.updates} updates per member"
    )
    benches = {(env, n): Bench(env, k, n, args.device) for env, k in CELLS for n in sizes}
    times: dict[tuple[str, int], list[float]] = {key: [] for key in benches}
    for _ in range(args.repeats):
        for key, bench in benches.items():
            times[key].append(bench.seed_step_seconds(args.updates))
    header = (
        f"{'env':13s} {'k':>4s} {'N':>3s} {'seed-steps/s min':>17s} {'median':>8s} "
        f"{'speed-up min':>13s} {'median':>7s}"
    )
    print(header)
    print("-" * len(header))
    ok = True
    for env, k in CELLS:
        single = times[(env, 1)]
        for n in sizes:
            t = times[(env, n)]
            fast, mid = 1 / min(t), 1 / statistics.median(t)
            up_min = min(single) / min(t)
            up_median = statistics.median(single) / statistics.median(t)
            print(
                f"{env:13s} {k:4d} {n:3d} {fast:17.1f} {mid:8.1f} {up_min:12.2f}x {up_median:6.2f}x"
            )
        if 30 in sizes:
            up = statistics.median(single) / statistics.median(times[(env, 30)])
            passed = up >= TARGETS[env]
            ok &= passed
            print(
                f"  {env} speed-up at N=30 (median): {up:.2f}x (target >= {TARGETS[env]:.0f}x) "
                f"{'PASS' if passed else 'FAIL'}"
            )
    for env, _ in CELLS:
        n = max(sizes)
        loop, stacked = networks_loop_vs_vmap(benches[(env, n)], args.repeats)
        print(
            f"networks fwd+bwd, {env} N={n}: loop {1e3 * loop:.1f} ms, vmap {1e3 * stacked:.1f} ms "
            f"(vmap / loop = {stacked / loop:.2f})"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
