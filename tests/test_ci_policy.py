"""The CI policy in tests/conftest.py: under VESSELFMU_CI=1 a skipped test fails, except the
ecos host tests when VESSELFMU_ALLOW_SKIP=ecos (.ci/run sets it only when libtbb12 cannot be
installed); the summary names every skip with its reason."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SKIPPING = '''
import pytest


def test_ecos():
    pytest.skip("ecos host unavailable: libtbb.so.12: cannot open shared object file")


def test_other():
    pytest.skip("shipmmg is not installed")
'''


def _session(folder: Path, **environment) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("VESSELFMU_")}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rfEs", "-p",
                           "no:cacheprovider", str(folder)], cwd=folder, env={**env, **environment},
                          capture_output=True, text=True, timeout=300)


@pytest.fixture
def suite(tmp_path):
    shutil.copy(Path(__file__).with_name("conftest.py"), tmp_path / "conftest.py")
    (tmp_path / "test_skipping.py").write_text(SKIPPING)
    return tmp_path


def test_outside_ci_a_skip_is_a_skip_with_its_reason(suite):
    done = _session(suite)
    assert done.returncode == 0, done.stdout
    assert "2 skipped" in done.stdout and "shipmmg is not installed" in done.stdout


def test_in_ci_every_skip_fails(suite):
    done = _session(suite, VESSELFMU_CI="1")
    assert done.returncode == 1, done.stdout
    assert "2 failed" in done.stdout
    assert "skipped in CI, where nothing may be skipped" in done.stdout


def test_in_ci_only_ecos_may_skip_when_libtbb12_cannot_be_installed(suite):
    done = _session(suite, VESSELFMU_CI="1", VESSELFMU_ALLOW_SKIP="ecos")
    assert done.returncode == 1, done.stdout
    assert "1 failed, 1 skipped" in done.stdout
    assert "SKIPPED" in done.stdout and "ecos host unavailable" in done.stdout
