"""Helpers for code that runs one flight or ``N`` flights together along a leading batch axis.

* :func:`matvec` and :func:`dot`: ``M @ v`` and ``a @ b`` where either side may
  carry a leading batch axis.  With no batch axis they are exactly ``M @ v``
  and ``a @ b``, so the one-flight path computes what it computed before
  batching existed (bit for bit).
* :class:`NormalStreams`: one seeded standard-normal stream per flight, drawn
  in blocks.  ``take(k)`` returns the next ``k`` numbers of every stream, the
  same numbers ``rng.standard_normal(k)`` calls on each flight's own generator
  would give, whatever the block size: a :class:`numpy.random.Generator`
  fills ``standard_normal(n)`` one value after another and keeps no state
  between calls, so a block is the concatenation of the calls it replaces
  (``tests/test_batch.py`` checks it).
* :func:`per_flight`: a read-only attribute stored with a batch axis, seen
  without it when the object was built for one flight.

Example
-------
>>> import numpy as np
>>> s = NormalStreams([np.random.default_rng(1), np.random.default_rng(2)], block=4)
>>> a = s.take(3)
>>> bool(np.array_equal(a[1], np.random.default_rng(2).standard_normal(3)))
True
>>> matvec(np.eye(2), np.ones((5, 2))).shape
(5, 2)
"""

from __future__ import annotations

import numpy as np

try:  # the ufunc itself: np.clip's Python wrapper costs several times the work on a 6-element array
    from numpy._core.umath import clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip

__all__ = ["matvec", "dot", "stack_last", "clip", "NormalStreams", "per_flight"]


def matvec(M, v) -> np.ndarray:
    """``M @ v`` with an optional leading batch axis on ``M`` (N, m, n) and/or ``v`` (N, n).

    Without batch axes this is exactly ``M @ v``.

    Parameters
    ----------
    M : ndarray (m, n) or (N, m, n)
        The matrix, or one per flight.
    v : ndarray (n,) or (N, n)
        The vector, or one per flight.

    Example
    -------
    >>> import numpy as np
    >>> matvec(np.ones((3, 2, 2)), np.ones((3, 2))).tolist()[0]
    [2.0, 2.0]
    """
    if M.ndim == 2:
        return M @ v if v.ndim == 1 else v @ M.T
    return np.einsum("...ij,...j->...i", M, v)


def stack_last(cols) -> np.ndarray:
    """Stack values along a new last axis: scalars give a vector (``np.array``), arrays (N,) give (N, k).

    Parameters
    ----------
    cols : sequence
        The values: scalars, or arrays of one shape.

    Example
    -------
    >>> import numpy as np
    >>> stack_last([1.0, 2.0]).shape, stack_last([np.zeros(4), np.ones(4)]).shape
    ((2,), (4, 2))
    """
    return np.stack(cols, axis=-1) if np.ndim(cols[0]) else np.array(cols)


def dot(a, b):
    """``a @ b`` of vectors along the last axis (either may carry a batch axis).

    Parameters
    ----------
    a, b : ndarray (..., n)
        The vectors, along the last axis.

    Example
    -------
    >>> import numpy as np
    >>> dot(np.ones((4, 3)), np.arange(3.0)).tolist()
    [3.0, 3.0, 3.0, 3.0]
    """
    if a.ndim == 1 and b.ndim == 1:
        return a @ b
    return np.einsum("...i,...i->...", a, b)


class NormalStreams:
    """Independent standard-normal streams, one per flight, drawn ``block`` numbers at a time.

    Parameters
    ----------
    rngs : sequence of numpy.random.Generator or int
        One generator (or seed) per stream.
    block : int
        Numbers drawn from a generator at a time (a speed setting only: the
        streams do not depend on it).

    Example
    -------
    >>> import numpy as np
    >>> s = NormalStreams([np.random.default_rng(7)], block=5)
    >>> x = np.concatenate([s.take(2)[0], s.take(4)[0]])
    >>> bool(np.array_equal(x, np.random.default_rng(7).standard_normal(6)))
    True
    """

    def __init__(self, rngs, block: int = 256):
        self.rngs = [r if isinstance(r, np.random.Generator) else np.random.default_rng(r) for r in rngs]
        self.block = int(block)
        n = len(self.rngs)
        self._buf = np.zeros((n, 0))
        self._pos = np.zeros(n, dtype=int)

    def __len__(self) -> int:
        return len(self.rngs)

    def _refill(self, rows, k) -> None:
        # keep each row's unread numbers and append fresh ones: the stream order is preserved
        old = self._buf
        width = max(old.shape[1], self.block, k)
        if width > old.shape[1]:  # a wider buffer: every row is repacked
            self._buf = np.zeros((old.shape[0], width))
            rows = range(old.shape[0])
        for i in rows:
            left = old[i, self._pos[i]:].copy()
            self._buf[i, :left.size] = left
            self._buf[i, left.size:] = self.rngs[i].standard_normal(width - left.size)
            self._pos[i] = 0

    def take(self, k: int, rows=None) -> np.ndarray:
        """The next ``k`` numbers of each stream in ``rows`` (default all), shape (len(rows), k)."""
        if rows is None:
            p = self._pos[0] if len(self.rngs) else 0
            if np.all(self._pos == p) and p + k <= self._buf.shape[1]:  # all streams in step: a slice
                self._pos += k
                return self._buf[:, p:p + k].copy()
            rows = np.arange(len(self.rngs))
        rows = np.asarray(rows, dtype=int)
        short = rows[self._pos[rows] + k > self._buf.shape[1]]
        if short.size:
            self._refill(short, k)
        pos = self._pos[rows]
        out = self._buf[rows[:, None], pos[:, None] + np.arange(k)]
        self._pos[rows] = pos + k
        return out


def per_flight(name: str, doc: str = "", settable: bool = False) -> property:
    """Attribute ``name`` stored as ``_name`` with a leading batch axis (a list or an array).

    Reads give row 0 when the owner was built for one flight (``self._single``),
    the whole batch otherwise.  ``settable``: a list-stored attribute that a
    one-flight owner may assign (stored as ``[value]``).

    Parameters
    ----------
    name : str
        The attribute's name.
    doc : str
        The property's docstring.
    settable : bool
        Whether a one-flight owner may assign it.
    """
    key = "_" + name

    def get(self):
        v = getattr(self, key)
        return v[0] if self._single else v

    def set(self, value):
        if not self._single:
            raise AttributeError(f"{name}: set per flight in a batch")
        setattr(self, key, [value])

    return property(get, set if settable else None, doc=doc)
