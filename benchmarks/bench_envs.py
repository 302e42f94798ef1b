"""Env throughput next to the bare integrator: env steps/s for both envs at several batch sizes.

"env" = the full TorchRL step as a collector runs it (``step_and_maybe_reset``: action check
and clipping, adapter, sources, solver, reward, done flags, TensorDict packing, and the partial
resets at the horizon). "bare" = ``env.solver(T, source, fan)`` alone on the same shapes. The
ratio env/bare is the plumbing overhead (target < 2 at 256 envs); "ms" columns are per batched
step. "floor" = ``step_and_maybe_reset`` of a null ``EnvBase`` with the same specs, batch size
and horizon whose ``_step`` only packs ready-made tensors: TorchRL's own fixed cost per step.
"ideal" = the same null env whose ``_step`` also advances the field with the solver (no
adapter, reward, action check or resets): the best any TorchRL env around this solver can do,
so ideal/bare is the lower bound of env/bare (above ``1 + floor / bare``, because the solver
runs slower on a fresh state between TorchRL calls than in a tight loop on hot inputs).

Threads: 1 by default, as a training run uses (a 2-thread OpenMP kernel also stalls whenever
the other core is busy on a shared machine).

    python benchmarks/bench_envs.py [--device cuda] [--threads 2] [--steps 50] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from pdrl.compat import new_tensordict
from pdrl.envs import make_env
from pdrl.envs.base import FieldControlEnv

CASES = [("pde_model", 100, 0.1), ("heat_invader", 100, -0.1)]  # (env, k, constant action)


class NullEnv(EnvBase):
    """``env``'s specs, batch size and horizon, with a ``_step``/``_reset`` that return the
    tensors of one real step (TorchRL's per-step cost), after calling ``physics()`` if given."""

    def __init__(self, env: FieldControlEnv, sample: TensorDictBase, physics=None) -> None:
        super().__init__(device=env.device, batch_size=env.batch_size)
        self._physics = physics
        self.observation_spec = env.observation_spec.clone()
        self.action_spec = env.action_spec.clone()
        self.reward_spec = env.reward_spec.clone()
        self.done_spec = env.done_spec.clone()
        self._sample = sample.exclude("done", "terminated", "truncated")
        self._not_done = torch.zeros_like(sample["done"])
        self._horizon, self._t = env.horizon, 0

    def _pack(self) -> TensorDict:
        done = ~self._not_done if self._t >= self._horizon else self._not_done
        out = {**self._sample, "done": done, "terminated": self._not_done, "truncated": done}
        return new_tensordict(out, self.batch_size, self.device)  # as the real env packs

    def _step(self, tensordict: TensorDictBase) -> TensorDict:
        if self._physics is not None:
            self._physics()
        self._t += 1
        return self._pack()

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDict:
        self._t = 0
        return self._pack().exclude("reward")

    def _set_seed(self, seed: int | None) -> None:
        pass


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


def _collector_step(env: EnvBase, action: torch.Tensor):
    """A closure running ``env.step_and_maybe_reset`` with ``action``, as a collector does."""
    td = env.reset()

    def step():
        nonlocal td
        td["action"] = action
        _, td = env.step_and_maybe_reset(td)

    return step


@torch.no_grad()
def bench(
    name: str, k: int, value: float, num_envs: int, steps: int, device: str, repeats: int
) -> list[float]:
    """Steps/s of (bare solver, full env, null env, null env + solver) for one case."""
    env = make_env(name, k, num_envs=num_envs, device=device, seed=0)
    action = torch.full((num_envs, k), value, device=env.device)
    env.reset()
    field = env.field.clone()
    source = env.adapter(action)
    fan = torch.zeros(num_envs, device=env.device) if env.solver.has_velocity else None

    def bare_step():
        env.solver(field, source, fan)

    state = field.clone()

    def solver_step():
        nonlocal state
        state = env.solver(state, source, fan)

    sample = env.step(env.reset().set("action", action))["next"]
    null, ideal = NullEnv(env, sample), NullEnv(env, sample, physics=solver_step)
    fns = [bare_step, *(_collector_step(e, action) for e in (env, null, ideal))]
    return _rates(fns, steps, num_envs, env.device, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1: as training)")
    parser.add_argument("--num-envs", type=int, nargs="*", default=[1, 64, 256])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(
        f"device={args.device}  torch threads={torch.get_num_threads()}  "
        f"best of {args.repeats} x {args.steps} steps"
    )
    header = ("env", "k", "num_envs", "bare steps/s", "env steps/s", "bare ms", "env ms")
    header += ("floor ms", "ideal ms", "env/bare", "ideal/bare")
    print("{:<13} {:>4} {:>8} {:>13} {:>12} {:>8} {:>8} {:>9} {:>9} {:>8} {:>10}".format(*header))
    for name, k, value in CASES:
        for n in args.num_envs:
            rates = bench(name, k, value, n, args.steps, args.device, args.repeats)
            bare, full = rates[:2]
            ms = [1e3 * n / rate for rate in rates]  # per batched step
            print(
                f"{name:<13} {k:>4} {n:>8} {bare:>13,.0f} {full:>12,.0f} {ms[0]:>8.3f} "
                f"{ms[1]:>8.3f} {ms[2]:>9.3f} {ms[3]:>9.3f} {ms[1] / ms[0]:>8.2f} "
                f"{ms[3] / ms[0]:>10.2f}"
            )


if __name__ == "__main__":
    main()
