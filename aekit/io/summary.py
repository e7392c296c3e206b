"""One-screen summaries of recordings (what ``aekit info`` prints)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from aekit.catalogue import Catalogue
from aekit.core import Stream

__all__ = ["describe", "format_summary"]

# (settings key, column title, factor for display, format)
_SETTING_COLUMNS = [
    ("threshold_db", "thr [dB]", 1.0, "{:g}"),
    ("threshold", "thr [uV]", 1e6, "{:.2f}"),
    ("pdt", "PDT [us]", 1e6, "{:g}"),
    ("hdt", "HDT [us]", 1e6, "{:g}"),
    ("hlt", "HLT [us]", 1e6, "{:g}"),
    ("ddt", "DDT [us]", 1e6, "{:g}"),
    ("rat", "RAT", 1.0, "{:g}"),
    ("gain_db", "gain [dB]", 1.0, "{:g}"),
    ("preamp_gain_db", "preamp [dB]", 1.0, "{:g}"),
    ("sampling_rate", "fs [MHz]", 1e-6, "{:g}"),
    ("pretrigger", "pretrig [samples]", 1.0, "{:g}"),
    ("hit_length", "wave [samples]", 1.0, "{:g}"),
]


def _stream_facts(st: Stream) -> dict[str, Any]:
    if not len(st):
        return {"records": 0}
    rates = sorted({tr.stats.sampling_rate for tr in st})
    n = [tr.stats.npts for tr in st]
    start = min(tr.stats.starttime for tr in st)
    end = max(tr.stats.endtime + tr.stats.delta for tr in st)
    out = {"records": len(st), "channels": sorted(st.channels(), key=_chan_key),
           "sampling_rate": rates, "record_samples": (min(n), max(n)),
           "start": start, "duration": end - start}
    if len(st) > len(st.channels()):
        # several records per channel: gap-free (continuous-mode) or not
        out["continuous"] = bool(st.is_contiguous())
    return out


def _chan_key(c: str):
    return (0, int(c), "") if str(c).isdigit() else (1, 0, str(c))


def describe(path: str | os.PathLike, *, sampling_rate: float | None = None) -> dict[str, Any]:
    """Facts about a recording: format, channels, sampling rate, duration, counts, settings.

    Vallen files are summarised together with their siblings of the same stem (a tradb's
    settings come from the pridb beside it). ``sampling_rate`` is used for formats that store
    none (npy, npz, CSV).

    Returns
    -------
    dict
        ``file``, ``format``, and where known ``hits``, ``records`` (waveforms),
        ``time_driven``, ``channels``, ``sampling_rate`` (list, Hz), ``record_samples``
        (min, max), ``start``/``duration`` (s), ``settings`` (per channel) and ``info``
        (vendor, product, software, ...).

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.npy"
    >>> np.save(p, np.zeros((1000, 2)))
    >>> d = describe(p, sampling_rate=1e6)
    >>> d["format"], d["records"], d["channels"]
    ('npy', 2, ['1', '2'])
    """
    from aekit import io as aio

    p = Path(path)
    fmt = aio.detect_format(p)
    out: dict[str, Any] = {"file": os.fspath(p), "format": fmt}
    settings: dict[str, Any] = {}
    if fmt.startswith("vallen-"):
        pri = p.with_suffix(".pridb") if fmt != "vallen-pridb" else p
        if fmt == "vallen-pridb" or (pri.is_file() and aio.detect_format(pri) == "vallen-pridb"):
            hits = aio.read_pridb(pri)
            settings = hits.attrs["settings"]
            if fmt == "vallen-pridb":
                from aekit.io.vallen import last_record_time

                out["hits"] = len(hits)
                out.update(_hit_facts(hits))
                end = last_record_time(pri)
                if end is not None:
                    out["start"], out["duration"] = 0.0, end
        if fmt == "vallen-tradb":
            out.update(_stream_facts(aio.read_tradb(p, settings=settings)))
        elif fmt == "vallen-trfdb":
            feats = aio.read_trfdb(p)
            out["feature_records"] = len(feats)
            out["features"] = list(feats.columns)
        elif settings.get("transient_sampling_rate"):
            out["sampling_rate"] = [settings["transient_sampling_rate"]]
    elif fmt == "mistras-dta":
        rec = aio.read_dta(p)
        settings = rec.settings
        out["hits"] = len(rec.hits)
        out.update(_hit_facts(rec.hits))
        wf = _stream_facts(rec.waveforms)
        out["records"] = wf.pop("records")
        out["record_samples"] = wf.get("record_samples")
        out["sampling_rate"] = wf.get("sampling_rate")
        td = rec.time_driven
        out["time_driven"] = int(td["time"].nunique()) if len(td) else 0
        times = np.concatenate([rec.hits["time"].to_numpy(float), td["time"].to_numpy(float)])
        if times.size:
            out["start"], out["duration"] = 0.0, float(times.max())
        used = set(rec.hits["channel"]) | set(rec.waveforms.channels())
        if used:
            out["channels"] = sorted(used, key=_chan_key)
        out["setup_channels"] = sorted(settings.get("channels", {}), key=_chan_key)
    elif fmt == "catalogue":
        cat = aio.read(p)
        out["hits"] = len(cat)
        out.update(_hit_facts(cat))
        settings = cat.attrs.get("settings", {})
    else:
        hints = {} if sampling_rate is None else {"sampling_rate": sampling_rate}
        obj = aio.read(p, **hints)
        if isinstance(obj, Stream):
            out.update(_stream_facts(obj))
    out["settings"] = settings.get("channels", {}) if settings else {}
    out["info"] = {k: v for k, v in (settings or {}).items()
                   if k in ("vendor", "product", "software", "test_start", "test_label",
                            "demand_interval", "feature_sampling_rate", "continuous_mode")
                   and v not in (None, "")}
    return out


def _hit_facts(hits: Catalogue) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if len(hits):
        out["channels"] = sorted(set(hits["channel"].astype(str)), key=_chan_key)
        t = hits["time"].to_numpy(float)
        out["hit_times"] = (float(t.min()), float(t.max()))
        if "amplitude_db" in hits:
            a = hits["amplitude_db"].to_numpy(float)
            out["amplitude_db"] = (float(np.nanmin(a)), float(np.nanmax(a)))
    return out


def _fmt_seconds(t: float) -> str:
    if t >= 3600:
        return f"{t:.6g} s ({t / 3600:.2f} h)"
    if t >= 1e-3 or t == 0:
        return f"{t:.6g} s"
    return f"{t * 1e6:.6g} us"


def format_summary(d: dict[str, Any]) -> str:
    """Render :func:`describe`'s dict as a readable block of text with a settings table."""
    rows: list[tuple[str, str]] = [("file", d["file"]), ("format", d["format"])]
    for k, v in d.get("info", {}).items():
        if k == "feature_sampling_rate":
            rows.append(("feature clock", f"{v / 1e6:g} MHz"))
        elif k == "demand_interval":
            rows.append(("time-driven interval", _fmt_seconds(v)))
        else:
            rows.append((k.replace("_", " "), str(v)))
    if "channels" in d:
        rows.append(("channels", f"{len(d['channels'])}: {', '.join(d['channels'])}"))
    if d.get("sampling_rate"):
        rows.append(("sampling rate", ", ".join(f"{r / 1e6:g} MHz" if r >= 1e5 else f"{r:g} Hz"
                                                for r in d["sampling_rate"])))
    if "duration" in d:
        rows.append(("duration", _fmt_seconds(d["duration"])))
    if "hits" in d:
        extra = ""
        if "hit_times" in d:
            extra = f" (t = {d['hit_times'][0]:.7g} - {d['hit_times'][1]:.7g} s"
            if "amplitude_db" in d:
                extra += f", {d['amplitude_db'][0]:.4g} - {d['amplitude_db'][1]:.4g} dB(AE)"
            extra += ")"
        rows.append(("hits", f"{d['hits']}{extra}"))
    if "records" in d:
        rs = d.get("record_samples")
        span = ""
        if rs:
            span = f" of {rs[0]} samples" if rs[0] == rs[1] else f" of {rs[0]}-{rs[1]} samples"
        rows.append(("waveform records", f"{d['records']}{span}"))
    if "continuous" in d:
        rows.append(("continuous", "yes: the records follow each other without a gap (one "
                                   "exact trace per channel; aekit detect merges them)"
                     if d["continuous"] else "no: gaps between records"))
    if "feature_records" in d:
        rows.append(("feature records", str(d["feature_records"])))
    if "time_driven" in d:
        rows.append(("time-driven records", str(d["time_driven"])))
    if "features" in d:
        rows.append(("features", ", ".join(d["features"])))
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    table = _settings_table(d.get("settings", {}), d.get("channels"))
    if table:
        lines += ["", "acquisition settings:", table]
    return "\n".join(lines)


def _settings_table(settings: dict[str, dict[str, Any]], used: list[str] | None) -> str:
    if not settings:
        return ""
    chans = sorted(settings, key=_chan_key)
    # show the channels that recorded something; all of them if none did
    if used:
        shown = [c for c in chans if c in set(used)] or chans
    else:
        shown = chans
    cols = [c for c in _SETTING_COLUMNS if any(c[0] in settings[ch] for ch in shown)]
    if not cols:
        return ""
    header = ["channel"] + [c[1] for c in cols]
    body = []
    for ch in shown:
        s = settings[ch]
        row = [ch]
        for key, _, factor, fmt in cols:
            v = s.get(key)
            row.append("-" if v is None else fmt.format(round(v * factor, 9)))
        body.append(row)
    widths = [max(len(r[i]) for r in [header] + body) for i in range(len(header))]
    out = ["  ".join(h.rjust(w) for h, w in zip(header, widths))]
    out.append("  ".join("-" * w for w in widths))
    out += ["  ".join(v.rjust(w) for v, w in zip(r, widths)) for r in body]
    if used and len(shown) < len(chans):
        out.append(f"({len(chans) - len(shown)} configured channel(s) without data not shown)")
    return "\n".join(out)

