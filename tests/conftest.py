"""Shared test helpers: references are computed here, in the tests, by scipy (never stored)."""

from __future__ import annotations

import os

import numpy as np
import pytest


def rel(a: float, b: float) -> float:
    """Relative error of a against the reference b."""
    return abs(a - b) / max(abs(b), 1e-300)


@pytest.fixture
def seed_493():
    """Parameters of the seed's peeling-stability example (section 4.9.3, Fig. 4.27)."""
    return {"f2": -1.0, "w": 6.0, "m0": -3.0}


F1_493 = [-2.0, -3.0, -4.0, -5.0, -5.9]
HALF_PI = np.pi / 2


# Background compiles of long warm sequences (solvers/ccode.py) change no answer (tests/unit/test_ccode.py checks
# the C code against the virtual machine bit for bit, with background compiles switched on there): off for the
# rest of the suite, so that it starts no compiler processes beside the tests on CI's two cores.
os.environ.setdefault("OCP_ELASTICA_COMPILE", "never")


@pytest.fixture
def cache(monkeypatch, tmp_path):
    """For the background-compile tests (tests/unit/test_ccode*.py): a fresh per-machine cache, background
    compiles on, no earlier compile failure remembered."""
    from ocp_elastica.solvers import ccode

    monkeypatch.setenv("OCP_ELASTICA_CACHE", str(tmp_path))
    monkeypatch.setenv("OCP_ELASTICA_COMPILE", "background")
    monkeypatch.setattr(ccode, "_BROKEN", [])
    return tmp_path
