"""The private torch / tensordict APIs pdrl wraps in pdrl.compat still exist and still behave
as the wrappers assume; a failure here names the API an upgrade broke."""

from __future__ import annotations

import torch
from tensordict import TensorDict

from pdrl.compat import lerp_, new_tensordict


def test_tensordict_new_unsafe_exists_and_builds_the_public_constructors_tensordict():
    assert hasattr(TensorDict, "_new_unsafe"), "tensordict dropped TensorDict._new_unsafe"
    source = {
        "observation": torch.randn(3, 4, 5),
        "done": torch.zeros(3, 1, dtype=torch.bool),
    }
    batch_size, device = torch.Size([3]), torch.device("cpu")
    unsafe = TensorDict._new_unsafe(dict(source), batch_size=batch_size, device=device)
    public = TensorDict(dict(source), batch_size=batch_size, device=device)
    for td in (unsafe, new_tensordict(dict(source), batch_size, device)):
        assert type(td) is TensorDict
        assert td.batch_size == public.batch_size and td.device == public.device
        assert set(td.keys()) == set(public.keys())
        for key in source:
            assert td.get(key) is source[key]  # no copy: the env's buffers go in as they are
        assert (td == public).all()


def test_foreach_lerp_exists_and_lerps_a_list_in_place():
    assert hasattr(torch, "_foreach_lerp_"), "torch dropped torch._foreach_lerp_"
    targets = [torch.zeros(3), torch.full((2, 2), 4.0, dtype=torch.float64)]
    sources = [torch.ones(3), torch.zeros(2, 2, dtype=torch.float64)]
    ids = [id(t) for t in targets]
    storages = [t.data_ptr() for t in targets]
    torch._foreach_lerp_(targets, sources, 0.25)
    assert [id(t) for t in targets] == ids and [t.data_ptr() for t in targets] == storages
    torch.testing.assert_close(targets[0], torch.full((3,), 0.25))
    torch.testing.assert_close(targets[1], torch.full((2, 2), 3.0, dtype=torch.float64))
    assert torch.equal(sources[0], torch.ones(3))  # the sources are left alone


def test_lerp_wrapper_is_polyak_averaging_in_place():
    targets = [torch.tensor([0.0, 10.0]), torch.tensor([[2.0]])]
    sources = [torch.tensor([1.0, 0.0]), torch.tensor([[4.0]])]
    first = targets[0]
    assert lerp_(targets, sources, 0.5) is None
    assert targets[0] is first
    torch.testing.assert_close(targets[0], torch.tensor([0.5, 5.0]))
    torch.testing.assert_close(targets[1], torch.tensor([[3.0]]))
