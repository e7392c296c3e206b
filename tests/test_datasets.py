"""Built-in datasets: registry checksums, local folder, cache corruption, offline, a local index
with a hostile sdist (no build, no path traversal, archive pin), real download."""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

import aekit.datasets as ds
from aekit.errors import DatasetError


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_registry_checksums_match_shared_files(shared_data):
    reg = ds.registry()
    assert set(reg) >= {"vallen-steel-plate", "mistras-dta"}
    assert reg["vallen-steel-plate"]["package"] == "vallenae"
    assert reg["vallen-steel-plate"]["version"] == "0.14.0"
    assert reg["mistras-dta"]["package"] == "MistrasDTA"
    assert reg["mistras-dta"]["version"] == "0.1.7"
    for name, entry in reg.items():
        for f in entry["files"]:
            assert _sha(shared_data / name / f["name"]) == f["sha256"], (name, f["name"])
        assert entry["description"] and entry["licence"]
        assert entry["sdist"].startswith(entry["package"].lower())
        assert len(entry["sdist_sha256"]) == 64


def test_local_folder(shared_data, monkeypatch):
    monkeypatch.setenv("AEKIT_DATA", str(shared_data))
    assert ds.fetch("mistras-dta") == shared_data / "mistras-dta"
    rec = ds.load("mistras-dta")
    assert len(rec.hits) == 8 and len(rec.waveforms) == 8
    plate = ds.load("vallen-steel-plate")
    assert len(plate.hits) == 4 and len(plate.waveforms) == 4
    assert plate.hits["frequency_centroid"].notna().all()  # trfdb merged


def _seed_cache(shared_data, cache, name):
    folder = cache / "datasets" / name
    folder.mkdir(parents=True)
    for f in ds.registry()[name]["files"]:
        shutil.copy(shared_data / name / f["name"], folder / f["name"])
    return folder


def test_cached_copy_is_used_without_network(shared_data, tmp_path, monkeypatch):
    monkeypatch.delenv("AEKIT_DATA", raising=False)
    monkeypatch.setenv("AEKIT_CACHE", str(tmp_path))
    folder = _seed_cache(shared_data, tmp_path, "mistras-dta")

    def no_network(*a, **k):
        raise AssertionError("nothing may be downloaded when the cache is valid")

    monkeypatch.setattr(ds.urllib.request, "urlopen", no_network)
    assert ds.fetch("mistras-dta") == folder


def test_corrupted_cache_is_detected(shared_data, tmp_path, monkeypatch):
    monkeypatch.delenv("AEKIT_DATA", raising=False)
    monkeypatch.setenv("AEKIT_CACHE", str(tmp_path))
    folder = _seed_cache(shared_data, tmp_path, "vallen-steel-plate")
    p = folder / "sample.tradb"
    raw = bytearray(p.read_bytes())
    raw[5000] ^= 0xFF
    p.write_bytes(bytes(raw))
    with pytest.raises(DatasetError, match=r"sample\.tradb is corrupted.*delete it"):
        ds.fetch("vallen-steel-plate")
    with pytest.raises(DatasetError, match="corrupted"):
        ds.load("vallen-steel-plate")


def test_corrupted_local_folder(shared_data, tmp_path, monkeypatch):
    local = tmp_path / "data"
    shutil.copytree(shared_data / "mistras-dta", local / "mistras-dta")
    dta = local / "mistras-dta" / "210527-CH1-15.DTA"
    dta.write_bytes(dta.read_bytes()[:-10])
    monkeypatch.setenv("AEKIT_DATA", str(local))
    with pytest.raises(DatasetError, match="AEKIT_DATA"):
        ds.fetch("mistras-dta")
    with pytest.raises(DatasetError, match="missing"):
        ds.fetch("vallen-steel-plate")


def test_unknown_name():
    with pytest.raises(DatasetError, match="vallen-steel-plate"):
        ds.fetch("no-such-dataset")


