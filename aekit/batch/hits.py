"""Batch hit detection over many recordings on dask.distributed.

Layout of the output folder ``OUT``:

* ``OUT/parts/<name>-<id>.parquet``: one part per input file (a partitioned Parquet dataset,
  ``dask.dataframe.read_parquet(OUT / "parts")``), the hits of that file exactly as
  :func:`aekit.detect` gives them, plus a ``file`` column; the aekit metadata of each part
  (``read_catalogue(part).attrs["batch"]``) holds the input's path, size, sha256, format and
  the settings key;
* ``OUT/catalogue.parquet``: the parts of this batch, in input order, as one catalogue
  (``aekit.read`` / ``aekit.read_catalogue`` / ``dask.dataframe.read_parquet``);
* ``OUT/errors.parquet``: one row per input that failed (file, sha256, error, message).

Every file is written atomically. A re-run skips the inputs whose part is current (same size and
sha256, hashed in this process, and the same settings) and retries the rest, so an interrupted
batch resumes where it stopped; when everything is current no cluster is started at all.
"""

from __future__ import annotations

import contextlib
import glob
import hashlib
import json
import math
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit.catalogue import Catalogue, make_catalogue, read_catalogue
from aekit.errors import AEKitError, FormatError, ParameterError
from aekit.utils import atomic_write
from aekit.utils import sha256_file as _sha256_file

__all__ = ["detect", "BatchResult", "DEFAULT_SPLIT", "ERROR_COLUMNS", "resolve_inputs",
           "settings_key", "sha256_file", "split_trace"]

#: Traces longer than this many samples are cut into pieces of about this length.
DEFAULT_SPLIT = 50_000_000
#: Columns of ``errors.parquet``.
ERROR_COLUMNS = ("file", "sha256", "error", "message")
_FORMAT_VERSION = 1
_GLOB_CHARS = set("*?[")

# worker-side cache: the last file read by this worker process (pieces of one long file)
_CACHE: dict[str, Any] = {"key": None, "stream": None}


@dataclass
class BatchResult:
    """What :func:`detect` wrote and found."""

    output: Path                          #: the output folder
    catalogue_path: Path                  #: ``output / "catalogue.parquet"``
    parts: dict[str, Path]                #: input path -> its part (inputs that succeeded)
    errors: pd.DataFrame                  #: one row per failed input (:data:`ERROR_COLUMNS`)
    n_inputs: int = 0
    n_detected: int = 0                   #: inputs detected in this call
    n_skipped: int = 0                    #: inputs whose part was already current
    n_hits: int = 0
    n_samples: int = 0                    #: samples scanned in this call
    wall_seconds: float = 0.0
    settings: dict = field(default_factory=dict)

    @property
    def n_failed(self) -> int:
        """Number of inputs that failed."""
        return len(self.errors)

    def catalogue(self) -> Catalogue:
        """The combined catalogue, read back from :attr:`catalogue_path`."""
        return read_catalogue(self.catalogue_path)


# --- inputs ------------------------------------------------------------------------------------
def resolve_inputs(paths_or_glob: str | os.PathLike | Iterable[str | os.PathLike]) -> list[Path]:
    """The input files: a folder (its files), a glob pattern, a file, or a list of those.

    Hidden files (``.name``) in a folder are left out; the result is sorted and without
    duplicates.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> for n in ("b.wav", "a.npy", ".hidden"):
    ...     _ = (d / n).write_bytes(b"x")
    >>> [p.name for p in resolve_inputs(d)], [p.name for p in resolve_inputs(str(d / "*.npy"))]
    (['a.npy', 'b.wav'], ['a.npy'])
    """
    items = [paths_or_glob] if isinstance(paths_or_glob, (str, os.PathLike)) else \
        list(paths_or_glob)
    out: list[Path] = []
    for it in items:
        s = os.fspath(it)
        p = Path(s).expanduser()
        if p.is_dir():
            out.extend(q for q in p.iterdir() if q.is_file() and not q.name.startswith("."))
        elif p.is_file():
            out.append(p)
        elif _GLOB_CHARS & set(s):
            out.extend(Path(q) for q in glob.glob(os.path.expanduser(s), recursive=True)
                       if Path(q).is_file())
        else:
            raise ParameterError("inputs", s, "no such file, folder or matching pattern")
    files = sorted({q.resolve() for q in out})
    if not files:
        raise ParameterError("inputs", os.fspath(paths_or_glob) if isinstance(
            paths_or_glob, (str, os.PathLike)) else list(map(str, items)), "matched no file")
    return files


