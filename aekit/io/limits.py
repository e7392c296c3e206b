"""How much memory a reader may allocate for what one file expands to.

Compressed and indexed formats can claim far more data than their bytes hold: a zlib stream or a
zip member that inflates 1000x, a Parquet file whose run-length encoding holds 3e8 rows in 2.7
MB, a miniSEED header that claims 65,535 samples in a 4 KiB record. Every reader checks what a
file *says* it holds against two bounds before it allocates anything:

* what the file can plausibly hold (a stored array is no larger than its bytes, deflate expands
  at most about 1032x, a miniSEED record holds no more samples than its data area has room for);
* an absolute limit on the bytes one read may decode, :func:`max_decoded_bytes`.

A file over either bound is refused with :class:`~aekit.errors.FormatError` naming the file, the
claimed size and the limit.

The limit defaults to :data:`DEFAULT_MAX_DECODED_BYTES` (4 GiB) and is overridden, in order of
precedence, by :func:`decoded_bytes_limit` (a context manager, for one block of code), or the
environment variable ``AEKIT_MAX_DECODED_BYTES`` (bytes, an integer; suffixes ``K``, ``M``,
``G`` for KiB, MiB, GiB are accepted).

Examples
--------
>>> from aekit.io import limits
>>> limits.max_decoded_bytes() == limits.DEFAULT_MAX_DECODED_BYTES
True
>>> with limits.decoded_bytes_limit("64M"):
...     limits.max_decoded_bytes()
67108864
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

from aekit.errors import FormatError, ParameterError

__all__ = ["DEFAULT_MAX_DECODED_BYTES", "ENV_VAR", "DEFLATE_MAX_RATIO", "max_decoded_bytes",
           "decoded_bytes_limit", "check_decoded_size"]

#: Default limit on the bytes one read may decode (4 GiB).
DEFAULT_MAX_DECODED_BYTES = 4 << 30
#: Environment variable that overrides the default.
ENV_VAR = "AEKIT_MAX_DECODED_BYTES"
#: Largest expansion deflate (zlib, zip) can achieve: 258 bytes from 2 bits, about 1032:1.
DEFLATE_MAX_RATIO = 1032

_override: list[int] = []
_SUFFIX = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


def _parse(value: object, name: str) -> int:
    text = str(value).strip().upper().removesuffix("B").removesuffix("I")
    mult = 1
    if text and text[-1] in _SUFFIX:
        mult, text = _SUFFIX[text[-1]], text[:-1]
    try:
        n = int(text) * mult
    except ValueError:
        raise ParameterError(name, value, "must be a whole number of bytes (suffix K, M or G "
                                          "allowed), e.g. 2G") from None
    if n <= 0:
        raise ParameterError(name, value, "must be a positive number of bytes")
    return n


def max_decoded_bytes() -> int:
    """The limit in force: the innermost :func:`decoded_bytes_limit`, else ``$AEKIT_MAX_DECODED_
    BYTES``, else :data:`DEFAULT_MAX_DECODED_BYTES`."""
    if _override:
        return _override[-1]
    env = os.environ.get(ENV_VAR)
    if env:
        return _parse(env, ENV_VAR)
    return DEFAULT_MAX_DECODED_BYTES


@contextlib.contextmanager
def decoded_bytes_limit(limit: int | str) -> Iterator[int]:
    """Set the limit on decoded bytes inside a ``with`` block (bytes, or ``"512M"``...)."""
    n = _parse(limit, "limit")
    _override.append(n)
    try:
        yield n
    finally:
        _override.pop()


def check_decoded_size(path: str | os.PathLike | None, claimed: int | float, what: str,
                       plausible: int | float | None = None) -> int:
    """Refuse (FormatError) a ``claimed`` decoded size above the limit or above ``plausible``.

    Parameters
    ----------
    path : path-like or None
        The file, for the message.
    claimed : int or float
        Bytes the file says the content decodes to (a float for products that may overflow).
    what : str
        What is being decoded, for the message (``"member 'a'"``, ``"setup XML"``).
    plausible : int or float, optional
        The most the file's bytes can hold (e.g. deflate's ratio times the compressed size).

    Returns
    -------
    int
        ``claimed`` as an int.

    Examples
    --------
    >>> check_decoded_size(None, 1000, "array", plausible=2000)
    1000
    >>> check_decoded_size(None, 5000, "array", plausible=2000)
    Traceback (most recent call last):
    ...
    aekit.errors.FormatError: array claims 5000 bytes, more than the file can hold (2000 bytes)
    """
    limit = max_decoded_bytes()
    if not claimed >= 0:
        raise FormatError(path, f"{what} claims a size of {claimed!r} bytes")
    if plausible is not None and claimed > plausible:
        raise FormatError(path, f"{what} claims {claimed:.0f} bytes, more than the file can "
                                f"hold ({plausible:.0f} bytes)")
    if claimed > limit:
        raise FormatError(path, f"{what} would decode to {claimed:.0f} bytes, over the limit of "
                                f"{limit} bytes (raise it with ${ENV_VAR} or "
                                "aekit.io.limits.decoded_bytes_limit)")
    return int(claimed)
