"""Fixtures: the tiny datasets of tinydata.py, written once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from tinydata import make_dataset


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("tiny64"), size=64)


@pytest.fixture(scope="session")
def dataset224(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("tiny224"), size=224, n_train=2, n_test=2, n_objects=0)


@pytest.fixture(autouse=True, scope="session")
def _few_threads() -> None:
    # Two cores shared with other work: more threads than cores only adds contention.
    import torch

    torch.set_num_threads(2)

