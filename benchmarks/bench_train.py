"""Training throughput of every registered algorithm at the paper's action dimensions.

    python benchmarks/bench_train.py            # all paper dims, 3 x 100 updates each
    python benchmarks/bench_train.py --quick    # k = 36 and 256 (PDE Model), 200 (Heat Invader)

For each env x k x algo (``pdrl.algorithms.ALGO_NAMES``) it builds the real pipeline from the
Hydra config (the same ``build_population`` / ``PopulationPolicy`` / ``make_learner`` as
``python -m pdrl.run``, one member), and prints env-steps/s of a rollout (policy + noise + env
step), updates/s, the per-update time breakdown (replay sample, loss+backward, optimiser,
target update), and the implied wall time of one paper-length run (200 episodes x 50 steps,
one update per step, plus collection; evaluation and checkpoints add ~2-5 %). Times are the
best of 3 repeats (robust to other load on a shared machine), on ``--threads`` torch threads
(default 1).

The table's rows are measured one after the other (absolute numbers, not for ratios). Checks
in the same run (printed as PASS/FAIL; exit status 1 on a FAIL):
* ``ddpg_ad`` per update at k=200 (Heat Invader, same CNN encoder) <= 1.5 x ``ddpg``'s, the
  two timed back to back in each of 5 repeats (min and median of the ratios);
* ``ddpg_sep``'s ensemble heads (forward + backward, batch 64, k=256) >= 10 x faster than a
  Python loop over ``k`` separate ``nn.Sequential`` heads with the same weights, the two
  timed back to back in each of 5 repeats (min and median of the ratios; median checked).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import torch
from common import build, check, collect, run_spec

from pdrl.agents import SharedInputEnsemble
from pdrl.algorithms import ALGO_NAMES
from pdrl.train.components import PopulationPolicy

PAPER = [("pde_model", k) for k in (36, 100, 256)] + [
    ("heat_invader", k) for k in (25, 50, 100, 200)
]
QUICK = [("pde_model", 36), ("pde_model", 256), ("heat_invader", 200)]
ALGOS = ALGO_NAMES
PHASES = ("sample", "loss_backward", "optimizer", "target_update")
PAPER_FRAMES = 200 * 50


def measure(env: str, k: int, algo: str, updates: int) -> dict[str, float]:
    """Seconds per collected env step and per update (+ phases), best of 3 repeats."""
    spec = run_spec(f"env={env}", f"action_dim={k}", f"algo={algo}")
    pop, upd = build(spec)
    collect(pop, PopulationPolicy(pop, mode="random"), spec.horizon)  # the warm-up episode
    explore = PopulationPolicy(pop)
    step_s = [collect(pop, explore, spec.horizon) / spec.horizon for _ in range(3)]
    upd.update(16, episode=1)  # warm-up
    best: dict[str, float] | None = None
    for _ in range(3):
        upd.timings.clear()
        t0 = time.perf_counter()
        upd.update(updates, episode=1)
        total = (time.perf_counter() - t0) / updates
        if best is None or total < best["update"]:
            best = {"update": total, **{p: upd.timings[p] / updates for p in PHASES}}
    return {"step": min(step_s), **best}


def ad_vs_ddpg(env: str, k: int, updates: int, repeats: int = 5) -> list[float]:
    """Per-repeat ratios of ``ddpg_ad``'s to ``ddpg``'s seconds per update, the two timed
    back to back in each repeat (interleaved: machine load hits both alike)."""
    updaters = {}
    for algo in ("ddpg", "ddpg_ad"):
        spec = run_spec(f"env={env}", f"action_dim={k}", f"algo={algo}", "train.episodes=6")
        pop, updaters[algo] = build(spec)
        collect(pop, PopulationPolicy(pop, mode="random"), spec.horizon)
        updaters[algo].update(8, episode=1)  # warm-up
    ratios = []
    for _ in range(repeats):
        seconds = {}
        for algo, upd in updaters.items():
            t0 = time.perf_counter()
            upd.update(updates, episode=1)
            seconds[algo] = time.perf_counter() - t0
        ratios.append(seconds["ddpg_ad"] / seconds["ddpg"])
    return ratios


def ensemble_vs_loop(
    k: int = 256, h: int = 128, m: int = 8, batch: int = 64, calls: int = 20, repeats: int = 5
) -> list[float]:
    """Per-repeat speed-ups of :class:`SharedInputEnsemble` over a Python loop of ``k`` heads
    (fwd+bwd, ``calls`` each), the two timed back to back in each repeat (interleaved)."""
    torch.manual_seed(0)
    ens = SharedInputEnsemble(h, m, k)
    heads = torch.nn.ModuleList(ens.member(i) for i in range(k))
    x = torch.randn(batch, h, requires_grad=True)
    variants = {
        "loop": lambda: torch.cat([head(x) for head in heads], dim=-1).sum().backward(),
        "ensemble": lambda: ens(x).sum().backward(),
    }
    for fn in variants.values():
        fn()  # warm-up
    ratios = []
    for _ in range(repeats):
        seconds = {}
        for name, fn in variants.items():
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            seconds[name] = time.perf_counter() - t0
        ratios.append(seconds["loop"] / seconds["ensemble"])
    return ratios


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="3 settings, 40 updates each")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    settings, updates = (QUICK, 40) if args.quick else (PAPER, 100)
    print(f"torch threads: {torch.get_num_threads()}; times: best of 3 x {updates} updates")
    header = (
        f"{'env':13s} {'k':>4s} {'algo':9s} {'steps/s':>8s} {'upd/s':>7s} {'ms/upd':>7s} "
        f"{'collect':>8s} {'sample':>7s} {'loss+bw':>8s} {'optim':>6s} {'target':>7s} "
        f"{'200ep s':>8s}"
    )
    print(header)
    print("-" * len(header))
    results = {}
    for env, k in settings:
        for algo in ALGOS:
            r = results[(env, k, algo)] = measure(env, k, algo, updates)
            ms = {p: 1e3 * r[p] for p in ("step", "update", *PHASES)}
            print(
                f"{env:13s} {k:4d} {algo:9s} {1 / r['step']:8.0f} {1 / r['update']:7.0f} "
                f"{ms['update']:7.2f} {ms['step']:8.2f} {ms['sample']:7.2f} "
                f"{ms['loss_backward']:8.2f} {ms['optimizer']:6.2f} {ms['target_update']:7.2f} "
                f"{PAPER_FRAMES * (r['step'] + r['update']):8.0f}"
            )
    print("(collect = ms per env step incl. policy and noise; sample..target = ms per update)")
    ok = True
    ratios = ad_vs_ddpg("heat_invader", 200, updates)
    ratio = statistics.median(ratios)
    ok &= check(
        ratio <= 1.5,
        f"ddpg_ad / ddpg per update, heat_invader k=200, interleaved x{len(ratios)}: "
        f"min {min(ratios):.2f}x, median {ratio:.2f}x (<= 1.5x)",
    )
    speedups = ensemble_vs_loop()
    speedup = statistics.median(speedups)
    ok &= check(
        speedup >= 10,
        f"ddpg_sep ensemble vs Python loop of 256 heads (fwd+bwd, batch 64), interleaved "
        f"x{len(speedups)}: min {min(speedups):.1f}x, median {speedup:.1f}x faster (>= 10x)",
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
