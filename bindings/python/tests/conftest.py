"""Shared fixtures. The package under test is the one in this source tree."""

import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import numpy as np  # noqa: E402

import aero  # noqa: E402
from aero import _abi  # noqa: E402

#: A tiny but real tunnel configuration: enough particles to hit every preset.
SMALL = dict(particles=2048, bursts=2, seed=3)


@pytest.fixture
def scratch(tmp_path):
    """A fresh directory for files a test writes."""
    return tmp_path


def requires(*functions):
    """Skips a test whose library functions are not in the header this package was generated
    from (they arrive with later merges; the coverage test tracks the header as it is)."""
    absent = [f for f in functions if f not in _abi.FUNCTIONS]
    return pytest.mark.skipif(bool(absent), reason=f"not in aero.h yet: {', '.join(absent)}")


def car_heights():
    """A small car-like height map `[12][32]` in metres (0.15 m voxels): a body of 4 voxels,
    a cabin of 7, a sloped nose, wheels arches cut into the sides."""
    dx = 0.15
    h = np.zeros((12, 32), dtype=np.float32)
    h[1:11, 2:30] = 4
    h[3:9, 10:22] = 7
    for i in range(2, 6):
        h[1:11, i] = i  # nose ramp
    h[1, 6:9] = h[10, 6:9] = h[1, 24:27] = h[10, 24:27] = 2
    return h * dx, dx


@pytest.fixture(scope="session")
def f1():
    """The car every generic test uses (built from a height map, no preset needed)."""
    heights, dx = car_heights()
    with aero.Model.from_heights(heights, dx) as model:
        yield model


def header_path():
    """The real header of this source tree (or AERO_HEADER)."""
    return os.environ.get("AERO_HEADER") or os.path.join(HERE, "..", "..", "..", "include", "aero.h")
