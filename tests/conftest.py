"""Shared fixtures: one tanker plant FMU built per test session (a real FMU, run through fmpy)."""

from __future__ import annotations

import pytest

from fmu_build.builder import build_plant_fmu


@pytest.fixture(scope="session")
def tanker_fmu(tmp_path_factory):
    return build_plant_fmu("tanker", tmp_path_factory.mktemp("fmu") / "tanker.fmu")