sha256_file = _sha256_file  # aekit.utils.sha256_file, re-exported here


def settings_key(settings: dict) -> str:
    """Short hash of the detection settings (what makes a part current besides the input).

    Examples
    --------
    >>> settings_key({"threshold": "45dB", "hdt": "800us"}) == settings_key(
    ...     {"hdt": "800us", "threshold": "45dB"})
    True
    """
    text = json.dumps(settings, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _part_name(path: Path) -> str:
    stem = "".join(c if c.isalnum() or c in "-_." else "_" for c in path.name)[:80]
    ident = hashlib.sha1(os.fspath(path).encode()).hexdigest()[:12]
    return f"{stem}-{ident}.parquet"


def _part_meta(part: Path) -> dict | None:
    """The ``batch`` metadata of a part, or None if it is missing or unreadable."""
    if not part.is_file():
        return None
    try:
        import pyarrow.parquet as pq

        raw = (pq.read_schema(part).metadata or {}).get(b"aekit")
        meta = json.loads(raw) if raw else {}
        return (meta.get("extra_attrs") or {}).get("batch")
    except Exception:  # noqa: BLE001 - a damaged part is simply not current
        return None


# --- worker side -------------------------------------------------------------------------------
def _load(path: str, hints: dict):
    """The waveforms of ``path`` as a Stream (cached per worker process for long files)."""
    from aekit.core import Stream
    from aekit.io import detect_format, read, read_dta

    st = os.stat(path)
    key = (path, st.st_mtime_ns, st.st_size, json.dumps(hints, sort_keys=True, default=str))
    if _CACHE["key"] == key:
        return _CACHE["stream"], _CACHE["format"]
    _CACHE.update(key=None, stream=None, format=None)
    fmt = detect_format(path)
    data = read_dta(path).waveforms if fmt == "mistras-dta" else read(path, **hints)
    if not isinstance(data, Stream):
        raise FormatError(path, f"holds {type(data).__name__} (hits or a table), not waveforms")
    _CACHE.update(key=key, stream=data, format=fmt)
    return data, fmt


def _plain(cat: Catalogue) -> pd.DataFrame:
    """The table without its attrs (pandas deep-copies attrs on every operation)."""
    df = pd.DataFrame(cat)
    df.attrs = {}
    return df


def _error(path: str, exc: BaseException, sha: str | None) -> dict:
    return {"kind": "error", "file": path, "sha256": sha, "error": type(exc).__name__,
            "message": str(exc)}


def _first_task(path: str, spec: dict) -> dict:
    """Hash and read a file; detect it whole, or report how many pieces to cut it into."""
    sha = None
    try:
        sha = sha256_file(path)
        stream, fmt = _load(path, spec["hints"])
        lengths = [len(tr) for tr in stream]
        info = {"file": path, "sha256": sha, "format": fmt, "size": os.path.getsize(path),
                "samples": int(sum(lengths))}
        split = spec["split"]
        if lengths and max(lengths) > split:
            return {"kind": "split", "n_pieces": math.ceil(max(lengths) / split), **info}
        from aekit.hits import detect as _detect

        cat = _detect(stream, spec["threshold"], threads=1, **spec["options"])
        # the worker writes the part (atomically, under the input's own name): the client only
        # collects a few numbers, so it does not become the bottleneck of a batch
        n = _write_part(Path(spec["parts_dir"]) / _part_name(Path(path)), _plain(cat),
                        dict(cat.attrs), {**info, "key": spec["key"],
                                          "settings": spec["settings"]})
        return {"kind": "hits", "n_hits": n, **info}
    except Exception as exc:  # noqa: BLE001 - recorded in the errors table, batch goes on
        return _error(path, exc, sha)


def split_trace(trace, threshold: float | str, k: int, split: int, **options: Any):
    """Detect piece ``k`` of a trace cut every ``split`` samples at exact seams.

    The nominal cut ``k * split`` moves forward to the first sample before which the detector is
    provably idle (``aekit.batch._kernels.next_seam``), so the pieces ``k = 0, 1, ...``
    together give exactly the hits of the whole trace.

    Returns
    -------
    (dict of column arrays, settings dict, units dict, channel)
        The hit columns of piece ``k`` (as :class:`aekit.hits.HitDetector` makes them).

    Examples
    --------
    >>> import numpy as np
    >>> from aekit.core import Trace
    >>> x = np.zeros(1000); x[[100, 104, 480, 530, 900]] = 1.0
    >>> tr = Trace(x, sampling_rate=1e6, units="V")
    >>> parts = [split_trace(tr, 0.5, k, 250, hdt="40us") for k in range(4)]
    >>> [p[0]["step"].tolist() for p in parts]   # the cut at 500 moves to 521 (480 + HDT + 1)
    [[100], [480], [530], [900]]
    """
    from aekit.batch._kernels import next_seam
    from aekit.hits import HitDetector

    det = HitDetector.for_trace(trace, threshold, threads=1, **options)
    x = det._native(trace.data)
    hi, lo = det._thresholds(x.dtype)
    q = det.hdt + det.hlt if det.hlt_origin == "hdt" else max(det.hdt, det.hlt)
    a = int(next_seam(x, hi, lo, k * split, q))
    b = int(next_seam(x, hi, lo, (k + 1) * split, q))
    det = HitDetector.for_trace(trace, threshold, threads=1,
                                start_index=trace.stats.start_index + a, **options)
    parts = []
    step = 1 << 23
    for i0 in range(a, b, step):
        parts.append(det._feed_cols(x[i0:min(i0 + step, b)]))
    parts.append(det._flush_cols())
    parts = [p for p in parts if p is not None]  # a feed that finished no hit gives None
    if not parts:
        from aekit.hits import _kernels as K

        parts = [det._columns(np.zeros((0, K.OI_SIZE), np.int64), np.zeros((0, K.OF_SIZE)), [])]
    cols = {c: np.concatenate([p[c] for p in parts]) for c in parts[0]}
    return cols, det.settings(), det._units(), det.channel


def _piece_task(path: str, spec: dict, k: int) -> dict:
    try:
        stream, _ = _load(path, spec["hints"])
        out = [split_trace(tr, spec["threshold"], k, spec["split"], **spec["options"])
               for tr in stream]
        return {"kind": "piece", "file": path, "k": k, "traces": out}
    except Exception as exc:  # noqa: BLE001
        return _error(path, exc, None)


def _merge_pieces(pieces: list[list[tuple]], files: list[str]) -> Catalogue:
    """One file's catalogue from its pieces, ordered exactly as :func:`aekit.detect` orders it."""
    from aekit.hits.detector import _concat

    n_traces = len(pieces[0])
    parts = []
    settings: dict[str, Any] = {}
    units = None
    for t in range(n_traces):
        for k in range(len(pieces)):
            cols = pieces[k][t][0]
            if cols["step"].size:
                parts.append(cols)
        st = dict(pieces[0][t][1])
        st["n_masked"] = int(sum(int(p[t][1].get("n_masked", 0)) for p in pieces))
        u, channel = pieces[0][t][2], pieces[0][t][3]
        if units is None:
            units = u
        elif u != units:
            raise ParameterError("data", f"channel {channel!r}",
                                 f"its feature units {u} differ from the first channel's "
                                 f"{units}; one catalogue holds one set of units")
        key, j = channel, 1
        while key in settings:       # several records of one channel, as aekit.detect keys them
            j += 1
            key = f"{channel}#{j}"
        settings[key] = st
    return _concat(parts, settings, units or {}, files, False)


# --- client side -------------------------------------------------------------------------------
def _options(threshold, hdt, pdt, hlt, max_duration, hlt_origin, energy_scale, energy_unit,
             db_reference, mask_nonfinite, spectra, centroid) -> dict:
    from aekit.hits.features import parse_time

    for name, value, none_ok in (("hdt", hdt, False), ("pdt", pdt, True), ("hlt", hlt, False),
                                 ("max_duration", max_duration, True)):
        parse_time(value, name, 1e6, allow_none=none_ok)
    if hlt_origin not in ("hdt", "last"):
        raise ParameterError("hlt_origin", hlt_origin, "must be 'hdt' or 'last'")
    if centroid not in ("magnitude", "power"):
        raise ParameterError("centroid", centroid, "must be 'magnitude' or 'power'")
    if isinstance(threshold, bool) or not isinstance(threshold, (str, int, float)):
        raise ParameterError("threshold", threshold, "must be a number or a string like '45dB'")
    return dict(hdt=hdt, pdt=pdt, hlt=hlt, max_duration=max_duration, hlt_origin=hlt_origin,
                energy_scale=energy_scale, energy_unit=energy_unit, db_reference=db_reference,
                mask_nonfinite=bool(mask_nonfinite), spectra=bool(spectra), centroid=centroid)


def _write_part(part: Path, frame: pd.DataFrame, attrs: dict, batch_meta: dict) -> int:
    """Write one input's part: what ``Catalogue.write`` writes, plus the ``batch`` attrs.

    ``frame`` comes from :func:`aekit.detect` (standard columns and dtypes already), so it is
    written through pyarrow directly with the metadata that :func:`aekit.read_catalogue`
    reads: building a Catalogue again cost more CPU than detecting a small file (casts, and
    pandas deep-copies the attrs on every column access).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from aekit.catalogue import _jsonable

    frame = frame.copy()
    frame.attrs = {}
    frame["file"] = pd.array([batch_meta["file"]] * len(frame), dtype="string")
    meta = {"source": attrs.get("source") or "detected", "units": attrs.get("units") or {},
            "settings": attrs.get("settings") or {}, "files": attrs.get("files") or [],
            "extra_attrs": {"batch": batch_meta},
            "dtypes": {str(c): str(t) for c, t in frame.dtypes.items()}}
    table = pa.Table.from_pandas(frame, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           b"aekit": json.dumps(_jsonable(meta)).encode()})
    with atomic_write(part) as tmp:
        pq.write_table(table, tmp)
    return len(frame)


def _write_errors(path: Path, rows: list[dict]) -> pd.DataFrame:
    df = pd.DataFrame({c: pd.array([r.get(c) for r in rows], dtype="string")
                       for c in ERROR_COLUMNS})
    with atomic_write(path) as tmp:
        df.to_parquet(tmp, index=False)
    return df


def _write_catalogue(path: Path, parts: list[Path], settings: dict) -> int:
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables, units, files = [], None, []
    mixed: dict[str, dict] = {}
    for p in parts:              # plain Arrow tables: no pandas attrs copied per operation
        t = pq.read_table(p)
        meta = json.loads((t.schema.metadata or {})[b"aekit"])
        f = meta["extra_attrs"]["batch"]["file"]
        files.append(f)
        u = meta.get("units") or {}
        if units is None:
            units = u
        elif u != units:
            mixed[f] = u
        tables.append(t.replace_schema_metadata(None))
    if tables:
        df = pa.concat_tables(tables, promote_options="default").to_pandas()
    else:
        from aekit.hits.detector import _concat

        df = pd.DataFrame(_concat([], {}, {}, [], False))
        df["file"] = pd.array([], dtype="string")
    st = {"batch": settings}
    if mixed:
        st["units_by_file"] = mixed   # the files whose feature units differ from attrs["units"]
    cat = make_catalogue(df, source="detected", units=units, settings=st, files=files)
    cat.write(path)
    return len(cat)


def detect(paths_or_glob: str | os.PathLike | Sequence[str | os.PathLike],
           threshold: float | str, *, output: str | os.PathLike, hdt: float | str,
           pdt: float | str | None = None, hlt: float | str = 0.0,
           max_duration: float | str | None = None, hlt_origin: str = "hdt",
           energy_scale: float | None = None, energy_unit: str | None = None,
           db_reference: float | None = None, mask_nonfinite: bool = False,
           spectra: bool = True, centroid: str = "magnitude",
           sampling_rate: float | None = None, units: str | None = None,
           client: Any = None, workers: int | None = None, scheduler: str | None = None,
           split_samples: int = DEFAULT_SPLIT, strict: bool = False, resume: bool = True,
           progress: bool = True) -> BatchResult:
    """Detect hits in many recordings in parallel (dask.distributed), one Parquet part per file.

    Each input gives exactly the catalogue that ``aekit.detect(aekit.read(path), threshold,
    ...)`` gives (an AEwin DTA: its waveforms), whatever the number of workers: a trace longer
    than ``split_samples`` is cut into pieces at seams where the streaming detector is provably
    idle (``docs/scale.md``) and the pieces are detected in parallel and merged.

    Parameters
    ----------
    paths_or_glob : path, glob pattern or list of them
        Input files: a folder (its files), ``"rec/*.tradb"``, files (see :func:`resolve_inputs`).
        The workers must see the same paths and ``output`` (same machine or a shared file
        system): they read the inputs and write the parts.
    threshold, hdt, pdt, hlt, max_duration, hlt_origin, energy_scale, energy_unit, \
db_reference, mask_nonfinite, spectra, centroid
        As in :func:`aekit.detect` (waveforms are not kept: Parquet cannot hold them).
    output : path
        Output folder (``parts/``, ``catalogue.parquet``, ``errors.parquet``).
    sampling_rate, units : optional
        Hints for formats that store none (``.npy``, CSV), passed to :func:`aekit.read`.
    client : distributed.Client, optional
        Run on this client; otherwise ``scheduler`` or a LocalCluster of ``workers`` processes
        (see :mod:`aekit.batch.cluster`).
    workers : int, optional
        LocalCluster worker processes (one thread each); default: the usable cores.
    scheduler : str, optional
        Address of a running dask scheduler.
    split_samples : int
        Traces longer than this are detected in pieces of about this many samples.
    strict : bool
        Stop at the first failing input (raise :class:`~aekit.errors.FormatError`) instead of
        recording it in ``errors.parquet`` and going on.
    resume : bool
        Skip inputs whose part is current (same sha256 and settings); ``False`` redoes all.
    progress : bool
        Progress bar (files done, failures, ETA) and the dashboard address.

    Returns
    -------
    BatchResult

    Raises
    ------
    ParameterError
        Bad settings or no input; FormatError with ``strict`` when an input fails.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> x = np.zeros(5000); x[1000:1010] = 1e-3
    >>> np.save(d / "a.npy", x); np.save(d / "b.npy", 2 * x)
    >>> from distributed import Client
    >>> with Client(processes=False, n_workers=1, threads_per_worker=1,
    ...             dashboard_address=None) as cl:
    ...     res = detect(d / "*.npy", "40dB", hdt="100us", output=d / "hits",
    ...                  sampling_rate=1e6, units="V", client=cl, progress=False)
    >>> res.n_detected, res.n_hits, res.n_failed
    (2, 2, 0)
    >>> import aekit
    >>> cat = aekit.read(d / "hits" / "catalogue.parquet")
    >>> [round(a, 1) for a in cat.amplitude_db], sorted(p.name for p in (d / "hits").iterdir())
    ([60.0, 66.0], ['catalogue.parquet', 'errors.parquet', 'parts'])
    """
    from distributed import as_completed

    from aekit import __version__
    from aekit.batch.cluster import Progress, cluster

    t0 = time.perf_counter()
    options = _options(threshold, hdt, pdt, hlt, max_duration, hlt_origin, energy_scale,
                       energy_unit, db_reference, mask_nonfinite, spectra, centroid)
    if isinstance(split_samples, bool) or not isinstance(split_samples, (int, np.integer)) or \
            split_samples < 1:
        raise ParameterError("split_samples", split_samples, "must be a positive sample count")
    hints = {k: v for k, v in (("sampling_rate", sampling_rate), ("units", units))
             if v is not None}
    out = Path(output)
    inside = out.resolve()
    # never read our own output as input (``campaign/ -o campaign/hits`` with a recursive glob)
    files = [os.fspath(p) for p in resolve_inputs(paths_or_glob)
             if inside != p and inside not in p.parents]
    if not files:
        raise ParameterError("inputs", os.fspath(paths_or_glob) if isinstance(
            paths_or_glob, (str, os.PathLike)) else "list", "holds only the output folder")
    if out.exists() and not out.is_dir():
        raise ParameterError("output", os.fspath(out), "must be a folder (or not exist yet)")
    parts_dir = out / "parts"
    parts_dir.mkdir(parents=True, exist_ok=True)
    settings = {"threshold": threshold, **options, "read": hints, "aekit": __version__,
                "layout": _FORMAT_VERSION}
    key = settings_key(settings)
    spec = {"threshold": threshold, "options": options, "hints": hints,
            "split": int(split_samples), "parts_dir": os.fspath(parts_dir.resolve()),
            "key": key, "settings": settings}
    part_of = {f: parts_dir / _part_name(Path(f)) for f in files}

    errors: list[dict] = []
    written: dict[str, Path] = {}
    pieces: dict[str, dict] = {}
    n_det = n_skip = n_hits = n_samples = 0
    bar = Progress(len(files), "batch detect", enabled=progress)
    todo = []
    try:
        for f in files:  # current parts are checked here, so a batch with nothing to do starts no
            meta = _part_meta(part_of[f]) if resume else None        # cluster
            if meta and meta.get("key") == key and meta.get("size") == os.path.getsize(f) and \
                    meta.get("sha256") == sha256_file(f):
                written[f] = part_of[f]
                n_skip += 1
                bar.done(skipped=True)
            else:
                todo.append(f)
        with contextlib.ExitStack() as stack:
            cl = stack.enter_context(cluster(client, workers=workers, scheduler=scheduler,
                                             n_tasks=len(todo), quiet=not progress)) \
                if todo else None
            futs = []
            owner: dict[str, str] = {}
            for f in todo:
                futs.append(cl.submit(_first_task, f, spec, pure=False))
                owner[futs[-1].key] = f
            ac = as_completed(futs)
            for fut in ac:
                try:
                    res = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker after retries
                    res = _error(owner.get(fut.key, "?"), exc, None)
                kind = res["kind"]
                f = res["file"]
                if kind == "error":
                    if f in pieces:
                        if pieces[f].get("failed"):
                            continue
                        pieces[f]["failed"] = True
                    errors.append(res)
                    bar.done(ok=False)
                    if strict:
                        for g in futs:
                            g.cancel()
                        raise FormatError(f, f"{res['error']}: {res['message']} (--strict: "
                                             "batch stopped)")
                elif kind == "hits":                      # the worker wrote the part
                    n_hits += res["n_hits"]
                    written[f] = part_of[f]
                    n_det += 1
                    n_samples += res["samples"]
                    bar.done()
                elif kind == "split":
                    n = int(res["n_pieces"])
                    pieces[f] = {"info": res, "got": [None] * n}
                    for k in range(n):
                        g = cl.submit(_piece_task, f, spec, k, pure=False)
                        owner[g.key] = f
                        futs.append(g)
                        ac.add(g)
                elif kind == "piece":
                    rec = pieces[f]
                    if rec.get("failed"):
                        continue
                    rec["got"][res["k"]] = res["traces"]
                    if all(g is not None for g in rec["got"]):
                        info = rec["info"]
                        try:
                            cat = _merge_pieces(rec["got"], [f])
                        except AEKitError as exc:
                            rec["failed"] = True
                            errors.append(_error(f, exc, info["sha256"]))
                            bar.done(ok=False)
                            continue
                        meta = {k: info[k] for k in ("file", "sha256", "format", "size",
                                                     "samples")}
                        meta["pieces"] = len(rec["got"])
                        n_hits += _write_part(part_of[f], _plain(cat), dict(cat.attrs),
                                              {**meta, "key": key, "settings": settings})
                        written[f] = part_of[f]
                        n_det += 1
                        n_samples += info["samples"]
                        rec["got"] = [[]]  # free the pieces
                        bar.done()
    finally:
        bar.close()
        err_df = _write_errors(out / "errors.parquet", errors)
    ordered = [written[f] for f in files if f in written]
    _write_catalogue(out / "catalogue.parquet", ordered, settings)
    return BatchResult(output=out, catalogue_path=out / "catalogue.parquet",
                       parts={f: written[f] for f in files if f in written}, errors=err_df,
                       n_inputs=len(files), n_detected=n_det, n_skipped=n_skip, n_hits=n_hits,
                       n_samples=n_samples, wall_seconds=time.perf_counter() - t0,
                       settings=settings)
