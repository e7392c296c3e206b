"""``import dem`` is not shadowed by a ``dem/`` folder in the working directory.

Under setuptools' default editable install of a flat layout, ``pip install -e .`` installs an
import-hook finder that sits at the end of ``sys.meta_path``; the path finder runs first and
turns any ``dem/`` folder without ``__init__.py`` in the working directory (``aekit demo``
writes ``aekit-report/dem/``) into an empty namespace package. pyproject.toml's
``[tool.setuptools] package-dir = {"" = "."}`` makes setuptools install a plain ``.pth`` entry
for the project root instead, and a regular package on ``sys.path`` wins over namespace
portions.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_STRATEGY = """
import warnings
warnings.simplefilter("ignore")
from pathlib import Path
from setuptools.dist import Distribution
from setuptools.config.pyprojecttoml import apply_configuration
dist = Distribution()
apply_configuration(dist, "pyproject.toml")
cmd = dist.get_command_obj("editable_wheel")
cmd.ensure_finalized()
try:
    st = cmd._select_strategy("aekit", "py3-none-any", Path("build/lib"))
except AttributeError:
    print("UNKNOWN")
else:
    print(type(st).__name__, [str(Path(p).resolve()) for p in getattr(st, "path_entries", [])])
"""

# what an editable install leaves at interpreter start: a .pth line (appended to sys.path) or
# setuptools' finder (appended to sys.meta_path); then the import a user's script does
_IMPORT = """
import sys
from pathlib import Path
from importlib.util import spec_from_file_location
root = sys.argv[1]
if sys.argv[2] != "installed":  # simulate one install kind: drop the one this venv has
    sys.path[:] = [p for p in sys.path if not p or Path(p).resolve() != Path(root).resolve()]
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
if sys.argv[2] == "pth":
    sys.path.append(root)
else:
    class Finder:
        @classmethod
        def find_spec(cls, fullname, path=None, target=None):
            if fullname == "dem":
                return spec_from_file_location("dem", root + "/dem/__init__.py")
            return None
    sys.meta_path.append(Finder)
import dem
print(getattr(dem, "__file__", None), hasattr(dem, "Simulation"), hasattr(dem, "run_to_folder"))
"""


def _clean_env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    return env


def test_editable_install_is_a_path_entry_for_the_project_root():
    out = subprocess.run([sys.executable, "-c", _STRATEGY], cwd=ROOT, capture_output=True,
                         text=True, timeout=120, env=_clean_env())
    assert out.returncode == 0, out.stderr
    if out.stdout.strip() == "UNKNOWN":
        pytest.skip("this setuptools has no _select_strategy to ask")
    assert out.stdout.split()[0] == "_StaticPth", out.stdout
    assert str(ROOT) in out.stdout


@pytest.mark.parametrize("folder", ["dem", "aekit-report/dem"])
def test_a_dem_folder_in_the_working_directory_does_not_shadow_dem(tmp_path, folder):
    work = tmp_path / "work"
    (work / folder).mkdir(parents=True)
    (work / folder / "history.csv").write_text("step\n")  # a run folder, no __init__.py
    cwd = work if folder == "dem" else work / "aekit-report"

    def run(mode):
        out = subprocess.run([sys.executable, "-c", _IMPORT, str(ROOT), mode], cwd=cwd,
                             capture_output=True, text=True, timeout=120, env=_clean_env())
        assert out.returncode == 0, out.stderr
        return out.stdout.split()

    file_, has_sim, has_run = run("pth")
    assert Path(file_) == ROOT / "dem" / "__init__.py" and has_sim == has_run == "True"
    # the finder install that this replaces: an empty namespace package, the bug
    assert run("finder") == ["None", "False", "False"]
    # and this environment's own install (pip install -e . of this checkout)
    file_, has_sim, has_run = run("installed")
    assert Path(file_) == ROOT / "dem" / "__init__.py" and has_sim == has_run == "True"
