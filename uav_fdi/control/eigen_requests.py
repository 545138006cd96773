"""Checking and normalising an eigenstructure request: eigenvalues, desired eigenvectors and their masks."""

from __future__ import annotations

import numpy as np

from uav_fdi.errors import DesignError
from uav_fdi.control.eigen_tolerances import SAME_EIG_RTOL

__all__ = []


def _parse_eigenvalues(eigenvalues, n):
    lams = np.atleast_1d(np.asarray(eigenvalues, dtype=complex))
    if lams.ndim != 1 or lams.size != n:
        raise DesignError(
            f"eigenvalues must be a 1-D list of n = {n} values (one per state), "
            f"got shape {np.shape(eigenvalues)}; list every closed-loop eigenvalue, "
            "both members of each complex pair."
        )
    if not np.all(np.isfinite(lams)):
        raise DesignError("eigenvalues must be finite; remove nan/inf entries.")
    lams = lams.copy()
    is_cplx = np.abs(lams.imag) > SAME_EIG_RTOL * np.maximum(1.0, np.abs(lams))
    lams[~is_cplx] = lams[~is_cplx].real
    # partner[i] = index of the conjugate of a complex eigenvalue i.
    partner = -np.ones(n, dtype=int)
    for i in np.flatnonzero(is_cplx & (lams.imag > 0)):
        cands = [
            j for j in np.flatnonzero(is_cplx & (lams.imag < 0))
            if partner[j] < 0
            and abs(lams[j] - np.conj(lams[i])) <= SAME_EIG_RTOL * max(1.0, abs(lams[i]))
        ]
        if cands:
            j = cands[0]
            partner[i], partner[j] = j, i
            lams[j] = np.conj(lams[i])
    missing = np.flatnonzero(is_cplx & (partner < 0))
    if missing.size:
        i = missing[0]
        raise DesignError(
            f"complex eigenvalue #{i} ({lams[i]:.6g}) has no complex-conjugate "
            f"partner in the list; add {np.conj(lams[i]):.6g} so that K is real."
        )
    return lams, partner


def _per_eigenvalue(items, n, name, hint):
    """One entry per eigenvalue: the columns of an n x n array, or a list of n entries."""
    if isinstance(items, np.ndarray) and items.ndim == 2:
        if items.shape != (n, n):
            raise DesignError(
                f"{name} as a 2-D array must be n x n = {n} x {n} "
                f"(one column per eigenvalue), got shape {items.shape}."
            )
        return [items[:, i] for i in range(n)]
    out = list(items)
    if len(out) != n:
        raise DesignError(
            f"{name} must have one entry per eigenvalue (n = {n}), got {len(out)}; {hint}."
        )
    return out


def _parse_vectors(vectors, masks, n):
    """Return (desired complex (n,n) with nan, mask (n,n) bool, given (n,))."""
    D = np.full((n, n), np.nan, dtype=complex)
    M = np.zeros((n, n), dtype=bool)
    given = np.zeros(n, dtype=bool)
    if vectors is None:
        if masks is not None:
            raise DesignError(
                "masks were given without desired_eigenvectors; pass the desired "
                "vectors too, or drop the masks."
            )
        return D, M, given
    vec_list = _per_eigenvalue(vectors, n, "desired_eigenvectors",
                               "use None for eigenvalues whose vector is free")
    mask_list = [None] * n if masks is None else _per_eigenvalue(
        masks, n, "masks", "use None to match every finite entry")
    for i, (v, mk) in enumerate(zip(vec_list, mask_list)):
        if v is None:
            continue
        v = np.asarray(v, dtype=complex)
        if v.shape != (n,):
            raise DesignError(
                f"desired eigenvector #{i} must have n = {n} entries, got shape "
                f"{v.shape}; give one entry per state (nan for don't-care)."
            )
        if np.all(np.isnan(v)) and mk is None:
            continue
        if mk is None:
            mk = np.isfinite(v)
        else:
            mk = np.asarray(mk)
            if mk.shape != (n,):
                raise DesignError(
                    f"mask #{i} must have n = {n} entries, got shape {mk.shape}; "
                    "give one True/False per state."
                )
            mk = mk.astype(bool)
        if not np.all(np.isfinite(v[mk])):
            raise DesignError(
                f"desired eigenvector #{i} has nan/inf on masked entries "
                f"{np.flatnonzero(mk & ~np.isfinite(v)).tolist()}; give values "
                "there or set the mask False."
            )
        if not mk.any():
            continue  # nothing to match: the vector is free
        if np.all(v[mk] == 0):
            raise DesignError(
                f"desired eigenvector #{i} is zero on all masked entries; an "
                "eigenvector needs a nonzero entry: set one, or pass None."
            )
        D[:, i] = v
        M[:, i] = mk
        given[i] = True
    return D, M, given


# -------------------------------------------------------------- main API
