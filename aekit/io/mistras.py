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
}
#: What our own byte parsing raises on bad bytes (anything else is a bug and propagates).
_PARSE_ERRORS = (struct.error, IndexError, ValueError, KeyError, UnicodeError, OverflowError)
_INT_COLUMNS = {"counts", "counts_to_peak", "energy_counts"}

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
                    bad = [i for i in ids if i not in M.CHID_to_str]
                    if bad:
                        raise FormatError(path, f"hit data set uses AE characteristic(s) {bad} "
                                                "that MistrasDTA 0.1.7 cannot decode")
                    s["hit_features"] = [M.CHID_to_str[i] for i in ids]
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


def _hits(path: Path, rec, settings: dict[str, Any]) -> Catalogue:
    names = settings["hit_features"]
    n = len(rec)
    data: dict[str, Any] = {
        "time": np.asarray(rec["SSSSSSSS.mmmuuun"], dtype=np.float64) if n else np.zeros(0),
        "channel": np.asarray(rec["CH"]).astype(str) if n else np.zeros(0, dtype=str),
    }
    for nm in names:
        col, factor = FEATURES[nm]
        vals = np.asarray(rec[nm], dtype=np.float64) * factor if n else np.zeros(0)
        data[col] = pd.array(np.round(vals).astype(np.int64), dtype="Int64") \
            if col in _INT_COLUMNS else vals
    if "amplitude_db" in data:
        data["amplitude"] = UV * 10 ** (data["amplitude_db"] / 20)
        data["magnitude"] = data["amplitude_db"] / 20
    units = {"amplitude": "V", "energy": "J", "signal_strength": "V s", "rms": "V"}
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
             skip_waveforms: bool = False) -> DTARecording:
    """Read everything in an AEwin DTA file: hits, waveforms, time-driven data, setup.

    Parameters
    ----------
    path : path-like
        The ``.DTA`` file (recognised by content).
    waveform_reference : {"preamp-input", "preamp-output"}
        ``"preamp-input"`` (default): waveforms in volts at the preamp input, the same reference
        as AMP and the threshold (MistrasDTA's volts divided by ``10**(amplitude_offset_db/20)``,
        see the module docstring). ``"preamp-output"``: volts as MistrasDTA scales them (system
        gain removed, preamp gain not).
    skip_waveforms : bool
        Do not decode the waveforms (the Stream is empty).

    Returns
    -------
    DTARecording

    Raises
    ------
    FormatError
        Missing, empty, truncated, corrupted or mislabelled file, or content MistrasDTA cannot
        decode.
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
    rec, wfm = _read_bin(p, data, msgs, skip_wfm=skip_waveforms)
    hits = _hits(p, rec, settings)
    traces = []
    hit_key = {(round(t * 4e6), c): i for i, (t, c) in enumerate(zip(hits["time"],
                                                                       hits["channel"]))}
    wave_index = pd.array([pd.NA] * len(hits), dtype="Int64")
    for k, row in enumerate(wfm if len(wfm) else []):
        cid = str(int(row["CH"]))
        cs = settings["channels"].get(cid, {})
        x = np.frombuffer(row["WAVEFORM"], dtype=np.float64)
        mxin = cs.get("max_input", 10.0)
        x = x * (mxin / 10.0)  # MistrasDTA assumes MXIN = 10 V
        offset = cs.get("amplitude_offset_db", 0.0)
        thr = cs.get("threshold")
        if waveform_reference == "preamp-input":
            x = x / 10 ** (offset / 20)
            gain = 0.0  # nothing left in the samples: dB(AE) come straight from the volts
            ref = "preamp input"
        else:
            gain = offset  # the preamp gain is still in the samples; aekit.hits subtracts it
            ref = f"preamp output (preamp gain {offset:g} dB not removed)"
            thr = None if thr is None else thr * 10 ** (offset / 20)
        t0 = float(row["SSSSSSSS.mmmuuun"])
        hi = hit_key.get((round(t0 * 4e6), cid))
        if hi is not None:
            wave_index[hi] = k
        traces.append(make_trace(
            x, sampling_rate=float(row["SRATE"]), trigger_time=t0,
            pretrigger=-int(row["TDLY"]), channel=cid, units="V", source_file=p, gain_db=gain,
            time_base=4e6,  # RTOT: integer ticks of 0.25 us
            extra={"trigger_time": t0, "reference": ref, "preamp_gain_db": offset,
                   "system_gain_db": cs.get("gain_db", 0.0),
                   "threshold": thr,
                   "hit_index": None if hi is None else int(hi)}))
    if len(hits) and not skip_waveforms:
        attrs = hits.attrs
        hits["waveform_index"] = wave_index
        hits.attrs = attrs
    return DTARecording(hits=hits, waveforms=Stream(traces), time_driven=td, settings=settings)


def read_dta_hits(path: str | os.PathLike) -> Catalogue:
    """The hits of a DTA file as a :class:`~aekit.Catalogue` (what :func:`aekit.read` returns).

    Columns: ``time`` (s), ``channel``, ``amplitude`` (V at the preamp input, from the integer
    AMP), ``amplitude_db``, ``rise_time``, ``duration`` (s), ``counts``, ``energy`` (J, PAC
    absolute energy), ``energy_counts`` (MARSE), frequencies in Hz, ``magnitude`` =
    ``amplitude_db / 20``, ``waveform_index``; setup in ``attrs["settings"]``.
    """
    return read_dta(path, skip_waveforms=True).hits
