"""Pictures of the envs: the temperature field with the actuator partition and the invaders.

:func:`render_frame` draws one env of a batch as an RGB array (matplotlib's Agg canvas; no
pyplot, no display needed), :func:`render_control` the same beside the map of an action;
:func:`write_episode` runs one episode under a policy and writes it as a GIF (or any format
imageio knows from the suffix, e.g. ``.mp4`` with imageio-ffmpeg).

Colours: a diverging map on a symmetric range ``[-vmax, vmax]`` that fits the data
(:func:`colour_limit`: ``max |T|`` rounded up, at least ``2 T*`` on Heat Invader; a GIF uses one
range for the whole episode). On Heat Invader the comfort threshold is drawn as the contours
``T = T*`` (solid) and ``T = -T*`` (dashed) and the same lines on the colour bar.

``python -m pdrl.render`` writes ``docs/img/heat_invader_frame.png`` (the README frame) and,
with ``--gif``, an episode of the proportional controller.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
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


#: Mantissas of the "nice" colour limits (times a power of ten).
_NICE = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)


def nice_ceil(x: float) -> float:
    """The smallest ``m * 10^e >= x`` with ``m`` in 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 (``x > 0``)."""
    exponent = math.floor(math.log10(x))
    return next(m * 10.0**exponent for m in _NICE if m * 10.0**exponent >= x * (1 - 1e-12))


def colour_limit(env: FieldControlEnv, fields: np.ndarray) -> float:
    """Symmetric colour limit for ``fields`` of ``env``: the largest ``|T|`` rounded up by
    :func:`nice_ceil` (so nothing saturates), and on Heat Invader at least ``2 T*`` (so the
    comfort band ``|T| <= T*`` fills at most the middle half of the colour bar)."""
    floor = 2.0 * env.params.comfort_threshold if isinstance(env, HeatInvaderEnv) else 0.0
    return nice_ceil(max(float(np.abs(fields).max()), floor, 1e-6))


@dataclass(frozen=True)
class Snapshot:
    """What a frame shows of one env at one time: its field ``(H, W)``, the active invaders'
    positions ``(n, 2)`` (empty on PDE Model) and a title."""

    field: np.ndarray
    invaders: np.ndarray
    title: str


def snapshot(env: FieldControlEnv, index: int = 0, title: str | None = None) -> Snapshot:
    """The current state of env ``index`` of the batch, copied to numpy."""
    field = env.field[index].detach().cpu().numpy().copy()  # independent of the env tensor
    invaders = np.zeros((0, 2))
    if isinstance(env, HeatInvaderEnv):
        positions, amplitudes = env.invaders()
        invaders = positions[index].cpu()[amplitudes[index].cpu() > 0].numpy()
    return Snapshot(field, invaders, title or f"{type(env).__name__}  k={env.action_dim}")


def draw(
    shot: Snapshot,
    layout: Layout,
    vmax: float,
    threshold: float | None = None,
    size_inches: float = 4.5,
    dpi: int = 100,
    label: str = "T",
) -> np.ndarray:
    """RGB ``(height, width, 3)`` uint8 picture of ``shot``: the field in diverging colours on
    the symmetric range ``[-vmax, vmax]`` (values beyond it saturate; colour bar ``label``),
    the actuator partition boundaries and descriptors, the invaders (crosses) and, given the
    comfort ``threshold`` ``T*``, the contours ``T = T*`` (solid) and ``T = -T*`` (dashed),
    also marked on the colour bar."""
    field = shot.field
    fig = Figure(figsize=(size_inches, size_inches), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.11, 0.1, 0.66, 0.8))
    image = ax.imshow(
        field,
        origin="lower",
        extent=(0, 1, 0, 1),
        cmap="coolwarm",
        vmin=-vmax,
        vmax=vmax,
        interpolation="nearest",
    )
    colour_bar = fig.colorbar(image, cax=fig.add_axes((0.8, 0.1, 0.035, 0.8)), label=label)
    ax.add_collection(LineCollection(partition_edges(layout), colors="k", linewidths=0.5))
    centres = layout.centres.numpy()
    ax.scatter(centres[:, 0], centres[:, 1], s=4, c="k", marker=".")
    if threshold is not None:
        h, w = field.shape
        x, y = (np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h
        for level, style in ((-threshold, "dashed"), (threshold, "solid")):
            colour_bar.ax.axhline(level, color="k", linewidth=1.2, linestyle=style)
            if field.min() < level < field.max():  # else there is no contour to draw
                ax.contour(x, y, field, [level], colors="k", linewidths=1.2, linestyles=style)
        colour_bar.set_label(f"T   (lines: T = ±T*, T* = {threshold:g})")
    if len(shot.invaders):
        p = shot.invaders
        ax.scatter(p[:, 0], p[:, 1], s=120, c="gold", marker="X", edgecolors="k")
    ax.set(xlim=(0, 1), ylim=(0, 1), xlabel="x", ylabel="y")
    fig.text(0.5, 0.95, shot.title, fontsize=9, ha="center")  # over axes and colour bar
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _threshold(env: FieldControlEnv) -> float | None:
    return env.params.comfort_threshold if isinstance(env, HeatInvaderEnv) else None


def render_frame(
    env: FieldControlEnv,
    index: int = 0,
    title: str | None = None,
    vmax: float | None = None,
    size_inches: float = 4.5,
    dpi: int = 100,
) -> np.ndarray:
    """RGB ``(height, width, 3)`` uint8 picture of env ``index``'s current field (see
    :func:`draw`). ``vmax``: the symmetric colour limit; default :func:`colour_limit` of this
    field (pass one value to compare several frames on one scale)."""
    shot = snapshot(env, index, title)
    vmax = colour_limit(env, shot.field) if vmax is None else vmax
    return draw(shot, env.layout, vmax, _threshold(env), size_inches, dpi)


def render_control(
    env: FieldControlEnv, action: torch.Tensor, index: int = 0, title: str | None = None
) -> np.ndarray:
    """RGB picture of env ``index``'s current field (left, :func:`render_frame`) beside the
    action map ``A(u)`` of ``action`` ``(k,)`` on the same partition (right, on its own
    symmetric colour range)."""
    field = render_frame(env, index, title)
    source = env.adapter(action.to(env.device, torch.float32).reshape(1, -1))[0].cpu().numpy()
    vmax = nice_ceil(max(float(np.abs(source).max()), 1e-6))
    shot = Snapshot(source, np.zeros((0, 2)), "action map A(u)")
    return np.concatenate([field, draw(shot, env.layout, vmax, label="u")], axis=1)


@torch.no_grad()
def write_episode(
    env: FieldControlEnv,
    policy,
    path: str | Path,
    index: int = 0,
    fps: int = 10,
    vmax: float | None = None,
) -> Path:
    """Reset ``env``, run ``env.horizon`` steps of ``policy`` and write env ``index``'s episode
    (initial frame + one per step, titled with step, reward and fan state) to ``path``, every
    frame on one colour scale (default: :func:`colour_limit` over the whole episode)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    td = env.reset()
    shots = [snapshot(env, index, title="step 0")]
    for t in range(1, env.horizon + 1):
        out = env.step(policy(td))["next"]
        title = f"step {t}  reward {float(out['reward'][index]):.3f}"
        if "fan_on" in out:
            title += f"  fan {'ON' if bool(out['fan_on'][index]) else 'off'}"
        shots.append(snapshot(env, index, title))
        td = out
    if vmax is None:
        vmax = colour_limit(env, np.stack([shot.field for shot in shots]))
    frames = [draw(shot, env.layout, vmax, _threshold(env)) for shot in shots]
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
