"""Pictures of the envs: the temperature field with the actuator partition and the invaders.

:func:`render_frame` draws one env of a batch as an RGB array (matplotlib's Agg canvas; no
pyplot, no display needed); :func:`write_episode` runs one episode under a policy and writes it
as a GIF (or any format imageio knows from the suffix, e.g. ``.mp4`` with imageio-ffmpeg).

``python -m pdrl.render`` writes ``docs/img/heat_invader_frame.png`` (the README frame) and,
with ``--gif``, an episode of the proportional controller.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from pdrl.envs import ENV_NAMES, make_env
from pdrl.envs.actuators import Layout
from pdrl.envs.base import FieldControlEnv
from pdrl.envs.heat_invader import HeatInvaderEnv


def partition_edges(layout: Layout) -> np.ndarray:
    """Segments ``(n, 2, 2)`` (normalised ``(x, y)`` end points) of the cell faces that separate
    two different actuator regions."""
    labels = layout.labels.numpy()
    h, w = labels.shape
    i, j = np.nonzero(labels[:, 1:] != labels[:, :-1])  # vertical faces at x = (j + 1) / w
    vertical = np.stack([[(j + 1) / w, i / h], [(j + 1) / w, (i + 1) / h]], axis=0)
    i, j = np.nonzero(labels[1:, :] != labels[:-1, :])  # horizontal faces at y = (i + 1) / h
    horizontal = np.stack([[j / w, (i + 1) / h], [(j + 1) / w, (i + 1) / h]], axis=0)
    return np.concatenate([vertical, horizontal], axis=-1).transpose(2, 0, 1)


def render_frame(
    env: FieldControlEnv,
    index: int = 0,
    title: str | None = None,
    vmax: float | None = None,
    size_inches: float = 4.5,
    dpi: int = 100,
) -> np.ndarray:
    """RGB ``(height, width, 3)`` uint8 picture of env ``index``'s current field.

    Shows the field (diverging colours, symmetric range ``vmax``; default: 2 x ``T*`` on Heat
    Invader, 1 on PDE Model), the actuator partition boundaries and descriptors, and on Heat
    Invader the ``|T| = T*`` contour and the invaders (crosses).
    """
    field = env.field[index].detach().cpu().numpy()
    heat_invader = isinstance(env, HeatInvaderEnv)
    if vmax is None:
        vmax = 2.0 * env.comfort_threshold if heat_invader else 1.0
    fig = Figure(figsize=(size_inches, size_inches), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.11, 0.1, 0.68, 0.8))
    image = ax.imshow(
        field,
        origin="lower",
        extent=(0, 1, 0, 1),
        cmap="coolwarm",
        vmin=-vmax,
        vmax=vmax,
        interpolation="nearest",
    )
    fig.colorbar(image, cax=fig.add_axes((0.82, 0.1, 0.035, 0.8)), label="T")
    ax.add_collection(LineCollection(partition_edges(env.layout), colors="k", linewidths=0.5))
    centres = env.layout.centres.numpy()
    ax.scatter(centres[:, 0], centres[:, 1], s=4, c="k", marker=".")
    if heat_invader:
        h, w = field.shape
        x, y = (np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h
        ax.contour(x, y, np.abs(field), levels=[env.comfort_threshold], colors="k", linewidths=1.2)
        positions, amplitudes = env.invaders()
        active = amplitudes[index].cpu() > 0
        p = positions[index].cpu()[active].numpy()
        ax.scatter(p[:, 0], p[:, 1], s=120, c="gold", marker="X", edgecolors="k")
    ax.set(xlim=(0, 1), ylim=(0, 1), xlabel="x", ylabel="y")
    ax.set_title(title or f"{type(env).__name__}  k={env.action_dim}", fontsize=9)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


@torch.no_grad()
def write_episode(
    env: FieldControlEnv, policy, path: str | Path, index: int = 0, fps: int = 10
) -> Path:
    """Reset ``env``, run ``env.horizon`` steps of ``policy`` and write env ``index``'s episode
    (initial frame + one per step, titled with step, reward and fan state) to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    td = env.reset()
    frames = [render_frame(env, index, title="step 0")]
    for t in range(1, env.horizon + 1):
        out = env.step(policy(td))["next"]
        title = f"step {t}  reward {float(out['reward'][index]):.3f}"
        if "fan_on" in out:
            title += f"  fan {'ON' if bool(out['fan_on'][index]) else 'off'}"
        frames.append(render_frame(env, index, title=title))
        td = out
    iio.imwrite(path, np.stack(frames), duration=1000 / fps, loop=0)
    return path


def main(argv: list[str] | None = None) -> None:
    from pdrl.baselines import proportional

    parser = argparse.ArgumentParser(description="Render a frame / an episode of a pdrl env.")
    parser.add_argument("--env", choices=ENV_NAMES, default="heat_invader")
    parser.add_argument("--action-dim", type=int, default=100)
    parser.add_argument("--seed", type=int, default=5, help="5: an episode with two invaders")
    parser.add_argument("--steps", type=int, default=20, help="steps before the PNG frame")
    parser.add_argument("--png", default="docs/img/heat_invader_frame.png")
    parser.add_argument("--gif", default=None, help="also write a whole episode here")
    args = parser.parse_args(argv)
    env = make_env(args.env, args.action_dim, seed=args.seed)
    policy = proportional(env)
    td = env.reset()
    for _ in range(args.steps):
        td = env.step(policy(td))["next"]
    Path(args.png).parent.mkdir(parents=True, exist_ok=True)
    title = f"{args.env}, k={args.action_dim}, proportional control, step {args.steps}"
    iio.imwrite(args.png, render_frame(env, title=title))
    print(f"wrote {args.png}")
    if args.gif:
        print(f"wrote {write_episode(env, policy, args.gif)}")


if __name__ == "__main__":
    main()
