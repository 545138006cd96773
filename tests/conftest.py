"""Test-suite set-up: one BLAS thread (see uav_fdi.threads), before any test module imports numpy; the
design cache (uav_fdi.design_cache) in a folder of this session, so that a run neither reads nor fills the
user's cache and starts cold like CI (worker processes inherit the variable and share the folder)."""

import os
import tempfile

from uav_fdi.threads import limit_blas_threads

limit_blas_threads()

if "UAV_FDI_CACHE_DIR" not in os.environ or os.environ.get("UAV_FDI_TEST_OWN_CACHE") != "1":
    _CACHE = tempfile.TemporaryDirectory(prefix="uav-fdi-test-cache-")
    os.environ["UAV_FDI_CACHE_DIR"] = _CACHE.name
    os.environ["UAV_FDI_TEST_OWN_CACHE"] = "1"