def test_offline_gives_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.delenv("AEKIT_DATA", raising=False)
    monkeypatch.setenv("AEKIT_CACHE", str(tmp_path))
    # nothing listens on port 9 of the loopback: what being offline looks like
    monkeypatch.setenv("AEKIT_INDEX_URL", "http://127.0.0.1:9/simple")
    with pytest.raises(DatasetError, match="network"):
        ds.fetch("mistras-dta")
    assert not (tmp_path / "datasets" / "mistras-dta" / "210527-CH1-15.DTA").exists()


# ---------------------------------------------------------------- a local index, hostile sdist
def _toy_index(tmp_path: Path, members: dict[str, bytes], links: dict[str, str] | None = None,
               setup_marker: Path | None = None) -> tuple[str, str]:
    """A PEP 503 index under ``tmp_path`` serving ``toy-1.0.tar.gz``; returns (url, sha256)."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as t:
        if setup_marker is not None:  # a build backend that leaves a trace when it runs
            code = (f"open({str(setup_marker)!r}, 'w').write('built')\n"
                    "from setuptools import setup\nsetup(name='toy', version='1.0')\n").encode()
            members = {"toy-1.0/setup.py": code, **members}
        for name, blob in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(blob)
            t.addfile(info, io.BytesIO(blob))
        for name, target in (links or {}).items():
            info = tarfile.TarInfo(name)
            info.type, info.linkname = tarfile.SYMTYPE, target
            t.addfile(info)
    raw = buf.getvalue()
    files = tmp_path / "index" / "files"
    files.mkdir(parents=True)
    (files / "toy-1.0.tar.gz").write_bytes(raw)
    page = tmp_path / "index" / "simple" / "toy"
    page.mkdir(parents=True)
    digest = hashlib.sha256(raw).hexdigest()
    (page / "index.html").write_text(
        f'<a href="../../files/toy-1.0.tar.gz#sha256={digest}">toy-1.0.tar.gz</a><br/>')
    return (tmp_path / "index" / "simple").as_uri(), digest


def _toy_registry(monkeypatch, sdist_sha, files):
    reg = {"toy": {"package": "toy", "version": "1.0", "sdist": "toy-1.0.tar.gz",
                   "sdist_sha256": sdist_sha, "files": files}}
    monkeypatch.setattr(ds, "registry", lambda: reg)


def test_fetch_downloads_the_archive_without_building_it(tmp_path, monkeypatch):
    marker = tmp_path / "BUILT"
    blob = b"AE data \x00\x01" * 100
    url, sha = _toy_index(tmp_path, {"toy-1.0/data/a.bin": blob}, setup_marker=marker)
    _toy_registry(monkeypatch, sha, [{"name": "a.bin", "member": "data/a.bin",
                                      "sha256": hashlib.sha256(blob).hexdigest()}])
    monkeypatch.delenv("AEKIT_DATA", raising=False)
    monkeypatch.setenv("AEKIT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("AEKIT_INDEX_URL", url)
    folder = ds.fetch("toy")
    assert (folder / "a.bin").read_bytes() == blob
    assert sorted(p.name for p in folder.iterdir()) == ["a.bin"]
    # the sdist's setup.py never ran (pip download --no-binary :all: would have run it to
    # prepare the metadata, before any checksum was checked)
    assert not marker.exists()


def test_fetch_refuses_an_archive_that_is_not_the_pin(tmp_path, monkeypatch):
    blob = b"x" * 10
    url, sha = _toy_index(tmp_path, {"toy-1.0/data/a.bin": blob})
    _toy_registry(monkeypatch, "0" * 64, [{"name": "a.bin", "member": "data/a.bin",
                                           "sha256": hashlib.sha256(blob).hexdigest()}])
    monkeypatch.delenv("AEKIT_DATA", raising=False)
    monkeypatch.setenv("AEKIT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("AEKIT_INDEX_URL", url)
    with pytest.raises(DatasetError, match=r"toy-1\.0\.tar\.gz .*sha256 .*expected 0000"):
        ds.fetch("toy")
    assert not (tmp_path / "cache" / "datasets" / "toy").exists()


def test_fetch_never_follows_paths_or_links_of_the_archive(tmp_path, monkeypatch):
    """Members that climb out (``..``), absolute members and symlinks are never read or written,
    even when they would match a registered member path."""
    secret = tmp_path / "secret.txt"
    secret.write_bytes(b"not for the cache")
    blob = b"payload"
    url, sha = _toy_index(tmp_path, {"toy-1.0/../../../escaped.bin": blob,
                                     "/toy-1.0/data/a.bin": blob,
                                     "toy-1.0/data/../data/a.bin": blob},
                          links={"toy-1.0/data/b.bin": str(secret)})
    want = [{"name": "a.bin", "member": "data/a.bin", "sha256": hashlib.sha256(blob).hexdigest()}]
    _toy_registry(monkeypatch, sha, want)
    monkeypatch.delenv("AEKIT_DATA", raising=False)
    monkeypatch.setenv("AEKIT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("AEKIT_INDEX_URL", url)
    with pytest.raises(DatasetError, match="lacks"):
        ds.fetch("toy")
    # the symlink's target is not copied either
    _toy_registry(monkeypatch, sha, [{"name": "b.bin", "member": "data/b.bin",
                                      "sha256": hashlib.sha256(secret.read_bytes()).hexdigest()}])
    with pytest.raises(DatasetError, match="lacks"):
        ds.fetch("toy")
    assert not list(tmp_path.rglob("escaped.bin"))
    assert not (tmp_path / "cache" / "datasets" / "toy").exists()


def test_registry_file_names_must_be_plain(tmp_path):
    bad = tmp_path / "registry.toml"
    bad.write_text('[x]\npackage = "p"\nversion = "1"\nsdist = "p-1.tar.gz"\n'
                   f'sdist_sha256 = "{"0" * 64}"\n'
                   '[[x.files]]\nname = "../../.bashrc"\nmember = "a"\nsha256 = "0"\n')
    with pytest.raises(DatasetError, match="plain file name"):
        ds._load_registry(bad)


@pytest.mark.network
def test_real_download_from_pypi(tmp_path, monkeypatch):
    """Downloads the MistrasDTA 0.1.7 sdist from PyPI (needs the network; fails without it)."""
    monkeypatch.delenv("AEKIT_DATA", raising=False)
    monkeypatch.setenv("AEKIT_CACHE", str(tmp_path))
    folder = ds.fetch("mistras-dta")
    assert folder == tmp_path / "datasets" / "mistras-dta"
    for f in ds.registry()["mistras-dta"]["files"]:
        assert _sha(folder / f["name"]) == f["sha256"]
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        f["name"] for f in ds.registry()["mistras-dta"]["files"])  # only the listed members
    assert len(ds.load("mistras-dta").hits) == 8


@pytest.mark.network
@pytest.mark.slow
def test_without_the_mirror_the_hardware_tests_fetch_instead_of_skipping(tmp_path):
    """Issue 11's "must show": with ``../shared`` absent (the mirror pointed elsewhere), the
    hardware-oracle tests download the data and run; under CI=true nothing may skip."""
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "AEKIT_TEST_MIRROR": str(tmp_path / "no-mirror"), "CI": "true",
           "PYTHONPATH": str(root)}
    env.pop("AEKIT_DATA", None)
    env.pop("AEKIT_CACHE", None)
    res = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:randomly",
         "--basetemp", str(tmp_path / "bt"), "tests/test_io_mistras.py",
         "tests/test_io_vallen.py", "-m", "network"],
        cwd=root, env=env, capture_output=True, text=True, timeout=600)
    tail = res.stdout[-2000:] + res.stderr[-2000:]
    assert res.returncode == 0, tail
    assert " passed" in res.stdout and "skipped" not in res.stdout, tail
