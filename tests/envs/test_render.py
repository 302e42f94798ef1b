"""Pictures: a frame is an RGB image, an episode is a GIF with one frame per step (+ start)."""

import imageio.v3 as iio
import numpy as np
import torch
from tensordict import TensorDict

from pdrl.baselines import proportional
from pdrl.envs import make_env
from pdrl.envs.actuators import layout_for
from pdrl.render import colour_limit, nice_ceil, partition_edges, render_frame, write_episode


def test_partition_edges_are_the_region_boundaries():
    edges = partition_edges(layout_for(4, (4, 4)))  # 2 x 2 blocks of 2 x 2 cells
    assert edges.shape == (8, 2, 2)  # 4 unit faces on x = 1/2 and 4 on y = 1/2
    on_middle = np.isclose(edges[:, :, 0], 0.5).all(1) | np.isclose(edges[:, :, 1], 0.5).all(1)
    assert on_middle.all()


def test_render_frame_both_envs():
    for name, k in (("heat_invader", 25), ("pde_model", 36)):
        env = make_env(name, k, num_envs=2, seed=0)
        env.reset()
        image = render_frame(env, index=1, size_inches=2, dpi=50)
        assert image.shape == (100, 100, 3) and image.dtype == np.uint8
        assert image.std() > 0


def test_write_episode_gif(tmp_path):
    env = make_env("heat_invader", 25, num_envs=1, seed=0, horizon=3)
    path = write_episode(env, proportional(env), tmp_path / "ep.gif")
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 4 and frames.shape[-1] in (3, 4)
    assert not np.array_equal(frames[0], frames[-1])
    assert torch.isfinite(env.field).all()


def test_nice_ceil():
    for x, expected in [(1.5, 1.5), (1.50058, 2.0), (0.07, 0.08), (8.4, 10.0), (3.0, 3.0)]:
        assert np.isclose(nice_ceil(x), expected), (x, nice_ceil(x))


def test_colour_limit_fits_the_field_and_shows_the_threshold():
    """The symmetric range covers the hottest cell (no clipping at |T| = 1 near invaders) and
    keeps the comfort band |T| <= T* inside the middle half of the colour bar."""
    env = make_env("heat_invader", 25, num_envs=1, seed=0)
    env.reset()
    assert (
        colour_limit(env, env.field.numpy()) == 2 * env.params.comfort_threshold
    )  # T = 0: the floor
    with torch.no_grad():
        for _ in range(40):  # no cooling: the invaders heat the room well above 1
            env.step(TensorDict({"action": torch.zeros(1, 25)}, batch_size=[1]))
    hottest = float(env.field.abs().max())
    assert hottest > 2.0
    assert hottest <= colour_limit(env, env.field.numpy()) <= 1.5 * hottest
    pde = make_env("pde_model", 36, num_envs=1, seed=0)
    pde.reset()
    assert float(pde.field.abs().max()) <= colour_limit(pde, pde.field.numpy())
