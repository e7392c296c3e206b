"""``aekit detect``: AEwin-like hit detection in waveform files, hits written to Parquet/CSV.

Examples
--------
``aekit detect rec.tradb --threshold 45dB --pdt 200us --hdt 800us --hlt 1000us -o hits.parquet``
reads the waveforms with :func:`aekit.io.read`, runs :func:`aekit.hits.detect` on every channel
and writes the catalogue atomically. Times take ``s``/``ms``/``us``/``ns`` or ``samples``/``steps``
(``--hdt "20 steps"``); the threshold takes ``dB`` (dB(AE) at the preamp input) or a number with
the trace's unit (``100uV``, ``2mm/s``). A bare number is refused where the trace has physical
units (``--threshold 40 --hdt 250`` would be 40 V and 250 s): write ``40dB`` / ``250us``. A bare
threshold is accepted only for samples without units (raw counts).

Records of one channel that follow each other without a gap (a Vallen continuous-mode tradb, a
stream cut into records) are merged into one trace before detection, so a hit that crosses a
record boundary is one hit; the summary says how many records were merged.

``--settings-from-file`` takes the threshold, HDT (Vallen DDT), PDT, HLT (Vallen RAT) and max
duration that the acquisition stored (AEwin DTA setup; the Vallen pridb beside a tradb), per
channel; options given on the command line override them.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any

from aekit.errors import FormatError, ParameterError

__all__ = ["register", "run", "file_settings"]

#: Inputs with at least this many samples in all get a progress bar.
PROGRESS_MIN_SAMPLES = 10_000_000

_BARE = re.compile(r"\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\s*")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``detect`` subcommand to an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "detect", help="detect AE hits (threshold/PDT/HDT/HLT) in waveform files",
        description="AEwin-like hit detection (threshold, PDT, HDT, HLT, max duration) in "
                    "waveform files read by aekit.io.read; one catalogue of hits with the "
                    "standard features. Times: '200us', '0.8ms', '20 samples'/'20 steps'; "
                    "threshold: '45dB' (dB(AE) at the preamp input), '100uV', or a bare number "
                    "for unitless samples. Contiguous records of a channel are merged first.")
    p.add_argument("files", nargs="+", metavar="FILE", help="waveform file(s)")
    p.add_argument("--threshold", default=None, help="e.g. 45dB, 100uV, 2mm/s")
    p.add_argument("--hdt", default=None, help="hit definition time (Vallen DDT), e.g. 800us")
    p.add_argument("--pdt", default=None, help="peak definition time (default: none)")
    p.add_argument("--hlt", default=None, help="hit lockout time (Vallen RAT), default 0")
    p.add_argument("--max-duration", default=None, help="longest hit, e.g. 100ms (default none)")
    p.add_argument("--settings-from-file", action="store_true",
                   help="use the threshold, HDT/DDT, PDT, HLT/RAT and max duration stored in "
                        "the file (AEwin DTA; the pridb beside a Vallen tradb); options given "
                        "here override them")
    p.add_argument("--hlt-origin", choices=("hdt", "last"), default="hdt",
                   help="HLT counted from the end of HDT (AEwin, default) or the last crossing")
    p.add_argument("--energy-scale", type=float, default=None,
                   help="factor on sum(x^2) dt (default 1e14 = Vallen eu for volts)")
    p.add_argument("--energy-unit", default=None, help="unit string for --energy-scale")
    p.add_argument("--mask-nonfinite", action="store_true",
                   help="treat NaN/Inf samples as 0 instead of stopping with an error")
    p.add_argument("--no-spectra", action="store_true",
                   help="skip frequency_peak / frequency_centroid (one FFT per hit)")
    p.add_argument("--spectrum-window", default=None,
                   help="spectra from at most this much of each hit from its first crossing, "
                        "e.g. 4096samples or 1ms (default: the whole hit)")
    p.add_argument("--no-merge", action="store_true",
                   help="detect record by record even where records are contiguous")
    p.add_argument("--sampling-rate", type=float, default=None,
                   help="sampling rate in Hz, for formats that store none (.npy, .csv)")
    p.add_argument("--units", default=None,
                   help="units of the samples, for formats that store none (e.g. V)")
    p.add_argument("--threads", type=int, default=None, help="threads (default all cores)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("-o", "--output", required=True, help="output catalogue (.parquet or .csv)")
    p.set_defaults(func=run)
    return p


def _check_time(name: str, value: str | None) -> None:
    """A bare number is seconds in the API; on the command line it is refused (except 0)."""
    if value is None or not isinstance(value, str) or not _BARE.fullmatch(value):
        return
    if float(value) == 0.0:
        return
    raise ParameterError(f"--{name}", value,
                         f"has no unit; write e.g. '{value.strip()}us', '{value.strip()}ms' or "
                         f"'{value.strip()} samples' (a bare number would be {value.strip()} s)")


def _check_threshold(value: str, units: str) -> None:
    if units and _BARE.fullmatch(value):
        v = value.strip()
        hint = f"'{v}dB' (dB(AE)) or '{v}uV'" if units == "V" else f"'{v}{units}'"
        raise ParameterError(
            "--threshold", value,
            f"has no unit but the samples are in {units!r}; write e.g. {hint} (a bare number "
            f"would be {v} {units})")


def file_settings(path: str | Path) -> dict[str, dict[str, Any]]:
    """Detection settings stored in a recording, per channel: ``threshold`` (dB string),
    ``hdt``, ``pdt``, ``hlt``, ``max_duration`` (seconds or None).

    AEwin DTA: setup sub-messages 22 (threshold), 24 (HDT), 25 (HLT), 26 (PDT). Vallen: the
    acquisition XML of the pridb (``Thr``, ``DDT`` as HDT, ``PDT`` (0: none), ``RAT`` in us as
    HLT, ``MaxDur`` in ms). Raises :class:`ParameterError` if the file stores none.
    """
    from aekit.io import detect_format, read_dta_settings, read_vallen_settings

    p = Path(path)
    fmt = detect_format(p)
    out: dict[str, dict[str, Any]] = {}
    if fmt == "mistras-dta":
        for ch, s in read_dta_settings(p).get("channels", {}).items():
            if "threshold_db" not in s or "hdt" not in s:
                continue
            out[ch] = {"threshold": f"{s['threshold_db']:g}dB", "hdt": s["hdt"],
                       "pdt": s.get("pdt") or None, "hlt": s.get("hlt", 0.0),
                       "max_duration": None}
    elif fmt.startswith("vallen-"):
        pri = p if fmt == "vallen-pridb" else p.with_suffix(".pridb")
        if pri.is_file():
            for ch, s in read_vallen_settings(pri).get("channels", {}).items():
                if "threshold_db" not in s or "ddt" not in s:
                    continue
                out[ch] = {"threshold": f"{s['threshold_db']:g}dB", "hdt": s["ddt"],
                           "pdt": s.get("pdt") or None,
                           "hlt": (s.get("rat") or 0.0) * 1e-6,
                           "max_duration": s.get("max_duration")}
    if not out:
        raise ParameterError("--settings-from-file", str(p),
                             "the file stores no detection settings (threshold and HDT/DDT); "
                             "give --threshold and --hdt")
    return out


def run(args: argparse.Namespace) -> int:
    """Run ``aekit detect``; returns the exit status."""
    import pandas as pd

    from aekit.catalogue import make_catalogue
    from aekit.core import Stream
    from aekit.hits import detect
    from aekit.io import detect_format, read, read_dta

    out = Path(args.output)
    if out.suffix.lower() not in (".parquet", ".pq", ".csv"):
        raise ParameterError("--output", str(out), "must end in .parquet or .csv")
    for name in ("hdt", "pdt", "hlt", "max_duration"):
        _check_time(name.replace("_", "-"), getattr(args, name))
    if not args.settings_from_file:
        if args.threshold is None or args.hdt is None:
            raise ParameterError("--threshold/--hdt", None,
                                 "both are required (or --settings-from-file)")
    hints = {k: v for k, v in (("sampling_rate", args.sampling_rate), ("units", args.units))
             if v is not None}
    groups: list[tuple[dict[str, Any], list]] = []   # (settings, traces)
    n_records = 0
    merged_note = []
    for f in args.files:
        # an AEwin DTA holds hits and their waveforms: detect on the waveforms
        data = read_dta(f).waveforms if detect_format(f) == "mistras-dta" else read(f, **hints)
        if not isinstance(data, Stream):
            raise FormatError(f, f"holds {type(data).__name__} (hits or a table), not waveforms")
        n_records += len(data)
        if len(data) and not args.no_merge:
            merged = data.merge(split=True)
            if len(merged) < len(data):
                merged_note.append(f"{f}: {len(data)} records merged into {len(merged)} "
                                   f"contiguous trace(s)")
            data = merged
        stored = file_settings(f) if args.settings_from_file else {}
        for tr in data:
            s = dict(stored.get(tr.stats.channel, {}))
            if args.settings_from_file and not s and (args.threshold is None or args.hdt is None):
                raise ParameterError("--settings-from-file", str(f),
                                     f"no stored settings for channel {tr.stats.channel!r}")
            for key in ("threshold", "hdt", "pdt", "hlt", "max_duration"):
                v = getattr(args, key)
                if v is not None:
                    s[key] = v
            s.setdefault("pdt", None)
            s.setdefault("hlt", "0")
            s.setdefault("max_duration", None)
            if isinstance(s["threshold"], str):
                _check_threshold(s["threshold"], tr.stats.units or "")
            for g, trs in groups:
                if g == s:
                    trs.append(tr)
                    break
            else:
                groups.append((s, [tr]))
    total = sum(len(tr) for _, trs in groups for tr in trs)
    cats = []
    for s, trs in groups:
        cats.append(detect(Stream(trs), s["threshold"], hdt=s["hdt"], pdt=s["pdt"],
                           hlt=s["hlt"], max_duration=s["max_duration"],
                           hlt_origin=args.hlt_origin, energy_scale=args.energy_scale,
                           energy_unit=args.energy_unit, mask_nonfinite=args.mask_nonfinite,
                           spectra=not args.no_spectra, spectrum_window=args.spectrum_window,
                           threads=args.threads,
                           progress=(not args.quiet) and total >= PROGRESS_MIN_SAMPLES))
    if len(cats) == 1:
        cat = cats[0]
    else:
        frames = [pd.DataFrame(c) for c in cats if len(c)] or [pd.DataFrame(cats[0])]
        df = pd.concat(frames, ignore_index=True).sort_values(["time", "channel"],
                                                              kind="stable")
        settings = {"channels": {k: v for c in cats
                                 for k, v in c.attrs["settings"].get("channels", {}).items()}}
        cat = make_catalogue(df.reset_index(drop=True), source="detected",
                             units=cats[0].attrs.get("units", {}), settings=settings)
    cat.attrs["files"] = [str(f) for f in args.files]
    if merged_note:
        cat.attrs["settings"]["merged_records"] = merged_note
    cat.write(out)
    if not args.quiet:
        for line in merged_note:
            print(line, file=sys.stderr)
        nch = len({tr.stats.channel for _, trs in groups for tr in trs})
        print(f"{len(cat)} hits in {nch} channel(s), {total} samples "
              f"({n_records} records) -> {out}", file=sys.stderr)
    return 0
