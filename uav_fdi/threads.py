"""One BLAS thread unless the user chose otherwise: call :func:`limit_blas_threads` before numpy loads.

The matrices of this package are small (9x9 models, per-flight vectors, batches
of 6-wide rows): BLAS threads cost more than they give.  Measured on 2 cores: a
14 s built-in flight took 2.4 s of CPU with one thread and 5.8-7.8 s with
OpenBLAS's default.  The ``uav-fdi`` command and the test suite call it; a
library user who imports numpy first keeps their own setting.  Worker processes
the package starts itself (a campaign's process pool) get one thread through
:func:`one_blas_thread_for_children`, whatever the parent loaded.
"""

from __future__ import annotations

import contextlib
import os

__all__ = ["limit_blas_threads", "one_blas_thread_for_children"]

_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def limit_blas_threads() -> None:
    """Set the BLAS thread variables to 1 where the environment does not set them."""
    for var in _VARS:
        os.environ.setdefault(var, "1")


@contextlib.contextmanager
def one_blas_thread_for_children():
    """Processes started in the block get one BLAS thread where the environment does not choose.

    The parent's environment is restored afterwards.  On 2 cores, two processes
    flying N = 500 batches side by side took 42 ms a flight each with
    OpenBLAS's default threads, and 17 ms with one thread.

    Example
    -------
    >>> import os, subprocess, sys
    >>> before = dict(os.environ)
    >>> with one_blas_thread_for_children():
    ...     out = subprocess.run([sys.executable, "-c", "import os; print(os.environ['OMP_NUM_THREADS'])"],
    ...                          capture_output=True, text=True).stdout.strip()
    >>> out in ("1", before.get("OMP_NUM_THREADS")), dict(os.environ) == before
    (True, True)
    """
    missing = [v for v in _VARS if v not in os.environ]
    limit_blas_threads()
    try:
        yield
    finally:
        for v in missing:
            os.environ.pop(v, None)
