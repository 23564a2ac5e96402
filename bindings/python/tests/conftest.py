"""Shared fixtures. The package under test is the one in this source tree."""

import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import aero  # noqa: E402

#: A tiny but real tunnel configuration: enough particles to hit every preset.
SMALL = dict(particles=2048, bursts=2, seed=3)


@pytest.fixture
def scratch(tmp_path):
    """A fresh directory for files a test writes."""
    return tmp_path


@pytest.fixture(scope="session")
def f1():
    with aero.Model.preset("f1", 32) as model:
        yield model


def header_path():
    """The real header of this source tree (or AERO_HEADER)."""
    return os.environ.get("AERO_HEADER") or os.path.join(HERE, "..", "..", "..", "include", "aero.h")
