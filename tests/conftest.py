"""Shared fixtures: seeded randomness and the paper arms (helpers live in tests/helpers.py)."""

from __future__ import annotations

import numpy as np
import pytest

import fpik_pin as fp


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def nominal() -> fp.Robot:
    return fp.paper_arm("nominal")


@pytest.fixture(scope="session")
def exact() -> fp.Robot:
    return fp.paper_arm("exact")
