"""The suite's own rules for real data (tests/conftest.py): under CI=true a skip is a failure;
without the local mirror the tests on real data carry the ``network`` marker."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _pytest(args, cwd, **env):
    full = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
                          cwd=cwd, env=full, capture_output=True, text=True, timeout=300)


def test_under_ci_a_skip_is_a_failure(tmp_path):
    (tmp_path / "conftest.py").write_text(
        "import importlib.util\n"
        f"spec = importlib.util.spec_from_file_location('aekit_conftest', "
        f"{str(ROOT / 'tests' / 'conftest.py')!r})\n"
        "m = importlib.util.module_from_spec(spec)\nspec.loader.exec_module(m)\n"
        "pytest_runtest_makereport = m.pytest_runtest_makereport\n")
    (tmp_path / "test_s.py").write_text(
        "import pytest\n\ndef test_s():\n    pytest.skip('no data here')\n\n"
        "def test_ok():\n    pass\n")
    ci = _pytest(["test_s.py"], tmp_path, CI="true")
    assert ci.returncode == 1, ci.stdout
    assert "1 failed, 1 passed" in ci.stdout and "skipped under CI=true" in ci.stdout
    local = _pytest(["test_s.py"], tmp_path, CI="")
    assert local.returncode == 0 and "1 passed, 1 skipped" in local.stdout, local.stdout


def test_without_the_mirror_real_data_tests_are_network_tests(tmp_path):
    res = _pytest(["--co", "-m", "not network", "tests/test_io_mistras.py"], ROOT,
                  AEKIT_TEST_MIRROR=str(tmp_path / "absent"))
    assert "deselected" in res.stdout and "test_hits_agree_with_reference_npz" not in res.stdout, \
        res.stdout
