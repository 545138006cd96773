"""One BLAS thread unless the user chose otherwise: call :func:`limit_blas_threads` before numpy loads.

The matrices of this package are small (9x9 models, per-flight vectors, batches
of 6-wide rows): BLAS threads cost more than they give.  Measured on 2 cores: a
14 s built-in flight took 2.4 s of CPU with one thread and 5.8-7.8 s with
OpenBLAS's default.  The ``uav-fdi`` command and the test suite call it; a
library user who imports numpy first keeps their own setting.
"""

from __future__ import annotations

import os

__all__ = ["limit_blas_threads"]

_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def limit_blas_threads() -> None:
    """Set the BLAS thread variables to 1 where the environment does not set them."""
    for var in _VARS:
        os.environ.setdefault(var, "1")
