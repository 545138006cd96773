"""Run a campaign's flights in parallel, record each as it finishes, summarise.

Tasks: built-in flights go in chunks of ``chunk_size`` to
:func:`~uav_fdi.runtime.batch.fly_batch` (one chunk per task); JSBSim flights
go one per task to :func:`~uav_fdi.runtime.loop.fly`.  Each flight is seeded
by its own scenario ``seed``, so the results do not depend on the chunking,
the worker count or the scheduler.  Executors:

* ``workers = 1`` and no scheduler: in this process;
* ``workers > 1``: a local process pool (``forkserver`` start method, the
  package preloaded once);
* ``scheduler = "local"``: a Dask ``LocalCluster`` with ``workers``
  single-threaded worker processes; any other ``scheduler`` is the address
  of a running Dask scheduler (``tcp://host:8786``), whose workers need
  ``uav_fdi`` installed and must see the output folder (shared file system)
  unless time series are off.

Workers write each flight's log (``write_flight_log`` into ``<out>/flights/``
when time series are on) and return only summaries; this process appends
each finished flight's record to ``<out>/results.jsonl``
(:class:`~uav_fdi.campaign.results.ResultsFile`).  SIGINT or SIGTERM stops
the run: results already back are recorded, the workers are stopped and
:class:`CampaignInterrupted` tells how to resume.  A write that fails (disk
full, a file-size limit, permissions) stops it the same way with
:class:`CampaignWriteFailed`: everything finished stays in the results file,
and ``--resume`` completes the run in the same folder once the cause is gone.

Example
-------
>>> import tempfile
>>> from uav_fdi.campaign.spec import parse_campaign
>>> spec = parse_campaign({"base": {"duration_s": 9.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}},
...                        "sweep": {"seed": [1]}})
>>> run = run_campaign(spec, tempfile.mkdtemp(), timeseries=False, figures=False)
>>> run.summary["fault_free_flights"], run.flown
(1, 1)
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import functools
import json
import math
import multiprocessing
import multiprocessing.forkserver
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from uav_fdi.campaign.results import RESULTS_NAME, ResultsFile, read_results
from uav_fdi.campaign.summary import campaign_summary, write_summary
from uav_fdi.errors import UserInputError
from uav_fdi.runtime.closed_loop import RECORD_BYTES_PER_STEP
from uav_fdi.runtime.scenario import DEFAULT_RATE_HZ
from uav_fdi.threads import one_blas_thread_for_children

__all__ = ["run_campaign", "fly_task", "plan_tasks", "CampaignRun", "CampaignInterrupted", "CampaignFailed",
           "CampaignWriteFailed", "MAX_AUTO_TASK_BYTES", "MAX_PADDING", "OUTPUT_NAMES"]

#: What a campaign writes into its folder besides results.jsonl (a new campaign refuses a folder holding any).
OUTPUT_NAMES = ("summary.json", "summary.csv", "confusion.csv", "confusion.png", "delays.png", "flights")

#: Time series an automatic chunk may hold (every flight's record is kept until its chunk ends): 512 MiB,
#: 617 flights of 12.5 s at 100 Hz, 128 of 60 s.  It also bounds what an interruption loses: at most one chunk per
#: worker, under half a minute of work at the batched speeds of docs/campaigns.md.
MAX_AUTO_TASK_BYTES = 512 * 2**20
#: An automatic chunk's longest flight is at most this many times its shortest (a batch steps all to the longest).
MAX_PADDING = 1.25


class CampaignInterrupted(Exception):
    """SIGINT/SIGTERM stopped the campaign; what finished is saved.  ``signum``: the signal (exit code 128 + it).

    Parameters
    ----------
    done : int
        The flights saved in the results file.
    total : int
        The campaign's flights.
    path : pathlib.Path or str
        The results file (``results.jsonl``) they are saved in.
    signum : int, optional
        The signal that stopped the run (default ``signal.SIGINT``).
    """

    def __init__(self, done, total, path, signum=signal.SIGINT):
        self.done, self.total, self.path, self.signum = done, total, path, int(signum)
        super().__init__(f"interrupted: {done} of {total} flights are saved in {path}; run the same command with "
                         f"--resume to fly the other {total - done}")


class CampaignFailed(Exception):
    """A task failed outside a flight (a worker died, a log could not be written); what finished is saved."""


class CampaignWriteFailed(CampaignFailed):
    """A file of the campaign could not be written (disk full, file-size limit, permissions); what finished is
    saved, and ``--resume`` completes the run in place once the cause is gone."""


def _write_failed(exc, n_done, total, path, folder) -> CampaignWriteFailed:
    """The one-line error of a write that failed: what could not be written, what is saved, how to go on."""
    if isinstance(exc, UserInputError):  # a flight's log (uav_fdi.runtime.loop.write_flight_log): its first clause
        why = str(exc).split("; ")[0]
    else:
        what = getattr(exc, "filename", None) or folder
        why = f"cannot write into {what} ({exc.strerror or exc})" if exc.strerror else f"{exc}"
    return CampaignWriteFailed(f"{why}; {n_done} of {total} flights are saved in {path}: free space, raise the "
                               "file-size limit or fix the permissions, then run the same command with --resume to "
                               "complete it in this folder")


@dataclass
class CampaignRun:
    """What :func:`run_campaign` did: the summary, the files written and this run's figures.

    Attributes
    ----------
    summary : dict
        The campaign summary (:func:`~uav_fdi.campaign.summary.campaign_summary`)
        of every recorded flight, this run's and earlier ones'.
    out : pathlib.Path
        The campaign folder.
    paths : dict of str to pathlib.Path
        The files written, by role (``"results"``, the summary files and,
        with figures, ``"confusion_png"`` and ``"delays_png"``).
    flown : int
        The flights this run flew.
    resumed_from : int
        The flights already recorded when it started (0 without ``resume``).
    wall_s : float
        This run's wall time flying, s.
    workers : int
        The number of workers it ran on.
    chunk_size : int
        The largest chunk of built-in flights this run flew (0 without any).
    notes : list of str
        Notes on the results file and the run (e.g. lines skipped); default
        empty.
    """

    summary: dict
    out: Path
    paths: dict
    flown: int
    resumed_from: int
    wall_s: float
    workers: int
    chunk_size: int  # the largest chunk of built-in flights this run flew (0 without any)
    notes: list = field(default_factory=list)

    @property
    def flights_per_min(self) -> float | None:
        return 60.0 * self.flown / self.wall_s if self.flown and self.wall_s > 0 else None


@functools.lru_cache(maxsize=None)
def _arm_after_s(aircraft: str) -> float:
    from uav_fdi.diagnosis.config import load_fdi_defaults

    return load_fdi_defaults(aircraft).arm_after_s


def fly_task(items, backend: str, log_dir=None) -> list[dict]:
    """Fly one task (worker side): ``items`` are ``(key, scenario document, source file or None)``.

    Built-in flights go to :func:`~uav_fdi.runtime.batch.fly_batch` together;
    if that raises, each is flown alone so one bad flight does not take its
    chunk with it.  Returns per flight ``{"key", "arm_after_s", "summary"}``
    or ``{"key", "arm_after_s", "error"}``; logs are written into ``log_dir``
    (None: no time series).

    Parameters
    ----------
    items : sequence of tuple
        ``(key, document, source)`` per flight: its key in the results file,
        its scenario document, and the scenario file it came from (or None).
    backend : str
        ``"builtin"`` (the flights flown as one batch) or ``"jsbsim"`` (one
        by one).
    log_dir : str or os.PathLike or None, optional
        Where each flight's log is written; None (default): none.

    Returns
    -------
    list of dict
        One record per item, in order.
    """
    from uav_fdi.runtime.batch import fly_batch
    from uav_fdi.runtime.loop import fly, write_flight_log
    from uav_fdi.runtime.scenario import parse_scenario

    scs = []
    for _key, doc, src in items:
        sc = parse_scenario(doc, source=src or "campaign")
        sc.path = Path(src) if src else None
        scs.append(sc)

    def one(sc):
        try:
            return fly(sc, backend, write_log=False), None
        except Exception as exc:  # recorded with the flight, the campaign goes on
            return None, f"{type(exc).__name__}: {exc}"

    if backend == "builtin":
        try:
            outcomes = [(r, None) for r in fly_batch(scs, backend="builtin")]
        except Exception:
            outcomes = [one(sc) for sc in scs]
    else:
        outcomes = [one(sc) for sc in scs]
    out = []
    for (key, _doc, _src), sc, (res, err) in zip(items, scs, outcomes):
        rec = {"key": key, "arm_after_s": _arm_after_s(sc.aircraft)}
        if res is None:
            rec["error"] = err
        else:
            if log_dir is not None:
                write_flight_log(res, log_dir)
            res.summary.setdefault("log", None)
            rec["summary"] = res.summary
        out.append(rec)
    return out


def _batch_key(f) -> str:
    """What the flights of one vectorised group share (:func:`~uav_fdi.runtime.batch.batch_groups`), from the doc.

    Read from the document, so only approximately ``fly_batch``'s own key (which
    also compares the gain schedules): a flight placed next to another group
    costs speed, never a different result.
    """
    d = f.doc
    diagnosis = {k: v for k, v in (d.get("diagnosis") or {}).items() if k != "correction"}
    return json.dumps([d.get("aircraft"), d.get("rate_hz"), d.get("trim"), (d.get("sensors") or {}).get("rate_hz"),
                       diagnosis], sort_keys=True, default=str)


def _flight_steps(f) -> float:
    """Duration times rate (the docs are validated; the defaults are the scenario's)."""
    return float(f.doc.get("duration_s", 0.0)) * float(f.doc.get("rate_hz", DEFAULT_RATE_HZ))


def plan_tasks(flights, chunk_size: int | None = None, workers: int = 1) -> list[list]:
    """Tasks: built-in flights in chunks, each flown as one batch; other back-ends one per task.

    Built-in flights that batch together (same trim, rate and diagnosis
    settings) are placed side by side, shortest first, so that a chunk is one
    vectorised batch of flights of similar length (a batch steps every flight
    to its longest).  With ``chunk_size`` the chunks have that many flights.
    Without it (automatic), a new chunk starts

    * at a new batch group,
    * after ``ceil(n_builtin / workers)`` flights (one chunk per worker where memory allows),
    * where the chunk would hold more than :data:`MAX_AUTO_TASK_BYTES` of time
      series (its flights padded to its longest, each step
      :data:`~uav_fdi.runtime.closed_loop.RECORD_BYTES_PER_STEP` bytes a flight),
    * at a flight more than :data:`MAX_PADDING` times as long as the chunk's first.

    The tasks are in the order of their first flight in the spec.  A batch's cost per flight falls with its
    size (docs/campaigns.md: about 39 ms a 12.5 s flight at N = 100, 14 ms at N = 1000), hence the large chunks.

    Parameters
    ----------
    flights : sequence
        The campaign's flights (``CampaignSpec.flights``: each with a
        ``backend`` and a scenario ``doc``).
    chunk_size : int or None, optional
        Built-in flights per task; None (default) or 0: automatic, as above.
    workers : int, optional
        The number of workers the automatic chunks are sized for (default 1).

    Returns
    -------
    list of list
        The tasks, each a list of flights.

    Example
    -------
    >>> from uav_fdi.campaign.spec import parse_campaign
    >>> spec = parse_campaign({"base": {"duration_s": 12.5, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}},
    ...                        "sweep": {"seed": {"start": 1, "count": 1000}}})
    >>> [len(t) for t in plan_tasks(spec.flights, workers=2)], [len(t) for t in plan_tasks(spec.flights, 300)]
    ([500, 500], [300, 300, 300, 100])
    """
    builtin = sorted(((_batch_key(f), _flight_steps(f), f) for f in flights if f.backend == "builtin"),
                     key=lambda e: e[:2])
    if chunk_size:
        tasks = [[f for _, _, f in builtin[i:i + chunk_size]] for i in range(0, len(builtin), chunk_size)]
    else:
        per_worker = math.ceil(len(builtin) / max(1, workers))
        tasks, cur = [], []
        for key, steps, f in builtin:  # steps ascend within a group: this flight is the chunk's longest
            if cur and (key != cur_key or len(cur) >= per_worker or steps > MAX_PADDING * first_steps
                        or (len(cur) + 1) * steps * RECORD_BYTES_PER_STEP > MAX_AUTO_TASK_BYTES):
                tasks.append(cur)
                cur = []
            if not cur:
                cur_key, first_steps = key, steps
            cur.append(f)
        if cur:
            tasks.append(cur)
    tasks += [[f] for f in flights if f.backend != "builtin"]
    return sorted(tasks, key=lambda t: min(f.index for f in t))


# ----------------------------------------------------------------- executors


class _Inline:
    workers = 1

    def __init__(self):
        self.queue = collections.deque()

    def submit(self, tid, fn, *args):
        self.queue.append((tid, fn, args))

    @property
    def pending(self):
        return len(self.queue)

    def poll(self, timeout):
        if not self.queue:
            return []
        tid, fn, args = self.queue.popleft()
        return [(tid, fn(*args))]

    def close(self, kill):
        self.queue.clear()


def _worker_init():
    # a terminal's Ctrl-C reaches the whole process group: the main process stops the workers itself (a SIGTERM to
    # the group kills them, and the broken pool that leaves is taken as the interruption it is)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# imported once by the fork server, so each worker starts with them loaded
_PRELOAD = ["uav_fdi.campaign.runner", "uav_fdi.runtime.batch", "uav_fdi.runtime.loop", "uav_fdi.dynamics.builtin",
            "uav_fdi.control.autopilot", "uav_fdi.diagnosis.monitor", "uav_fdi.linear.linearize",
            "uav_fdi.runtime.sensors", "uav_fdi.dynamics.turbulence"]


class _Pool:
    def __init__(self, workers):
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(_PRELOAD)
        with one_blas_thread_for_children():  # the fork server loads numpy: its BLAS threads are set then
            multiprocessing.forkserver.ensure_running()
        self.workers = workers
        self.ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
        self.futs = {}

    def submit(self, tid, fn, *args):
        self.futs[self.ex.submit(fn, *args)] = tid

    @property
    def pending(self):
        return len(self.futs)

    def poll(self, timeout):
        done, _ = cf.wait(self.futs, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return [(self.futs.pop(f), f.result()) for f in done]

    def close(self, kill):
        if not kill:
            self.ex.shutdown(wait=True)
            return
        procs = list((getattr(self.ex, "_processes", None) or {}).values())
        self.ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # ProcessPoolExecutor cannot stop a running task; its workers can be stopped
            p.terminate()
        for p in procs:
            p.join(5)


class _Dask:
    def __init__(self, scheduler, workers):
        try:
            import logging

            from distributed import Client, LocalCluster, as_completed
        except ImportError:
            raise UserInputError("--scheduler: needs Dask; install it with `pip install \"uav-fdi[dask]\"` (or "
                                 "`pip install \"dask[distributed]\"`), or leave --scheduler out") from None
        self.cluster = None
        if scheduler == "local":
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserInputError(f"--scheduler: cannot reach a Dask scheduler at {scheduler!r} ({exc}); give its "
                                     "address (e.g. tcp://host:8786) or `local`") from None
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        self.ac = as_completed()
        self.futs = {}

    def submit(self, tid, fn, *args):
        f = self.client.submit(fn, *args, pure=False)
        self.futs[f] = tid
        self.ac.add(f)

    @property
    def pending(self):
        return len(self.futs)

    def poll(self, timeout):
        if not self.ac.has_ready():
            time.sleep(min(timeout, 0.1))
            return []
        return [(self.futs.pop(f), f.result()) for f in self.ac.next_batch(block=False)]

    def close(self, kill):
        if kill:
            self.client.cancel(list(self.futs))
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _executor(workers, scheduler):
    if scheduler:
        return _Dask(scheduler, workers)
    return _Pool(workers) if workers > 1 else _Inline()


# -------------------------------------------------------------------- runner


def run_campaign(spec, out, *, workers: int = 1, scheduler: str | None = None, resume: bool = False,
                 chunk_size: int | None = None, timeseries: bool | None = None, progress: bool = False,
                 figures: bool = True, stream=None) -> CampaignRun:
    """Fly a campaign's unfinished flights into ``out`` and write its summary.

    Parameters
    ----------
    spec : CampaignSpec
    out : path
        Campaign folder: ``results.jsonl``, ``flights/`` (logs), ``summary.json``,
        ``summary.csv``, ``confusion.csv`` and the figures.
    workers : int
        Local worker processes (or the LocalCluster's with ``scheduler="local"``).
    scheduler : str, optional
        ``"local"`` or a Dask scheduler address.
    resume : bool
        Continue the results already in ``out`` (the same spec only).
    chunk_size, timeseries : optional
        Override the spec's (``chunk_size`` default: automatic, :func:`plan_tasks`).
    progress : bool
        A progress bar (flights done, rate, ETA) on ``stream`` (default stderr).
    figures : bool
        Write the campaign figures (confusion matrix, delays) beside the summary.
    stream : file, optional
        Where the progress bar and the printed summary go (default stderr / stdout).

    Notes
    -----
    With ``workers > 1`` or a ``LocalCluster``, call this from a script under
    ``if __name__ == "__main__":``: worker processes (fork server, spawn)
    import the main module again.

    Raises
    ------
    UserInputError
        Bad ``out`` or options; nothing already in the results file changes.
    CampaignInterrupted, CampaignFailed
        The run stopped early (a signal; a task failed, or :class:`CampaignWriteFailed`: a file could not be
        written); every finished flight is saved and ``resume=True`` completes the run in place.
    """
    stream = sys.stderr if stream is None else stream
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UserInputError(f"--workers: must be a positive integer, got {workers!r}")
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1):
        raise UserInputError(f"--chunk-size: must be a positive integer, got {chunk_size!r}")
    out = Path(out).absolute()
    timeseries = spec.timeseries if timeseries is None else timeseries
    if resume and not (out / RESULTS_NAME).is_file():
        raise UserInputError(f"--resume: {out} holds no {RESULTS_NAME}, so there is nothing to resume; check the "
                             "--out folder, or leave --resume out to start the campaign")
    ours = (out / RESULTS_NAME).is_file() and (out / RESULTS_NAME).stat().st_size > 0
    if out.is_dir() and not ours:  # a new campaign: nothing of the user's in the folder is overwritten
        clash = [n for n in OUTPUT_NAMES if (out / n).exists()]
        if clash == ["flights"] and (out / RESULTS_NAME).is_file():  # what a run that stopped before its first
            clash = []                                                  # record (a write failure) leaves
        if clash:
            raise UserInputError(f"--out: {out / clash[0]} exists and is not from a campaign run in this folder "
                                 f"({', '.join(clash)}); nothing is overwritten: give a new or empty --out folder, "
                                 "or move those files away")
    results = ResultsFile(out / RESULTS_NAME)
    done = results.open(spec, resume)
    notes = list(results.notes)
    for n in notes:
        print(n, file=stream)
    by_key = {f.key: f for f in spec.flights}
    pending = [f for f in spec.flights if f.key not in done]
    log_dir = None
    if timeseries:
        log_dir = out / "flights"
        try:
            log_dir.mkdir(exist_ok=True)
        except OSError as exc:
            results.close()
            raise UserInputError(f"--out: cannot create {log_dir} ({exc.strerror}); give a writable folder") from None
    stop = threading.Event()
    got = []  # the signal that stopped the run
    ex = None
    old = {}
    n_done = len(done)
    t0 = time.perf_counter()
    bar = None
    try:
        ex = _executor(workers, scheduler) if pending else _Inline()
        tasks = plan_tasks(pending, chunk_size or spec.chunk_size, ex.workers)
        chunk = max((len(t) for t in tasks if t[0].backend == "builtin"), default=0)
        inline = isinstance(ex, _Inline)
        n_workers = ex.workers

        def on_signal(signum, frame):
            got.append(signum)
            stop.set()
            if inline:
                raise KeyboardInterrupt

        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                old[s] = signal.signal(s, on_signal)
        for i, t in enumerate(tasks):
            ex.submit(i, fly_task, [(f.key, f.doc, f.source) for f in t], t[0].backend,
                      None if log_dir is None else str(log_dir))
        from uav_fdi.progress import progress_bar

        bar = progress_bar(len(spec.flights), n_done, spec.name, stream) if progress and pending else None

        def record(batch):
            nonlocal n_done
            for _tid, recs in batch:
                for r in recs:
                    f = by_key[r["key"]]
                    results.append({"kind": "flight", "key": f.key, "index": f.index, "name": f.name,
                                    "backend": f.backend, "axes": f.axes, "fault_free": f.fault_free, **r})
                    n_done += 1
                if bar is not None:
                    bar.update(len(recs))

        try:
            while ex.pending and not stop.is_set():
                record(ex.poll(0.2))
        except KeyboardInterrupt:
            stop.set()
        except (OSError, UserInputError) as exc:  # results.jsonl or a flight's log could not be written
            if not stop.is_set():
                ex.close(kill=True)
                ex = None
                raise _write_failed(exc, n_done, len(spec.flights), results.path, out) from None
        except Exception as exc:
            if not stop.is_set():  # a worker killed by the signal that stops the run is no failure
                ex.close(kill=True)
                ex = None
                raise CampaignFailed(f"a task failed ({type(exc).__name__}: {exc}); {n_done} of "
                                     f"{len(spec.flights)} flights are saved in {results.path}; fix the cause and "
                                     "run the same command with --resume") from exc
        if stop.is_set():
            if not inline:
                try:
                    record(ex.poll(0))  # results already back are kept
                except Exception:
                    pass
            ex.close(kill=True)
            ex = None
            raise CampaignInterrupted(n_done, len(spec.flights), results.path, got[0] if got else signal.SIGINT)
        ex.close(kill=False)
        ex = None
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if bar is not None:
            bar.close()
        if ex is not None:
            ex.close(kill=True)
        results.close()
    wall = time.perf_counter() - t0
    header, records, read_notes = read_results(results.path)
    notes += [n for n in read_notes if n not in notes]
    summary = campaign_summary(records, name=spec.name, spec_id=spec.spec_id, n_flights=len(spec.flights))
    try:
        paths = write_summary(summary, out)
        paths["results"] = results.path
        if figures:
            from uav_fdi.campaign.plots import plot_confusion, plot_delays

            paths["confusion_png"] = plot_confusion(summary, out / "confusion.png")
            paths["delays_png"] = plot_delays(records, out / "delays.png")
    except OSError as exc:  # every flight is recorded: --resume only writes the summary again
        raise _write_failed(exc, len(records), len(spec.flights), results.path, out) from None
    return CampaignRun(summary=summary, out=out, paths=paths, flown=len(records) - len(done),
                       resumed_from=len(done), wall_s=wall, workers=n_workers,
                       chunk_size=chunk, notes=notes)
