"""Shared fixtures: the FMUs built from our C source (once per session, rebuilt when stale)."""

from __future__ import annotations

import pytest

from frobot.plant.build import ensure_fmus


@pytest.fixture(scope="session")
def fmus():
    return ensure_fmus()


@pytest.fixture(scope="session")
def fmu3(fmus):
    return fmus[0]


@pytest.fixture(scope="session")
def fmu2(fmus):
    return fmus[1]
