"""Regression test of the whole stack: every scenario file gives, bit for bit, the timeseries it
gave when tests/data/timeseries_hashes.json was recorded (tests/record_hashes.py). A refactor of
the bridge, the links or the controllers' plumbing must not move a single number; a change meant
to move them records the file again and says so in its commit."""

from __future__ import annotations

import json

import pytest

from record_hashes import HASHES, SCENARIOS, run_hash

RECORDED = json.loads(HASHES.read_text())


def test_every_scenario_has_a_recorded_hash():
    assert sorted(RECORDED) == SCENARIOS


@pytest.mark.parametrize("rel", SCENARIOS)
def test_timeseries_unchanged(rel, fmus):
    assert run_hash(rel) == RECORDED[rel]
