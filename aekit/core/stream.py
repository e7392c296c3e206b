"""Stream: a list of traces (channels, records) with selection and merging."""

from __future__ import annotations

import fnmatch
from collections.abc import Iterable, Iterator
from typing import Any, overload

import numpy as np

from aekit.core.trace import Trace
from aekit.errors import ParameterError

__all__ = ["Stream"]


class Stream:
    """List-like container of :class:`~aekit.core.Trace` objects.

    Parameters
    ----------
    traces : iterable of Trace, optional

    Examples
    --------
    >>> import numpy as np
    >>> from aekit.core import Trace, Stream
    >>> a = Trace(np.ones(3), sampling_rate=10.0, channel="1", start_index=0)
    >>> b = Trace(np.zeros(2), sampling_rate=10.0, channel="1", start_index=3)
    >>> st = Stream([a, b])
    >>> merged = st.merge()
    >>> len(merged), merged[0].data
    (1, array([1., 1., 1., 0., 0.]))
    """

    def __init__(self, traces: Iterable[Trace] | Trace | None = None):
        if traces is None:
            traces = []
        elif isinstance(traces, Trace):
            traces = [traces]
        self.traces: list[Trace] = []
        for tr in traces:
            self.append(tr)

    # -- list protocol -------------------------------------------------------------------------
    def append(self, trace: Trace) -> Stream:
        """Add a trace; returns ``self``."""
        if not isinstance(trace, Trace):
            raise ParameterError("trace", type(trace).__name__, "a Stream holds aekit Trace objects")
        self.traces.append(trace)
        return self

    def extend(self, traces: Iterable[Trace]) -> Stream:
        """Add several traces; returns ``self``."""
        for tr in traces:
            self.append(tr)
        return self

    def __iter__(self) -> Iterator[Trace]:
        return iter(self.traces)

    def __len__(self) -> int:
        return len(self.traces)

    @overload
    def __getitem__(self, i: int) -> Trace: ...
    @overload
    def __getitem__(self, i: slice) -> Stream: ...

    def __getitem__(self, i):
        if isinstance(i, slice):
            return Stream(self.traces[i])
        return self.traces[i]

    def __add__(self, other: Stream | Trace) -> Stream:
        out = Stream(self.traces)
        return out.extend(other.traces if isinstance(other, Stream) else [other])

    def __repr__(self) -> str:
        lines = [f"Stream of {len(self)} trace(s)"]
        shown = self.traces if len(self) <= 20 else self.traces[:10] + self.traces[-5:]
        for k, tr in enumerate(shown):
            if len(self) > 20 and k == 10:
                lines.append(f"... ({len(self) - 15} more)")
            lines.append(repr(tr))
        return "\n".join(lines)

    def copy(self) -> Stream:
        """Deep copy."""
        return Stream(tr.copy() for tr in self.traces)

    # -- selection -----------------------------------------------------------------------------
    def channels(self) -> list[str]:
        """Channel ids in order of first appearance."""
        return list(dict.fromkeys(tr.stats.channel for tr in self.traces))

    def select(self, channel: str | int | None = None, **fields: Any) -> Stream:
        """Traces whose channel matches (shell wildcards allowed) and whose fields equal ``fields``.

        Examples
        --------
        >>> import numpy as np
        >>> from aekit.core import Trace, Stream
        >>> st = Stream([Trace(np.zeros(2), channel=c) for c in ("1", "2", "12")])
        >>> [tr.stats.channel for tr in st.select(channel="1*")]
        ['1', '12']
        """
        out = []
        for tr in self.traces:
            if channel is not None and not fnmatch.fnmatchcase(tr.stats.channel, str(channel)):
                continue
            if any(tr.stats.get(k) != v for k, v in fields.items()):
                continue
            out.append(tr)
        return Stream(out)

    # -- merging -------------------------------------------------------------------------------
    def merge(self, fill: float | str | None = None, *, split: bool = False) -> Stream:
        """Join the records of each channel into continuous traces.

        Records of one channel are sorted by ``start_index`` and must share ``delta``,
        ``origin_time``, ``units``, ``calib``, ``axis`` and ``gain_db``. Times are integer sample
        indices on one origin, so records that follow each other without a gap
        (``next.start_index == previous.end_index``, e.g. a Vallen continuous-mode tradb) give one
        trace whose sample times are exactly those of the records.

        Parameters
        ----------
        fill : None, float or "interpolate"
            What to do with a gap between records: ``None`` raises :class:`ParameterError`
            naming the channel and the gap (unless ``split``); a number fills it with that
            value; ``"interpolate"`` fills linearly between the neighbouring samples. Overlaps
            are accepted only where the overlapping samples are identical; otherwise they raise.
        split : bool
            ``True``: join only what follows without a gap; a gap, or a record whose clock or
            units differ, starts a new trace of that channel instead of raising (``fill`` must
            then be None). ``aekit detect`` uses this before detecting.

        Returns
        -------
        Stream
            One trace per channel (per contiguous run with ``split``), channels in order of first
            appearance, runs in time order.

        Examples
        --------
        >>> import numpy as np
        >>> from aekit.core import Trace, Stream
        >>> recs = [Trace(np.full(2, k), sampling_rate=10.0, channel="1", start_index=s)
        ...         for k, s in enumerate((0, 2, 10))]
        >>> [(t.stats.start_index, t.stats.npts) for t in Stream(recs).merge(split=True)]
        [(0, 4), (10, 2)]
        """
        if split and fill is not None:
            raise ParameterError("fill", fill, "must be None with split=True (gaps split)")
        out = []
        for ch in self.channels():
            recs = sorted((t for t in self.traces if t.stats.channel == ch),
                          key=lambda t: t.stats.start_index)
            for run in self._runs(ch, recs, split):
                out.append(self._join(ch, run, fill))
        return Stream(out)

    @staticmethod
    def _runs(ch: str, recs: list[Trace], split: bool) -> list[list[Trace]]:
        """Records of one channel grouped into runs that can be joined."""
        runs = [[recs[0]]]
        for t in recs[1:]:
            head = runs[-1][0]
            end = max(r.stats.end_index for r in runs[-1])
            bad = next((key for key in ("delta", "origin_time", "units", "calib", "axis",
                                        "gain_db") if t.stats[key] != head.stats[key]), None)
            if split and (bad is not None or t.stats.start_index != end):
                runs.append([t])
                continue
            if bad is not None:
                raise ParameterError(
                    "stream", f"channel {ch!r}",
                    f"records differ in {bad} ({head.stats[bad]!r} vs {t.stats[bad]!r}); "
                    "cannot merge")
            runs[-1].append(t)
        return runs

    @staticmethod
    def _join(ch: str, recs: list[Trace], fill: float | str | None) -> Trace:
        first = recs[0]
        pieces: list[np.ndarray] = [first.data]
        end = first.stats.end_index
        for t in recs[1:]:
            s = t.stats.start_index
            if s > end:
                gap = s - end
                if fill is None:
                    raise ParameterError(
                        "fill", None,
                        f"channel {ch!r} has a gap of {gap} samples at index {end}; "
                        "pass fill=<value> or fill='interpolate' (or split=True)")
                if fill == "interpolate":
                    a = float(pieces[-1][-1]) if pieces[-1].size else float(t.data[0])
                    b = float(t.data[0]) if t.data.size else a
                    seg = a + (b - a) * np.arange(1, gap + 1) / (gap + 1)
                else:
                    seg = np.full(gap, float(fill))
                pieces.append(seg)
                pieces.append(t.data)
                end = t.stats.end_index
            elif s < end:
                overlap = min(end - s, len(t))
                prev = np.concatenate(pieces)[-(end - s):][:overlap]
                if not np.array_equal(prev, t.data[:overlap]):
                    raise ParameterError(
                        "stream", f"channel {ch!r}",
                        f"records overlap by {end - s} samples at index {s} with different data")
                if t.stats.end_index > end:
                    pieces.append(t.data[end - s:])
                    end = t.stats.end_index
            else:
                pieces.append(t.data)
                end = t.stats.end_index
        dtype = np.result_type(*[p.dtype for p in pieces])
        stats = first.stats.copy()
        if len(recs) > 1:
            stats.records = len(recs)
        return Trace(np.concatenate(pieces).astype(dtype, copy=False), stats)

    def is_contiguous(self) -> bool:
        """Whether every channel's records follow each other with no gap or overlap.

        True for a continuous-mode recording stored as consecutive records (and for a Stream of
        one record per channel); such a Stream merges into one exact trace per channel.

        Examples
        --------
        >>> import numpy as np
        >>> from aekit.core import Trace, Stream
        >>> a = Trace(np.ones(3), sampling_rate=10.0, channel="1", start_index=0)
        >>> b = Trace(np.ones(3), sampling_rate=10.0, channel="1", start_index=3)
        >>> Stream([a, b]).is_contiguous(), Stream([a, a]).is_contiguous()
        (True, False)
        """
        if not len(self):
            return False
        return len(self.merge(split=True)) == len(self.channels()) and all(
            self._contiguous_exact(ch) for ch in self.channels())

    def _contiguous_exact(self, ch: str) -> bool:
        recs = sorted((t for t in self.traces if t.stats.channel == ch),
                      key=lambda t: t.stats.start_index)
        return all(b.stats.start_index == a.stats.end_index for a, b in zip(recs, recs[1:]))

    def plot(self, ax=None, **kwargs):
        """One panel per trace, shared axis; returns the Figure."""
        from aekit.plot.traces import plot_stream

        return plot_stream(self, **kwargs)
