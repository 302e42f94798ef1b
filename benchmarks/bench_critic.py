"""Per-update cost of the critics and of ddpg_ad's local read-out, side by side.

    python benchmarks/bench_critic.py               # heat_invader k=200 and k=100, pde_model k=100
    python benchmarks/bench_critic.py --quick       # heat_invader k=200 only, fewer repeats

Each setting builds the real pipeline (``build_population`` + the algorithm's learner from
``make_learner``, one member, as ``python -m pdrl.run``) for every variant below, fills the
replay with two episodes, then times the variants INTERLEAVED: repeat r runs ``--updates``
updates of variant 1, then of variant 2, ..., so machine load hits every variant alike.
Printed: ms per update (min and median over the repeats) and each variant's ratio to the
paper-literal ``concat`` critic, on ``--threads`` threads (default 1, as training uses).

Variants (algo ``ddpg_ad`` unless named): ``concat`` (DDPG's flat critic, no local read-out:
the previous default), ``field`` (field critic, no local read-out), ``field+local`` (today's
default), and ``ddpg field`` (the field critic under the flat ddpg actor).
Check (PASS/FAIL, exit status 1 on a FAIL): the field critic costs at most 2x the ``concat``
critic per update at heat_invader k=200, the same actor on both sides (``field`` vs
``concat``). The default ``ddpg_ad`` (``field+local``) adds the cost of its local read-out on
top; its ratio is printed beside it.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import torch
from common import build, check, collect, run_spec

from pdrl.train.components import PopulationPolicy
from pdrl.train.learners.base import Learner

VARIANTS = {
    "concat": ("algo=ddpg_ad", "model.critic=concat", "algo.local_channels=0"),
    "field": ("algo=ddpg_ad", "model.critic=field", "algo.local_channels=0"),
    "field+local": ("algo=ddpg_ad", "model.critic=field"),
    "ddpg field": ("algo=ddpg", "model.critic=field"),
}
SETTINGS = [("heat_invader", 200), ("heat_invader", 100), ("pde_model", 100)]


def build_updater(env: str, k: int, overrides: tuple[str, ...]) -> Learner:
    """The learner of a one-member population with two random-action episodes in its replay."""
    spec = run_spec(f"env={env}", f"action_dim={k}", *overrides)
    pop, upd = build(spec)
    collect(pop, PopulationPolicy(pop, mode="random"), 2 * spec.horizon)
    upd.update(8, episode=1)  # warm-up (allocator, caches)
    return upd


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="heat_invader k=200, 3 repeats")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--updates", type=int, default=30, help="updates per timed repeat")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    settings, repeats = (SETTINGS[:1], 3) if args.quick else (SETTINGS, args.repeats)
    print(
        f"torch threads {torch.get_num_threads()}; {repeats} interleaved repeats x "
        f"{args.updates} updates; ms per update (min / median), ratio of medians to concat"
    )
    ok = True
    for env, k in settings:
        updaters = {name: build_updater(env, k, o) for name, o in VARIANTS.items()}
        times: dict[str, list[float]] = {name: [] for name in VARIANTS}
        for _ in range(repeats):
            for name, upd in updaters.items():
                t0 = time.perf_counter()
                upd.update(args.updates, episode=1)
                times[name].append(1e3 * (time.perf_counter() - t0) / args.updates)
        base = statistics.median(times["concat"])
        print(f"\n{env} k={k}")
        print(f"{'variant':14s} {'min':>7s} {'median':>7s} {'ratio':>6s}")
        for name, ts in times.items():
            med = statistics.median(ts)
            print(f"{name:14s} {min(ts):7.2f} {med:7.2f} {med / base:6.2f}")
        if (env, k) == ("heat_invader", 200):
            ratio = statistics.median(times["field"]) / base
            ok &= check(
                ratio <= 2.0, f"field / concat critic at heat_invader k=200: {ratio:.2f}x (<= 2x)"
            )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
