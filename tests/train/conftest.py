"""Fixtures of the training tests."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(scope="session", autouse=True)
def _one_thread():
    """Single-threaded torch in training tests, as ``python -m pdrl.run`` runs by default
    (``num_threads: 1``): results then match the CLI bit for bit. Session-scoped so that it
    is in force before module-scoped fixtures (such as reference runs) are built."""
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)
