"""MISTRAS / Physical Acoustics AEwin ``.DTA`` files (hits, waveforms, time-driven data, setup).

Hits and waveforms are decoded by the ``MistrasDTA`` package (``read_bin``). What it does not
expose is read here from the message structure of the file, following the AEwin "Appendix II"
data file definition (transcribed in ``d-cogswell/MistrasDTA:docs/SPEC.md``): every message is
``LEN(2) ID(1) body`` (IDs 40-49 with a second ID byte); the hardware setup (ID 42) is a list of
``LSUB(2) SUBID(1) body`` sub-messages; time-driven data are ID 2 (and 3, user-forced).

Setup decoded per channel (SPEC units table: threshold and gain in dB, HDT and HLT in steps of
2 us, PDT in steps of 1 us): threshold (sub 22), system gain (sub 23), **preamp gain (sub 20,
"reserved for recording pre-amp gain")**, HDT (24), HLT (25), PDT (26), and the TRA waveform
setup (sub 173.42: hit length in K samples, sample rate in kHz, trigger delay TDLY in samples,
negative = pretrigger, maximum input MXIN in V, trigger threshold in dB).

The amplitude reference (why the waveform peak is 60 dB above AMP)
------------------------------------------------------------------
AEwin reports AMP (and the threshold) in dB(AE) re 1 uV **at the preamp input** (the sensor
output). The waveform samples are ADC counts taken **after** the preamplifier: MistrasDTA scales
them as ``counts * 10 V / (32768 * 10**(gain/20))``, taking out the system gain of sub 23 (0 dB
in a typical file) but not the preamp gain, so its volts are at the **preamp output**. The setup
records the preamp gain in sub 20 (the SPEC's "reserved for recording pre-amp gain"): 60 dB
(0x3C) on every channel of the 210527-CH1-15 test file, exactly the observed offset
(``AMP == floor(20 log10(Vpk / 1 uV) - 60)`` for all 8 hits). aekit therefore divides the
MistrasDTA waveforms by ``10**(preamp_gain_db / 20)`` so that they are volts at the preamp input,
like Vallen's and like AMP; it stores that offset as
``settings["channels"][ch]["amplitude_offset_db"]`` and in each trace's ``preamp_gain_db`` (the
system gain of sub 23 in ``system_gain_db``); the traces' ``gain_db``, the gain still contained in
the samples, is then 0. ``read_dta(path, waveform_reference="preamp-output")`` keeps MistrasDTA's
scaling and sets ``gain_db`` to the preamp gain, so that dB(AE) computed by :mod:`aekit.hits`
are the same either way. If the file's MXIN (173.42) is
not 10 V, the samples are rescaled by MXIN / 10 V (MistrasDTA assumes 10 V).

Hit features in SI: RISE/DURATION us -> s, frequencies kHz -> Hz, SIG STRENGTH pVs -> V s, RMS16
in V; ``energy`` is PAC's absolute energy (ABS-ENERGY, aJ) in J, and the unitless PAC "energy
counts" (ENER, MARSE) are kept as ``energy_counts``.

MistrasDTA 0.1.7 quirks handled here (MistrasDTA is given a patched copy of the bytes, see
``_for_mistrasdta``): its setup loop runs 2 bytes per sub-message past the end of message 42 and
swallows the messages that follow; it fails on a file without a test start date (ID 99) or
without a TRA setup. aekit also checks that it decoded as many hits and waveforms as the file
holds hit and waveform messages.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import struct
import tempfile
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit.catalogue import Catalogue, make_catalogue
from aekit.core import Stream
from aekit.errors import FormatError, ParameterError
from aekit.io._common import UV, check_file, make_trace, reading

__all__ = ["read_dta", "read_dta_hits", "read_dta_settings", "DTARecording", "looks_like_dta",
           "FEATURES"]

#: MistrasDTA/AEwin feature name -> (aekit column, factor from MistrasDTA's value to SI).
#: MistrasDTA already applies the SPEC scalings (RMS16 / 5000 -> V, SIG STRENGTH x 3.05 -> pVs,
#: ABS-ENERGY x 9.31e-4 -> aJ); the factors below take those to V, s, Hz, J, V s.
FEATURES: dict[str, tuple[str, float]] = {
    "RISE": ("rise_time", 1e-6),            # us
    "PCNTS": ("counts_to_peak", 1),
    "COUN": ("counts", 1),
    "ENER": ("energy_counts", 1),           # PAC "energy counts" (MARSE), no unit
    "DURATION": ("duration", 1e-6),         # us
    "AMP": ("amplitude_db", 1),             # dB(AE), integer
    "ASL": ("asl", 1),                      # dB(AE)
    "THR": ("threshold_db", 1),             # dB(AE)
    "A-FRQ": ("frequency_avg", 1e3),        # kHz
    "RMS": ("rms", 1),                      # V (RMS16 / 5000)
    "R-FRQ": ("frequency_reverberation", 1e3),
    "I-FRQ": ("frequency_initiation", 1e3),
    "SIG STRENGTH": ("signal_strength", 1e-12),  # pVs
    "ABS-ENERGY": ("energy", 1e-18),        # aJ (PAC absolute energy)
    "FRQ-C": ("frequency_centroid", 1e3),   # kHz
    "P-FRQ": ("frequency_peak", 1e3),       # kHz
    "RMS8": ("rms", 1),                     # V (8-bit RMS / 20)
    "GAIN": ("gain_db", 1),                 # dB
    "PAC": ("preamp_current", 1),           # raw
    "LOST": ("lost_hits", 1),
}
#: Every AE characteristic (CHID) whose size the AEwin data file definition gives (SPEC.md
#: "AE Characteristics Presently Defined or Planned" and SPEC_supplement.md): CHID ->
#: (MistrasDTA-style name, size in bytes, numpy dtype, factor to the MistrasDTA-style value).
#: CHID 22 (partial powers) has one byte (percent) per partial-power segment of setup 109.
#: 14-16 are the definition's "tentative" reserved sizes, kept as raw integers.
CHIDS: dict[int, tuple[str, int, str, float]] = {
    1: ("RISE", 2, "<u2", 1.0),
    2: ("PCNTS", 2, "<u2", 1.0),
    3: ("COUN", 2, "<u2", 1.0),
    4: ("ENER", 2, "<u2", 1.0),
    5: ("DURATION", 4, "<i4", 1.0),          # signed, as MistrasDTA (always < 2**31 us)
    6: ("AMP", 1, "u1", 1.0),
    7: ("RMS8", 1, "u1", 1 / 20.0),          # obsolete 8-bit RMS: byte / 20 -> V
    8: ("ASL", 1, "u1", 1.0),
    9: ("GAIN", 1, "u1", 1.0),
    10: ("THR", 1, "u1", 1.0),
    11: ("PAC", 1, "u1", 1.0),               # pre-amp current, raw
    12: ("LOST", 4, "<u4", 1.0),             # lost hits per channel
    13: ("A-FRQ", 2, "<u2", 1.0),
    14: ("CHID14", 2, "<u2", 1.0),           # reserved (2-byte duration)
    15: ("CHID15", 6, "raw", 1.0),           # reserved (6-byte TOT)
    16: ("CHID16", 4, "<u4", 1.0),           # reserved (variable TOT, 4 bytes as in TI)
    17: ("RMS", 2, "<u2", 1 / 5000.0),
    18: ("R-FRQ", 2, "<u2", 1.0),
    19: ("I-FRQ", 2, "<u2", 1.0),
    20: ("SIG STRENGTH", 4, "<i4", 3.05),
    21: ("ABS-ENERGY", 4, "<f4", 9.31e-4),
    22: ("PARTIAL POWER", -1, "u1", 1.0),
    23: ("FRQ-C", 2, "<u2", 1.0),
    24: ("P-FRQ", 2, "<u2", 1.0),
}
#: Characteristics seen in real files but absent from the AEwin definition, with the size the
#: files show: CHID 31 is 2 bytes in Micro-SHM-4 files (Rakurai/MistrasDTA fork, 2026). Kept as
#: raw unsigned integers (column ``chid31_raw``) with a warning.
UNDOCUMENTED_CHID_SIZES = {31: 2}

#: What our own byte parsing raises on bad bytes (anything else is a bug and propagates).
_PARSE_ERRORS = (struct.error, IndexError, ValueError, KeyError, UnicodeError, OverflowError)
_INT_COLUMNS = {"counts", "counts_to_peak", "energy_counts", "lost_hits"}

# Message IDs a DTA file may start with (product, continued file, label, date, setup, location,
# test information, product specific, resume).
_FIRST_IDS = {41, 8, 7, 99, 42, 44, 38, 49, 128, 116, 107}


@dataclass
class DTARecording:
    """Everything in one AEwin DTA file.

    Attributes
    ----------
    hits : Catalogue
        AE hits (message 1), ``source="lab-hardware"``.
    waveforms : Stream
        Digital waveforms (message 173.1), one trace per record, linked to their hit by
        ``hit_index`` (and the hits to them by ``waveform_index``).
    time_driven : DataFrame
        Time-driven/user-forced samples (messages 2 and 3) in long form: one row per record and
        channel (``time`` s, ``channel``, ``kind``, then the demand features in SI units and
        parametric inputs in V).
    settings : dict
        Decoded hardware setup (see :func:`read_dta_settings`).
    """

    hits: Catalogue
    waveforms: Stream
    time_driven: pd.DataFrame
    settings: dict[str, Any] = field(default_factory=dict)


# -- message structure ----------------------------------------------------------------------
def _messages(path: Path, data: bytes, lo: int = 0, hi: int | None = None,
              top: bool = True) -> list[tuple[int, int, int, int]]:
    """Split the file into messages: (offset of ID byte, ID, body start, body end).

    The body excludes the length and the ID byte(s). A "continued file" message (ID 8) that
    embeds the setup of the first file after its 8 time bytes is split into those messages too.
    Raises FormatError for a file that is not a chain of length-prefixed messages filling it
    exactly (random bytes, truncation).
    """
    n = len(data) if hi is None else hi
    if top and n < 3:
        raise FormatError(path, f"too short for a DTA file ({n} bytes)")
    out: list[tuple[int, int, int, int]] = []
    i = lo
    while i < n:
        if i + 3 > n:
            raise FormatError(path, f"truncated DTA file: {n - i} stray byte(s) at offset {i}")
        (length,) = struct.unpack_from("<H", data, i)
        mid = data[i + 2]
        if length < 1:
            raise FormatError(path, f"corrupted DTA file: message of length 0 at offset {i}")
        if mid == 0:
            raise FormatError(path, f"corrupted DTA file: illegal message ID 0 at offset {i}")
        end = i + 2 + length
        if end > n:
            raise FormatError(path, f"truncated DTA file: message ID {mid} at offset {i} declares "
                                    f"{length} bytes but only {n - i - 2} remain")
        start = i + 3
        if 40 <= mid <= 49:
            start += 1
        if top and not out and mid not in _FIRST_IDS:
            raise FormatError(path, f"not an AEwin DTA file: first message ID {mid} is not a "
                                    "product, label, date or setup message")
        out.append((i + 2, mid, min(start, end), end))
        if mid == 8 and end - start > 8:
            out += _messages(path, data, start + 8, end, top=False)
        i = end
    return out


def looks_like_dta(head: bytes) -> bool:
    """Whether the first bytes of a file start like an AEwin DTA message chain.

    The first message must have a plausible ID (product, label, date, setup, ...) and every
    message that fits in ``head`` a legal length and ID; a first message longer than ``head``
    is accepted only for the product, setup and continued-file IDs (41, 42, 8).

    Examples
    --------
    >>> looks_like_dta(bytes([3, 0, 41, 0, 100]))
    True
    >>> looks_like_dta(b"RIFF....WAVE")
    False
    """
    i, k = 0, 0
    while i + 3 <= len(head) and k < 16:
        (length,) = struct.unpack_from("<H", head, i)
        mid = head[i + 2]
        if length < 1 or mid == 0 or (k == 0 and mid not in _FIRST_IDS):
            return False
        if i + 2 + length > len(head):
            return k > 0 or mid in (41, 42, 8)
        i += 2 + length
        k += 1
    return k > 0


def _subs(path: Path, data: bytes, start: int, end: int) -> list[tuple[int, int, int]]:
    """Sub-messages of a hardware setup (ID 42) body: (SUBID, body start, body end)."""
    i = start + 2  # MVERN
    out = []
    while i < end:
        if i + 3 > end:
            raise FormatError(path, f"corrupted hardware setup (ID 42) at offset {i}")
        (lsub,) = struct.unpack_from("<H", data, i)
        if lsub < 1 or i + 2 + lsub > end:
            raise FormatError(path, f"corrupted hardware setup (ID 42): sub-message at offset {i} "
                                    f"declares {lsub} bytes, {end - i - 2} remain")
        out.append((data[i + 2], i + 3, i + 2 + lsub))
        i += 2 + lsub
    return out


def _chid_name(cid: int) -> str:
    """MistrasDTA-style name of an AE characteristic (``CHID<n>`` where none is defined)."""
    return CHIDS[cid][0] if cid in CHIDS else f"CHID{cid}"


def _hit_layout(path: Path, settings: dict[str, Any]) -> list[tuple[str, int, int, str, float]]:
    """Byte layout of a hit message body after RTOT(6) and CID(1): (name, offset, size, dtype,
    factor) per decoded value, in file order. Warns for characteristics kept raw, and stops (with a
    warning) at one whose size is not known: the values after it cannot be located."""
    chids = settings.get("hit_chids", [])
    nseg = settings.get("partial_power_segments")
    out: list[tuple[str, int, int, str, float]] = []
    off = 7
    for pos, c in enumerate(chids):
        if c == 22:
            if nseg is None:
                warnings.warn(f"{path}: the hit data set has partial powers (CHID 22) but the file "
                              "has no partial-power setup (109) that says how many: the "
                              f"characteristics after it ({chids[pos + 1:]}) are not decoded",
                              UserWarning, stacklevel=4)
                break
            for k in range(nseg):
                out.append((f"PP{k + 1}", off + k, 1, "u1", 1.0))
            off += nseg
            continue
        if c in CHIDS:
            name, size, dt, f = CHIDS[c]
            if dt == "raw":
                warnings.warn(f"{path}: AE characteristic CHID {c} (reserved, {size} bytes) is "
                              f"kept as a raw integer (column chid{c}_raw)", UserWarning,
                              stacklevel=4)
        elif c in UNDOCUMENTED_CHID_SIZES:
            name, size, dt, f = f"CHID{c}", UNDOCUMENTED_CHID_SIZES[c], "raw", 1.0
            warnings.warn(f"{path}: AE characteristic CHID {c} is not in the AEwin data file "
                          f"definition; its {size} bytes are kept as a raw integer (column "
                          f"chid{c}_raw)", UserWarning, stacklevel=4)
        else:
            warnings.warn(f"{path}: AE characteristic CHID {c} has no size in the AEwin data file "
                          f"definition: it and the characteristics after it ({chids[pos + 1:]}) "
                          "are not decoded (hit times, channels and waveforms are)",
                          UserWarning, stacklevel=4)
            break
        out.append((name, off, size, dt, f))
        off += size
    return out


def _decode_hits(path: Path, data: bytes, msgs, settings: dict[str, Any]) -> dict[str, np.ndarray]:
    """aekit's own decoder of the hit messages (ID 1), for data sets MistrasDTA cannot read.

    Same values and scalings as MistrasDTA's ``read_bin`` (``tests/test_io_mistras.py`` checks
    the two agree on the real file); returns MistrasDTA-style column names."""
    layout = _hit_layout(path, settings)
    need = layout[-1][1] + layout[-1][2] if layout else 7
    starts = np.array([a for _, mid, a, b in msgs if mid == 1], dtype=np.int64)
    lens = np.array([b - a for _, mid, a, b in msgs if mid == 1], dtype=np.int64)
    short = np.flatnonzero(lens < need)
    if short.size:
        raise FormatError(path, f"hit message at offset {int(starts[short[0]]) - 1} has "
                                f"{int(lens[short[0]])} bytes; its data set needs {need}")
    buf = np.frombuffer(data, dtype=np.uint8)
    rec: dict[str, np.ndarray] = {}
    if starts.size:
        t6 = buf[starts[:, None] + np.arange(6)].astype(np.int64)
        ticks = (t6 << (8 * np.arange(6))).sum(axis=1)
        lo = (ticks & 0xFFFFFFFF).astype(np.float64)
        hi = (ticks >> 32).astype(np.float64)
        rec["SSSSSSSS.mmmuuun"] = (lo + 2 ** 32 * hi) * .25e-6     # as MistrasDTA computes it
        rec["CH"] = buf[starts + 6].astype(np.int64)
    else:
        rec["SSSSSSSS.mmmuuun"] = np.zeros(0)
        rec["CH"] = np.zeros(0, dtype=np.int64)
    for name, off, size, dt, f in layout:
        raw = buf[starts[:, None] + off + np.arange(size)] if starts.size else \
            np.zeros((0, size), np.uint8)
        if dt == "raw":
            v = (raw.astype(np.int64) << (8 * np.arange(size))).sum(axis=1)
        else:
            v = raw.copy().view(dt)[:, 0].astype(np.float64)
            if f != 1.0:
                v = v * f
        rec[name] = v
    return rec


def _decode_waveforms(path: Path, data: bytes, msgs, settings: dict[str, Any]) -> list[dict]:
    """aekit's own decoder of the digital waveforms (173.1): MistrasDTA's scaling (10 V full
    scale, system gain of sub 23 removed); a channel without a gain setting gets 0 dB, with a
    warning."""
    chans = settings.get("channels", {})
    out = []
    warned: set[int] = set()
    for _, mid, a, b in msgs:
        if not (mid == 173 and b > a and data[a] == 1):
            continue
        tot = _rtot(data, a + 1)
        cid = data[a + 7]
        cs = chans.get(str(cid), {})
        tra = cs if "sampling_rate" in cs else chans.get("0", {})
        if "sampling_rate" not in tra:
            raise FormatError(path, f"waveform of channel {cid} at offset {a - 1} but no waveform "
                                    "(TRA 173.42) setup for that channel")
        g = cs.get("gain_db")
        if g is None:
            g = 0.0
            if cid not in warned:
                warned.add(cid)
                warnings.warn(f"{path}: no gain setting (sub 23) for channel {cid}; its waveforms "
                              "are scaled with 0 dB system gain", UserWarning, stacklevel=4)
        n = (b - a - 9) // 2
        counts = np.frombuffer(data, dtype="<i2", count=n, offset=a + 9)
        factor = 10.0 / (10 ** (g / 20) * 32768.0)
        v = factor * counts.astype(np.float64)
        out.append({"SSSSSSSS.mmmuuun": tot, "CH": cid, "SRATE": tra["sampling_rate"],
                    "TDLY": -int(tra.get("pretrigger", 0)), "WAVEFORM": v.tobytes()})
    return out


def _needs_own_decoder(data: bytes, msgs, settings: dict[str, Any]) -> str | None:
    """Why MistrasDTA 0.1.7 cannot read this file (None if it can)."""
    from MistrasDTA import MistrasDTA as M

    bad = [c for c in settings.get("hit_chids", []) if c not in M.CHID_to_str]
    if bad:
        return f"hit data set with AE characteristic(s) {bad} that MistrasDTA 0.1.7 cannot decode"
    chans = settings.get("channels", {})
    for _, mid, a, b in msgs:
        if mid == 173 and b > a and data[a] == 1:
            cid = str(data[a + 7])
            if "gain_db" not in chans.get(cid, {}):
                return f"waveforms of channel {cid} without a gain setting (sub 23)"
            if "sampling_rate" not in chans.get(cid, {}):
                return f"waveforms of channel {cid} without a waveform setup (173.42)"
    return None


def _rtot(data: bytes, i: int) -> float:
    lo, hi = struct.unpack_from("<IH", data, i)
    return (lo + (hi << 32)) * 0.25e-6


def _setup(path: Path, data: bytes, msgs) -> dict[str, Any]:
    from MistrasDTA import MistrasDTA as M

    s: dict[str, Any] = {"vendor": "MISTRAS", "channels": {}, "hit_features": [],
                         "demand_features": [], "demand_parametrics": [], "hit_parametrics": 0}
    chans: dict[str, dict[str, Any]] = s["channels"]

    def ch(cid: int) -> dict[str, Any]:
        return chans.setdefault(str(cid), {})

    seen_setup = False
    for _, mid, a, b in msgs:
        body = data[a:b]
        if mid == 8:
            s["continued_file"] = True
        if mid == 109 and len(body) >= 3:      # standalone partial-power setup
            s["partial_power_segments"] = struct.unpack_from("<H", body, 1)[0]
        if mid == 41 and len(body) >= 2:
            text = body[2:].decode("latin-1").replace("\r", "").replace("\x1a", "").strip("\x00")
            s["product"] = " ".join(t.strip() for t in text.split("\n") if t.strip())
        elif mid == 7 and "test_label" not in s:
            s["test_label"] = body.decode("latin-1").strip("\x00").strip()
        elif mid == 99:
            text = body.decode("latin-1").strip("\x00").strip()
            s["test_start_text"] = text
            with contextlib.suppress(ValueError):
                s["test_start"] = datetime.strptime(text, "%a %b %d %H:%M:%S %Y").isoformat()
        elif mid == 42:
            seen_setup = True
            for sid, c, d in _subs(path, data, a, b):
                sb = data[c:d]
                if sid == 5 and len(sb) >= 1:
                    n = sb[0]
                    ids = list(sb[1:1 + n])
                    if len(ids) != n:
                        raise FormatError(path, "corrupted event data set definition (sub 5)")
                    s["hit_chids"] = ids
                    s["hit_features"] = [_chid_name(i) for i in ids]
                    s["hit_parametrics"] = sb[1 + n] if len(sb) > 1 + n else 0
                elif sid == 6 and len(sb) >= 1:
                    n = sb[0]
                    ids = list(sb[1:1 + n])
                    npid = sb[1 + n] if len(sb) > 1 + n else 0
                    pids = list(sb[2 + n:2 + n + npid])
                    bad = [i for i in ids if i not in M.CHID_to_str]
                    if bad or len(ids) != n or len(pids) != npid:
                        raise FormatError(path, f"demand data set definition (sub 6) not "
                                                f"decodable (characteristics {ids})")
                    s["demand_features"] = [M.CHID_to_str[i] for i in ids]
                    s["demand_parametrics"] = pids
                elif sid == 109 and len(sb) >= 3:
                    s["partial_power_segments"] = struct.unpack_from("<H", sb, 1)[0]
                elif sid == 102 and len(sb) >= 2:
                    s["demand_interval"] = struct.unpack_from("<H", sb)[0] * 1e-3  # ms steps
                elif sid == 27 and len(sb) >= 2:
                    s["sampling_interval"] = struct.unpack_from("<H", sb)[0] * 1e-3
                elif sid == 20 and len(sb) >= 2:
                    ch(sb[0])["preamp_gain_db"] = float(sb[1])
                elif sid == 22 and len(sb) >= 2:
                    ch(sb[0])["threshold_db"] = float(sb[1] & 0x7F)
                    ch(sb[0])["threshold_floating"] = bool(sb[1] & 0x80)
                elif sid == 23 and len(sb) >= 2:
                    ch(sb[0])["gain_db"] = float(sb[1])
                elif sid in (24, 25, 26) and len(sb) >= 3:
                    (v,) = struct.unpack_from("<H", sb, 1)
                    key, step_us = {24: ("hdt", 2), 25: ("hlt", 2), 26: ("pdt", 1)}[sid]
                    ch(sb[0])[key] = v * step_us / 1e6
                elif sid == 173 and len(sb) >= 25 and sb[0] == 42:
                    (mvern, adt, sets, slen, cid, hlk, _hits, srate, tmode, tsrc, tdly, mxin,
                     thrd) = struct.unpack_from("<HBBxHBHHHHHhHH", sb, 1)
                    t = ch(cid)
                    t["sampling_rate"] = 1e3 * srate
                    t["hit_length"] = 1024 * hlk
                    t["pretrigger"] = -int(tdly)
                    t["max_input"] = float(mxin)
                    t["tra_threshold_db"] = float(thrd)
    if not seen_setup:
        raise FormatError(path, "not a usable AEwin DTA file: no hardware setup message (ID 42)")
    for c in chans.values():
        if "threshold_db" in c:
            c["threshold"] = UV * 10 ** (c["threshold_db"] / 20)
        # dB between MistrasDTA's waveform volts (preamp output) and dB(AE) (preamp input)
        c["amplitude_offset_db"] = c.get("preamp_gain_db", 0.0)
    s["amplitude_reference"] = (
        "AMP and threshold: dB(AE) re 1 uV at the preamp input. Waveforms are recorded after the "
        "preamp; MistrasDTA removes the system gain (sub 23) only, aekit also divides by "
        "10**(amplitude_offset_db/20), the preamp gain of sub 20, so that they are volts at the "
        "preamp input too.")
    return s


def _time_driven(path: Path, data: bytes, msgs, settings: dict[str, Any]) -> pd.DataFrame:
    from MistrasDTA import MistrasDTA as M

    names = settings["demand_features"]
    str_to_id = {v: k for k, v in M.CHID_to_str.items()}
    sizes = [M.CHID_byte_len[str_to_id[n]] for n in names]
    pids = settings["demand_parametrics"]
    per_ch = 1 + sum(sizes)
    head = 6 + 3 * len(pids)
    buf = np.frombuffer(data, dtype=np.uint8)
    frames = []
    by_len: dict[tuple[int, int], list[int]] = {}
    for _, mid, a, b in msgs:
        if mid in (2, 3):
            by_len.setdefault((b - a, mid), []).append(a)
    for (length, mid), starts in sorted(by_len.items()):
        rest = length - head
        if rest < 0 or rest % per_ch:
            raise FormatError(path, f"time-driven message (ID {mid}) of {length} bytes does not fit "
                                    f"the demand data set ({per_ch} bytes per channel)")
        nch = rest // per_ch
        rows = buf[np.asarray(starts)[:, None] + np.arange(length)]
        lo = rows[:, 0:4].copy().view("<u4")[:, 0].astype(np.float64)
        hi = rows[:, 4:6].copy().view("<u2")[:, 0].astype(np.float64)
        t = (lo + hi * 2.0 ** 32) * 0.25e-6
        cols: dict[str, Any] = {}
        for k, pid in enumerate(pids):
            off = 6 + 3 * k
            raw = rows[:, off + 1:off + 3].copy().view("<u2")[:, 0]
            cols[f"parametric{pid}"] = raw * (10.0 / 32768)  # V (SPEC supplement example)
        n = len(starts)
        out = {"time": np.repeat(t, nch), "kind": np.full(n * nch, "time-driven" if mid == 2
                                                          else "user-forced")}
        chan = np.empty((n, nch), dtype=np.int64)
        feats = {nm: np.empty((n, nch), dtype=np.float64) for nm in names}
        for j in range(nch):
            off = head + j * per_ch
            chan[:, j] = rows[:, off]
            off += 1
            for nm, size in zip(names, sizes):
                seg = rows[:, off:off + size].copy()
                if nm in ("DURATION", "SIG STRENGTH"):
                    v = seg.view("<i4")[:, 0].astype(np.float64)
                elif nm == "ABS-ENERGY":
                    v = seg.view("<f4")[:, 0].astype(np.float64)
                elif size == 1:
                    v = seg[:, 0].astype(np.float64)
                else:
                    v = seg.view("<u2")[:, 0].astype(np.float64)
                if nm == "RMS":
                    v = v / 5000
                elif nm == "SIG STRENGTH":
                    v = v * 3.05
                elif nm == "ABS-ENERGY":
                    v = v * 9.31e-4
                feats[nm][:, j] = v
                off += size
        out["channel"] = chan.reshape(-1).astype(str)
        for nm in names:
            col, factor = FEATURES[nm]
            out[col] = feats[nm].reshape(-1) * factor
        for k, v in cols.items():
            out[k] = np.repeat(v, nch)
        frames.append(pd.DataFrame(out))
    cols_order = ["time", "channel", "kind"] + [FEATURES[n][0] for n in names] + \
        [f"parametric{p}" for p in pids]
    if not frames:
        return pd.DataFrame({c: pd.Series(dtype="string" if c in ("channel", "kind") else "float64")
                             for c in cols_order})
    # records in time order; channels keep their order within a record (stable sort)
    df = pd.concat(frames, ignore_index=True).sort_values("time", kind="stable")
    df = df.reset_index(drop=True)[cols_order]
    df["channel"] = df["channel"].astype("string")
    df["kind"] = df["kind"].astype("string")
    for c in _INT_COLUMNS & set(df.columns):
        df[c] = df[c].round().astype("Int64")
    return df


def _for_mistrasdta(path: Path, data: bytes, msgs) -> bytes:
    """The file's bytes with a pad after each hardware setup message, for MistrasDTA 0.1.7.

    MistrasDTA's setup loop subtracts each sub-message's LSUB from the remaining length but
    consumes LSUB + 2 bytes, so it runs 2 bytes per sub-message past the end of message 42 and
    swallows the messages that follow (in 210527-CH1-15.DTA some 30 kB of ID 116 messages; in
    a file where hits follow the setup closely, the first hits). The pad is one dummy
    sub-message (SUBID 255, which it skips) at least as long as that overrun, so it resumes at
    the next real message. A file without a test start message (ID 99) gets a dummy one, as
    MistrasDTA fails without it. aekit's own parser reads the unmodified bytes.
    """
    pads = []
    for _, mid, a, b in msgs:
        if mid == 42:
            subs = _subs(path, data, a, b)
            over = 2 * len(subs)
            if not over:
                continue
            has_tra = any(sid == 173 and d > c and data[c] == 42 for sid, c, d in subs)
            if has_tra:
                pad = struct.pack("<HB", over, 255) + bytes(over - 1)
            else:
                # MistrasDTA also fails on a setup without a TRA (waveform) setup; the pad is then
                # a TRA setup for "all channels" (CHID 0) that no waveform will use
                lsub = max(over, 26)
                tra = bytes([42]) + struct.pack("<HBBxHBHHHHHhHH", 100, 2, 1, 17, 0, 1, 0, 1000,
                                                0, 1, 0, 10, 0)
                pad = struct.pack("<HB", lsub, 173) + tra + bytes(lsub - 1 - len(tra))
            if over > 0xFFFF:
                raise FormatError(path, f"hardware setup with {len(subs)} sub-messages")
            pads.append((b, pad))
    if not any(mid == 99 for _, mid, _a, _b in msgs):
        # MistrasDTA needs the test start date (ID 99) for its TIMESTAMP column, which aekit
        # does not use; without one it fails on the first hit
        date = b"Thu Jan 01 00:00:00 1970\n\x00"
        pads.insert(0, (0, struct.pack("<HB", len(date) + 1, 99) + date))
    if not pads:
        return data
    parts, prev = [], 0
    for at, pad in pads:
        parts += [data[prev:at], pad]
        prev = at
    parts.append(data[prev:])
    return b"".join(parts)


def _read_bin(path: Path, data: bytes, msgs, skip_wfm: bool):
    from MistrasDTA import MistrasDTA as M

    logger = logging.getLogger()
    with tempfile.TemporaryDirectory(prefix="aekit-dta-") as tmp:
        padded = Path(tmp) / path.name
        padded.write_bytes(_for_mistrasdta(path, data, msgs))
        with reading(path, "AEwin DTA file (MistrasDTA)"):
            # MistrasDTA logs every message at INFO level; keep that out of the user's logs
            level = logger.level
            logger.setLevel(max(level, logging.WARNING))
            try:
                with contextlib.redirect_stdout(io.StringIO()):
                    rec, wfm = M.read_bin(str(padded), skip_wfm=skip_wfm)
            finally:
                logger.setLevel(level)
    n_hits = sum(1 for _, mid, _a, _b in msgs if mid == 1)
    n_wfm = sum(1 for _, mid, a, b in msgs if mid == 173 and b > a and data[a] == 1)
    if len(rec) != n_hits or (not skip_wfm and len(wfm) != n_wfm):
        raise FormatError(path, f"MistrasDTA decoded {len(rec)} hits and {len(wfm)} waveforms, "
                                f"but the file holds {n_hits} hit and {n_wfm} waveform messages")
    return rec, wfm


def _hits(path: Path, rec, settings: dict[str, Any], names: list[str] | None = None,
          n: int | None = None) -> Catalogue:
    names = settings["hit_features"] if names is None else names
    n = len(rec) if n is None else n
    data: dict[str, Any] = {
        "time": np.asarray(rec["SSSSSSSS.mmmuuun"], dtype=np.float64) if n else np.zeros(0),
        "channel": np.asarray(rec["CH"]).astype(str) if n else np.zeros(0, dtype=str),
    }
    extra_units: dict[str, str] = {}
    for nm in names:
        vals = np.asarray(rec[nm], dtype=np.float64) if n else np.zeros(0)
        if nm in FEATURES:
            col, factor = FEATURES[nm]
            vals = vals * factor
        elif nm.startswith("PP"):
            col = f"partial_power_{nm[2:]}"     # percent of the total power in segment k
            extra_units[col] = "%"
        else:
            col = f"{nm.lower()}_raw"           # raw little-endian integer of that CHID
            data[col] = pd.array(np.asarray(rec[nm] if n else [], dtype=np.int64), dtype="Int64")
            continue
        data[col] = pd.array(np.round(vals).astype(np.int64), dtype="Int64") \
            if col in _INT_COLUMNS else vals
    if "amplitude_db" in data:
        data["amplitude"] = UV * 10 ** (data["amplitude_db"] / 20)
        data["magnitude"] = data["amplitude_db"] / 20
    units = {"amplitude": "V", "energy": "J", "signal_strength": "V s", "rms": "V",
             **extra_units}
    cat = make_catalogue(data, source="lab-hardware", units=units, settings=settings,
                         files=[os.fspath(path)])
    cat.attrs["notes"] = {
        "amplitude_db": "AEwin AMP: integer dB(AE) re 1 uV at the preamp input (truncated, so "
                        "amplitude = 1 uV * 10**(AMP/20) is the value rounded down to 1 dB)",
        "energy": "PAC absolute energy (ABS-ENERGY, aJ in the file) converted to J",
        "energy_counts": "PAC energy counts (ENER, MARSE), no unit",
        "rms": "AEwin RMS16 / 5000 in V",
    }
    return cat


def read_dta_settings(path: str | os.PathLike) -> dict[str, Any]:
    """Decode the hardware setup of an AEwin DTA file.

    Returns
    -------
    dict
        ``vendor``, ``product``, ``test_label``, ``test_start`` (ISO, local time of the
        acquisition PC), ``hit_features`` and ``demand_features`` (AEwin names, in file order),
        ``demand_interval`` (s), and ``channels``: channel id (str) -> ``threshold_db`` (dB(AE)),
        ``threshold`` (V at the preamp input), ``gain_db`` (system gain, sub 23),
        ``preamp_gain_db`` (sub 20), ``hdt``, ``hlt``, ``pdt`` (s), ``sampling_rate`` (Hz),
        ``hit_length`` and ``pretrigger`` (samples), ``max_input`` (V), ``tra_threshold_db``,
        ``amplitude_offset_db`` (the preamp gain: dB of MistrasDTA's waveform volts minus
        dB(AE)).

    Examples
    --------
    >>> import struct, tempfile, pathlib
    >>> def msg(mid, body): return struct.pack("<HB", len(body) + 1, mid) + body
    >>> def sub(sid, body): return struct.pack("<HB", len(body) + 1, sid) + body
    >>> setup = b"\\x00" + struct.pack("<H", 103) + sub(22, bytes([1, 40, 6])) + \\
    ...         sub(24, bytes([1, 100, 0])) + sub(20, bytes([1, 40]))
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "t.DTA"
    >>> _ = p.write_bytes(msg(42, setup))
    >>> ch = read_dta_settings(p)["channels"]["1"]
    >>> ch["threshold_db"], ch["hdt"], ch["amplitude_offset_db"]
    (40.0, 0.0002, 40.0)
    """
    p = check_file(path, "AEwin DTA file")
    data = p.read_bytes()
    with reading(p, "AEwin DTA file", errors=_PARSE_ERRORS):
        return _setup(p, data, _messages(p, data))


def read_dta(path: str | os.PathLike, *, waveform_reference: str = "preamp-input",
             skip_waveforms: bool = False,
             preamp_gain_db: float | Mapping[str, float] | None = None) -> DTARecording:
    """Read everything in an AEwin DTA file: hits, waveforms, time-driven data, setup.

    Parameters
    ----------
    path : path-like
        The ``.DTA`` file (recognised by content), also a file that continues an earlier one
        (message 8 with the first file's setup).
    waveform_reference : {"preamp-input", "preamp-output"}
        ``"preamp-input"`` (default): waveforms in volts at the preamp input, the same reference
        as AMP and the threshold (MistrasDTA's volts divided by ``10**(amplitude_offset_db/20)``,
        see the module docstring). ``"preamp-output"``: volts as MistrasDTA scales them (system
        gain removed, preamp gain not).
    skip_waveforms : bool
        Do not decode the waveforms (the Stream is empty).
    preamp_gain_db : float or mapping, optional
        The preamp gain in dB (one value, or per channel id), instead of setup sub-message 20.
        Sub 20 is only "reserved for recording pre-amp gain" in the format and files exist where
        it is wrong, so it is cross-checked: where hits and their waveforms are both present,
        ``waveform peak (dB at the preamp output) - AMP`` must lie within [gain, gain + 1) dB
        (AMP is truncated); if its median is more than 1 dB outside, a warning gives the gain the
        waveforms imply and how to set it. The check is in
        ``settings["channels"][ch]["preamp_gain_check"]``.

    Returns
    -------
    DTARecording

    Raises
    ------
    FormatError
        Missing, empty, truncated, corrupted or mislabelled file.

    Notes
    -----
    Hits and waveforms are decoded by MistrasDTA where it can; where it cannot (AE
    characteristics it lacks, e.g. CHID 22 partial powers or 31; waveforms of a channel without a
    gain setting), by aekit's own decoder of the same messages, which gives the same values on
    files both read. Every characteristic whose size the AEwin definition gives is decoded;
    undocumented ones with a known size are kept as raw integers (``chid31_raw``) and one of
    unknown size ends the decoding of that hit's features (with a warning): the waveforms do not
    depend on the hit data set and are never lost.
    """
    if waveform_reference not in ("preamp-input", "preamp-output"):
        raise ParameterError("waveform_reference", waveform_reference,
                             "must be 'preamp-input' or 'preamp-output'")
    p = check_file(path, "AEwin DTA file")
    data = p.read_bytes()
    with reading(p, "AEwin DTA file", errors=_PARSE_ERRORS):
        msgs = _messages(p, data)
        settings = _setup(p, data, msgs)
        td = _time_driven(p, data, msgs, settings)
    for _, mid, a, b in msgs:
        if mid == 173 and b > a and data[a] == 1 and (b - a - 9) % 2:
            raise FormatError(p, f"corrupted waveform message at offset {a - 1}: odd sample bytes")
    _apply_preamp_gain(p, settings, preamp_gain_db)
    why = _needs_own_decoder(data, msgs, settings)
    if why is None:
        rec, wfm = _read_bin(p, data, msgs, skip_wfm=skip_waveforms)
        hits = _hits(p, rec, settings)
        settings["decoder"] = "MistrasDTA 0.1.7"
    else:
        with reading(p, "AEwin DTA file", errors=_PARSE_ERRORS):
            rec = _decode_hits(p, data, msgs, settings)
            wfm = [] if skip_waveforms else _decode_waveforms(p, data, msgs, settings)
        names = [k for k in rec if k not in ("SSSSSSSS.mmmuuun", "CH")]
        settings["decoder"] = f"aekit ({why})"
        hits = _hits(p, rec, settings, names=names, n=len(rec["CH"]))
    traces = []
    hit_key = {(round(t * 4e6), c): i for i, (t, c) in enumerate(zip(hits["time"],
                                                                       hits["channel"]))}
    wave_index = pd.array([pd.NA] * len(hits), dtype="Int64")
    pairs: dict[str, list[float]] = {}
    amps = hits["amplitude_db"].to_numpy(dtype=float) if "amplitude_db" in hits else None
    for k, row in enumerate(wfm if len(wfm) else []):
        cid = str(int(row["CH"]))
        cs = settings["channels"].get(cid, {})
        x = np.frombuffer(row["WAVEFORM"], dtype=np.float64)
        mxin = cs.get("max_input", 10.0)
        x = x * (mxin / 10.0)  # MistrasDTA assumes MXIN = 10 V
        offset = cs.get("amplitude_offset_db", 0.0)
        thr = cs.get("threshold")
        t0 = float(row["SSSSSSSS.mmmuuun"])
        hi = hit_key.get((round(t0 * 4e6), cid))
        if hi is not None:
            wave_index[hi] = k
            if amps is not None and x.size and np.isfinite(amps[hi]):
                peak = float(np.abs(x).max())
                if peak > 0:
                    pairs.setdefault(cid, []).append(20 * np.log10(peak / UV) - amps[hi])
        full = mxin / 10 ** (cs.get("gain_db", 0.0) / 20)    # ADC full scale, preamp output
        if waveform_reference == "preamp-input":
            x = x / 10 ** (offset / 20)
            full = full / 10 ** (offset / 20)
            gain = 0.0  # nothing left in the samples: dB(AE) come straight from the volts
            ref = "preamp input"
        else:
            gain = offset  # the preamp gain is still in the samples; aekit.hits subtracts it
            ref = f"preamp output (preamp gain {offset:g} dB not removed)"
            thr = None if thr is None else thr * 10 ** (offset / 20)
        traces.append(make_trace(
            x, sampling_rate=float(row["SRATE"]), trigger_time=t0,
            pretrigger=-int(row["TDLY"]), channel=cid, units="V", source_file=p, gain_db=gain,
            time_base=4e6,  # RTOT: integer ticks of 0.25 us
            extra={"trigger_time": t0, "reference": ref, "preamp_gain_db": offset,
                   "system_gain_db": cs.get("gain_db", 0.0),
                   "threshold": thr, "full_scale": full,
                   "hit_index": None if hi is None else int(hi)}))
    _check_preamp_gain(p, settings, pairs)
    if len(hits) and not skip_waveforms:
        attrs = hits.attrs
        hits["waveform_index"] = wave_index
        hits.attrs = attrs
    return DTARecording(hits=hits, waveforms=Stream(traces), time_driven=td, settings=settings)


def _apply_preamp_gain(path: Path, settings: dict[str, Any],
                       preamp_gain_db: float | Mapping[str, float] | None) -> None:
    """Set each channel's amplitude offset from the user's preamp gain, else from sub 20."""
    chans = settings.get("channels", {})
    if preamp_gain_db is None:
        for c in chans.values():
            c["preamp_gain_source"] = "setup sub-message 20" if "preamp_gain_db" in c else "none"
        return
    if isinstance(preamp_gain_db, Mapping):
        given = {str(k): v for k, v in preamp_gain_db.items()}
    else:
        given = {ch: preamp_gain_db for ch in chans}
    for ch, v in given.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or \
                not np.isfinite(v):
            raise ParameterError("preamp_gain_db", v, f"must be a finite gain in dB (channel "
                                                      f"{ch!r})")
        c = chans.setdefault(ch, {})
        if "preamp_gain_db" in c:
            c["preamp_gain_db_setup"] = c["preamp_gain_db"]
        c["preamp_gain_db"] = float(v)
        c["amplitude_offset_db"] = float(v)
        c["preamp_gain_source"] = "user"


def _check_preamp_gain(path: Path, settings: dict[str, Any], pairs: dict[str, list[float]]):
    """Compare each channel's preamp gain with ``waveform peak dB - AMP`` of its hits."""
    bad = []
    for ch, d in sorted(pairs.items()):
        c = settings["channels"].setdefault(ch, {})
        g = c.get("amplitude_offset_db", 0.0)
        med = float(np.median(d))
        # AMP = floor(peak dB at the input) and peak dB at the output = input + gain, so
        # d = output dB - AMP lies in [gain, gain + 1); 1 dB more either way for the analog vs
        # sampled peak
        agrees = g - 1.0 <= med <= g + 2.0
        c["preamp_gain_check"] = {"gain_db": g, "waveform_peak_minus_amp_db": round(med, 3),
                                  "implied_gain_db": round(med - 0.5, 3), "hits": len(d),
                                  "agrees": bool(agrees)}
        if not agrees:
            bad.append((ch, g, med - 0.5, len(d)))
    if bad:
        desc = "; ".join(f"channel {ch}: {g:g} dB in use, {imp:.1f} dB implied by {n} hit(s)"
                         for ch, g, imp, n in bad)
        warnings.warn(f"{path}: the preamp gain disagrees with the waveforms: the waveform peak "
                      f"minus the hardware AMP is not the gain ({desc}). Amplitudes and thresholds "
                      "of the waveforms would be off by the difference; pass "
                      "read_dta(..., preamp_gain_db=<dB>) to set it", UserWarning, stacklevel=3)


def read_dta_hits(path: str | os.PathLike) -> Catalogue:
    """The hits of a DTA file as a :class:`~aekit.Catalogue` (what :func:`aekit.read` returns).

    Columns: ``time`` (s), ``channel``, ``amplitude`` (V at the preamp input, from the integer
    AMP), ``amplitude_db``, ``rise_time``, ``duration`` (s), ``counts``, ``energy`` (J, PAC
    absolute energy), ``energy_counts`` (MARSE), frequencies in Hz, ``magnitude`` =
    ``amplitude_db / 20``, ``waveform_index``; setup in ``attrs["settings"]``.
    """
    return read_dta(path, skip_waveforms=True).hits
