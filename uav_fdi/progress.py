"""A progress bar (count done, rate, time left) on stderr, shared by the long commands.

``uav-fdi campaign`` (:mod:`uav_fdi.campaign.runner`) and ``uav-fdi calibrate``
(:mod:`uav_fdi.studies.calibrate`) show their flights with it.  It is tqdm's
bar with the campaign's settings: redrawn at most every 0.5 s on a terminal
and every 5 s into a file or pipe (a log stays short), the rate smoothed over
many flights, and ``initial`` counting what an earlier run already finished
(a resumed run's time left comes from the flights flown now only).

Example
-------
>>> import io
>>> out = io.StringIO()
>>> bar = progress_bar(3, initial=1, desc="demo", stream=out)
>>> bar.update(2); bar.close()
>>> "3/3" in out.getvalue()
True
"""

from __future__ import annotations

import sys

__all__ = ["progress_bar"]


def progress_bar(total: int, initial: int = 0, desc: str | None = None, stream=None, unit: str = "flight"):
    """A tqdm progress bar of ``total`` items, ``initial`` of them already done.

    Parameters
    ----------
    total : int
        The number of items (flights) of the whole run.
    initial : int
        How many were done before this run (a resumed run); they do not enter the rate.
    desc : str, optional
        The bar's label.
    stream : file, optional
        Where the bar is drawn (default ``sys.stderr``).
    unit : str
        The items' name.

    Returns
    -------
    tqdm.tqdm
        The bar: ``update(n)``, ``set_postfix_str(text)``, ``close()``.
    """
    from tqdm import tqdm

    stream = sys.stderr if stream is None else stream
    tty = hasattr(stream, "isatty") and stream.isatty()
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=stream, dynamic_ncols=tty,
                mininterval=0.5 if tty else 5.0, smoothing=0.05)
