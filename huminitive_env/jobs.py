"""Run many independent, seeded jobs: serially, in local processes, on a local Ray or on a Ray cluster.

A *job* is a JSON-able dict that carries everything its result depends on, its seed included; a
*job function* ``fn(job) -> JSON-able`` computes it. :func:`run_jobs` runs a list of them on a
:class:`Backend`:

* ``serial`` -- one after the other in this process (the default; needs nothing);
* ``processes`` -- ``workers`` local processes (``concurrent.futures``; what ``--workers N`` did
  before Ray);
* ``ray`` -- Ray tasks, on a local Ray started in this process (``--ray``, ``workers`` CPUs) or on an
  existing cluster (``--ray-address ADDR``, e.g. ``auto`` or ``10.0.0.1:6379``). A task whose worker
  process or node dies is run again, up to ``max_retries`` times (Ray's task retries); an exception
  raised by the job itself is not retried: it stops the run.

Every result travels as JSON text from the worker (``json.dumps``, which writes floats exactly), so
the serial, process and Ray paths return the same numbers bit for bit when the job function is
deterministic in its job. Every job runs with one BLAS thread (``threadpoolctl``) on every backend: a
multi-threaded BLAS sums in another order and changes results in the last bit. With ``out_dir`` each result is written as it arrives, atomically, to
``out_dir/<key>.json`` (``{"key", "job", "result", "meta"}``; ``meta`` holds the wall time, host and
process, which are not part of the result); a rerun with the same folder skips every job whose file
holds the same job dict and reruns the others, so a killed run loses only the jobs in flight. The
folder caches by job parameters, not by code version: after changing the code use a new folder. A job
that depends on the contents of a file (a model, a log) carries the file's :func:`file_digest`, so
that a changed file at the same path is a new job.

With a ``cost`` estimate per job, the processes and Ray backends submit the jobs longest first
(longest-processing-time-first scheduling): a long job started last would run alone at the end while
the other workers idle. The results come back in the order of ``jobs`` whatever the submission order.

Ray is optional (``pip install 'huminitive-env[ray]'``). On a cluster every node needs this package
installed, and the folders on this machine's ``sys.path`` that are not installed packages (an
``eval/`` script's folder, a checkout) at the same path: Ray workers get them as ``PYTHONPATH``.
Results are collected and written by this (the driver's) process, so ``out_dir`` need not be shared.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import re
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from huminitive_env.atomic import write_text_atomic

__all__ = ["Backend", "run_jobs", "job_key", "file_digest", "submission_order", "add_backend_arguments",
           "backend_from_args", "init_ray", "ray_available", "RAY_INSTALL_HINT"]

RAY_INSTALL_HINT = "pip install 'huminitive-env[ray]'"
KINDS = ("serial", "processes", "ray")
_KEY_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._=+@-]*$")


@dataclass(frozen=True)
class Backend:
    """Where jobs run: ``kind`` in ``serial | processes | ray``.

    ``workers``: processes, or the CPUs of a local Ray (ignored on a cluster, which has its own);
    ``address``: a Ray cluster's address (None: a local Ray started in this process);
    ``max_retries``: how often Ray reruns a task whose worker process or node died."""

    kind: str = "serial"
    workers: int = 1
    address: str | None = None
    max_retries: int = 3

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"backend kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if not (isinstance(self.workers, int) and self.workers >= 1):
            raise ValueError(f"workers must be an integer >= 1, got {self.workers!r}")
        if not (isinstance(self.max_retries, int) and self.max_retries >= 0):
            raise ValueError(f"max_retries must be an integer >= 0, got {self.max_retries!r}")
        if self.address is not None and self.kind != "ray":
            raise ValueError("a Ray address needs kind='ray'")

    def describe(self) -> str:
        if self.kind == "ray":
            where = f"the Ray cluster at {self.address}" if self.address else f"a local Ray with {self.workers} CPUs"
            return f"{where} (task retries: {self.max_retries})"
        return "serial" if self.kind == "serial" else f"{self.workers} local processes"


def ray_available() -> bool:
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def job_key(*parts: Any) -> str:
    """A file-name-safe key from parts (``"nominal", "pid_baseline", "egg"`` -> ``nominal__pid_baseline__egg``)."""
    clean = [re.sub(r"[^A-Za-z0-9._=+@-]+", "-", str(p)).strip("-") or "_" for p in parts]
    return "__".join(clean)


def file_digest(*paths: str | Path | None, names: bool = False) -> str:
    """sha256 (hex) of the contents of ``paths`` in the given order, for a job that depends on files: a
    changed file at the same path is then a new job for the ``out_dir`` cache.

    ``None`` entries are skipped (an optional file that is not there); a folder stands for every file
    under it, in sorted path order. ``names``: also hash each file's name (not its folder) before its
    bytes, so that renaming a file inside a folder changes the digest. A missing path raises
    ``FileNotFoundError``."""
    import hashlib

    h = hashlib.sha256()
    for path in paths:
        if path is None:
            continue
        path = Path(path)
        if path.is_dir():
            files = sorted(p for p in path.rglob("*") if p.is_file())
        elif path.is_file():
            files = [path]
        else:
            raise FileNotFoundError(f"cannot digest {path}: no such file or folder")
        for f in files:
            if names:
                h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def submission_order(jobs: Sequence[dict], cost: str | Callable[[dict], float] | None = None) -> list[int]:
    """Indices of ``jobs`` in the order the parallel backends submit them: by decreasing ``cost`` (the job's
    field holding an estimate, or a function of the job; any unit, e.g. seconds: only the order matters),
    jobs of equal cost in their given order; without ``cost``, the given order. ``ValueError`` for a cost
    that is not a finite number."""
    if cost is None:
        return list(range(len(jobs)))
    costf = (lambda j: j[cost]) if isinstance(cost, str) else cost
    costs = []
    for j in jobs:
        c = costf(j)
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c):
            raise ValueError(f"job cost must be a finite number, got {c!r} for job {j.get('key', j)!r}")
        costs.append(float(c))
    return sorted(range(len(jobs)), key=lambda i: -costs[i])  # sorted is stable: ties keep the given order


# ----------------------------------------------------------------------------- command-line options
def add_backend_arguments(parser: argparse.ArgumentParser, *, workers: bool = True, jobs_dir_help: str | None = None
                          ) -> None:
    """``--ray``, ``--ray-address``, ``--ray-retries``, ``--jobs-dir`` (and ``--workers`` unless the command has
    its own). See :func:`backend_from_args`."""
    g = parser.add_argument_group("running the jobs (serially, in processes or on Ray)")
    if workers:
        g.add_argument("--workers", type=int, default=1,
                       help="local worker processes, or the CPUs of the local Ray with --ray (default 1: serial)")
    g.add_argument("--ray", action="store_true",
                   help=f"run the jobs as Ray tasks on a local Ray started here, with --workers CPUs ({RAY_INSTALL_HINT})")
    g.add_argument("--ray-address", metavar="ADDR", default=None,
                   help="run the jobs on this existing Ray cluster ('auto', or HOST:PORT of its head; implies --ray)")
    g.add_argument("--ray-retries", type=int, default=3, metavar="N",
                   help="Ray reruns a job whose worker process or node died up to N times (default 3)")
    g.add_argument("--jobs-dir", type=Path, default=None, metavar="DIR",
                   help=jobs_dir_help or "write each job's result here as it finishes (atomically); a rerun with the "
                                         "same folder skips the finished jobs (default: none kept)")


def backend_from_args(args: argparse.Namespace) -> Backend:
    """The :class:`Backend` of parsed :func:`add_backend_arguments` options; ``SystemExit`` with the install
    command when Ray is asked for and not installed, or with the bad value."""
    workers = getattr(args, "workers", 1)
    if not isinstance(workers, int) or workers < 1:
        raise SystemExit(f"--workers must be >= 1, got {workers}")
    if args.ray_retries < 0:
        raise SystemExit(f"--ray-retries must be >= 0, got {args.ray_retries}")
    if args.ray or args.ray_address:
        if not ray_available():
            raise SystemExit(f"--ray needs Ray, which is not installed: {RAY_INSTALL_HINT}")
        return Backend("ray", workers=workers, address=args.ray_address, max_retries=args.ray_retries)
    return Backend("processes" if workers > 1 else "serial", workers=workers)


# ----------------------------------------------------------------------------- execution (worker side)
def _execute(fn: Callable[[dict], Any], job: dict) -> tuple[str, dict]:
    """Run one job; its result as JSON text and the run's metadata (never part of the result)."""
    # The BLAS thread count changes sums in the last bit: one thread on every backend. The limit reaches only the
    # libraries loaded when it is set (each job looks again, about 3 ms), so numpy's and scipy's BLAS are loaded
    # first: a job that imports scipy inside would otherwise run the first time with a BLAS of all cores.
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    t0 = time.perf_counter()
    with threadpool_limits(limits=1):
        text = json.dumps(fn(job))
    return text, {"seconds": time.perf_counter() - t0, "host": socket.gethostname(), "pid": os.getpid()}


def _normal(job: dict) -> dict:
    return json.loads(json.dumps(job))


class _Progress:
    """Finished jobs / all jobs on stderr: a tqdm bar when tqdm is installed, else a line every 10 %."""

    def __init__(self, total: int, done: int, desc: str, enabled: bool):
        self.total, self.done, self.bar, self.enabled = total, done, None, enabled and total > 0
        self._next_line = 0
        if not self.enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            self.desc = desc
            self._line()
            return
        self.bar = tqdm(total=total, initial=done, desc=desc, unit="job", file=sys.stderr, dynamic_ncols=True,
                        mininterval=0.5)

    def _line(self):
        if self.done >= self._next_line or self.done == self.total:
            print(f"{self.desc}: {self.done}/{self.total} jobs finished", file=sys.stderr, flush=True)
            self._next_line = self.done + max(1, self.total // 10)

    def step(self):
        self.done += 1
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(1)
        else:
            self._line()

    def close(self):
        if self.bar is not None:
            self.bar.close()


# ----------------------------------------------------------------------------- the runner
def run_jobs(fn: Callable[[dict], Any], jobs: Sequence[dict], *, key: str | Callable[[dict], str] = "key",
             backend: Backend | None = None, out_dir: str | Path | None = None, progress: bool = True,
             desc: str = "jobs", on_result: Callable[[dict, Any], None] | None = None,
             log: Callable[[str], None] | None = None, cost: str | Callable[[dict], float] | None = None) -> list:
    """Run ``fn(job)`` for every job on ``backend``; the results in the order of ``jobs``.

    ``key``: the job's field holding its key, or a function of the job; keys must be unique and
    file-name safe (:func:`job_key` makes one). ``out_dir``: per-job result files (see the module
    docstring); finished jobs found there are not run again. ``cost``: an estimate of each job's run
    time (the job's field, or a function of the job; any unit): the processes and Ray backends submit the
    jobs to run longest first (:func:`submission_order`), which shortens the tail where one long job runs
    alone; serially the jobs run in the given order. A cost function is not part of the job, so it
    changes neither the results nor the ``out_dir`` cache. ``on_result(job, result)`` is called in
    this process as each result arrives (found ones first), e.g. to print a line per job. An exception
    raised by a job stops the run (jobs already finished stay in ``out_dir``) and is raised here with
    the job's key in a note."""
    backend = backend or Backend()
    log = log or (lambda text: print(text, file=sys.stderr, flush=True))
    keyf = (lambda j: j[key]) if isinstance(key, str) else key
    norm = [_normal(j) for j in jobs]
    keys = [str(keyf(j)) for j in norm]
    for k in keys:
        if not _KEY_RE.match(k):
            raise ValueError(f"job key {k!r} is not file-name safe (letters, digits and ._=+@- only; use job_key())")
    if len(set(keys)) != len(keys):
        dup = sorted({k for k in keys if keys.count(k) > 1})
        raise ValueError(f"job keys are not unique: {', '.join(dup[:5])}")
    order = submission_order(norm, cost)  # checked on every backend, used by the parallel ones
    results: list = [None] * len(norm)
    have = [False] * len(norm)
    folder = Path(out_dir) if out_dir is not None else None
    if folder is not None:
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"jobs folder {folder} is a file")
        stale = 0
        for i, (k, job) in enumerate(zip(keys, norm)):
            path = folder / f"{k}.json"
            if not path.is_file():
                continue
            try:
                rec = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError) as exc:
                raise ValueError(f"{path}: not a job result file ({exc}); delete it to recompute the job") from None
            if rec.get("job") != job:
                stale += 1
                continue
            results[i], have[i] = rec["result"], True
        found = sum(have)
        if found or stale:
            log(f"{folder}: {found} of {len(norm)} jobs already finished, reused"
                + (f"; {stale} made with other parameters, run again" if stale else "") + " (delete the folder to "
                "recompute)")
        if on_result is not None:
            for i in range(len(norm)):
                if have[i]:
                    on_result(norm[i], results[i])
    todo = [i for i in (order if backend.kind != "serial" else range(len(norm))) if not have[i]]
    bar = _Progress(len(norm), len(norm) - len(todo), desc, progress)

    def record(i: int, text: str, meta: dict) -> None:
        results[i] = json.loads(text)
        if folder is not None:
            # the result text is embedded as written by the worker: the file's floats are the worker's, bit for bit
            write_text_atomic(folder / f"{keys[i]}.json",
                              '{"key": %s, "job": %s, "meta": %s, "result": %s}\n'
                              % (json.dumps(keys[i]), json.dumps(norm[i]), json.dumps(meta), text))
        bar.step()
        if on_result is not None:
            on_result(norm[i], results[i])

    try:
        if todo:
            runner = {"serial": _run_serial, "processes": _run_processes, "ray": _run_ray}[backend.kind]
            runner(fn, norm, keys, todo, backend, record)
    finally:
        bar.close()
    return results


def _noted(exc: BaseException, key: str) -> BaseException:
    if hasattr(exc, "add_note"):
        exc.add_note(f"(in job {key})")
    return exc


def _run_serial(fn, jobs, keys, todo, backend, record):
    for i in todo:
        try:
            text, meta = _execute(fn, jobs[i])
        except Exception as exc:
            raise _noted(exc, keys[i])
        record(i, text, meta)


def _run_processes(fn, jobs, keys, todo, backend, record):
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # fork is cheap, but not after torch has started its threads
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() and "torch" not in sys.modules else "spawn")
    with ProcessPoolExecutor(max_workers=min(backend.workers, len(todo)), mp_context=ctx) as pool:
        futs = {pool.submit(_execute, fn, jobs[i]): i for i in todo}
        pending = set(futs)
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in sorted(done, key=futs.get):
                    i = futs[f]
                    try:
                        text, meta = f.result()
                    except Exception as exc:
                        raise _noted(exc, keys[i])
                    record(i, text, meta)
        finally:
            for f in pending:
                f.cancel()


def _worker_pythonpath() -> str:
    """This process's import folders that are not installed packages or the standard library (a script's
    folder, a checkout), for Ray's worker processes, which do not inherit ``sys.path``."""
    prefixes = {str(Path(p).resolve()) for p in (sys.prefix, sys.base_prefix, sys.exec_prefix)}
    out: list[str] = []
    for p in sys.path + (os.environ.get("PYTHONPATH") or "").split(os.pathsep):
        if not p:
            p = os.getcwd()
        try:
            rp = str(Path(p).resolve())
        except OSError:
            continue
        if not Path(rp).is_dir() or any(rp == pre or rp.startswith(pre + os.sep) for pre in prefixes):
            continue
        if rp not in out:
            out.append(rp)
    return os.pathsep.join(out)


def init_ray(backend: Backend, *, setup_hook: str | None = None, logging_level: int = logging.WARNING) -> bool:
    """Connect this process to ``backend``'s Ray (start a local one) unless it is connected already; True when
    this call connected (then ``ray.shutdown()`` is the caller's). The one place this package starts Ray: the
    job runner, ``train/tune.py`` and ``train/train_rllib.py`` all come here.

    Workers get this process's import folders (:func:`_worker_pythonpath`) and ``MUJOCO_GL`` through the
    runtime environment. A local Ray's workers run at this process's niceness, like a serial run (Ray's
    default adds 15; ``RAY_worker_niceness`` in the environment overrides). ``setup_hook``: a
    ``"module.function"`` every Ray worker process calls before its first task (Ray's
    ``worker_process_setup_hook``; RLlib's env runners use it to register the Gymnasium ids); it needs a
    Ray this call starts, so with a Ray already connected it raises ``RuntimeError``. ``logging_level``:
    of the driver's ``ray`` logger (default WARNING; Ray's own default is INFO). No dashboard; worker
    output is not forwarded to this terminal (``log_to_driver=False``), so ``--json`` stays clean."""
    import ray

    if ray.is_initialized():
        if setup_hook is not None:
            raise RuntimeError(f"Ray is already connected in this process: its workers cannot get the setup hook "
                               f"{setup_hook!r} (call init_ray before anything else starts Ray)")
        return False
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if not backend.address:  # Ray starts its workers at nice 15: on a busy machine they would get a fraction of
        os.environ.setdefault("RAY_worker_niceness", "0")  # the CPU a serial run (nice 0) gets
    pythonpath = _worker_pythonpath()
    env_vars = {"PYTHONPATH": pythonpath} if pythonpath else {}
    if os.environ.get("MUJOCO_GL"):
        env_vars["MUJOCO_GL"] = os.environ["MUJOCO_GL"]
    runtime_env: dict = {"env_vars": env_vars} if env_vars else {}
    if setup_hook is not None:
        runtime_env["worker_process_setup_hook"] = setup_hook
    kw: dict = dict(include_dashboard=False, log_to_driver=False, logging_level=logging_level,
                    runtime_env=runtime_env or None)
    if backend.address:
        ray.init(address=backend.address, **kw)
    else:
        ray.init(address="local", num_cpus=backend.workers, **kw)
    return True


def _run_ray(fn, jobs, keys, todo, backend, record):
    import ray

    own = init_ray(backend)
    try:
        task = ray.remote(num_cpus=1, max_retries=backend.max_retries, retry_exceptions=False)(_execute)
        fn_ref = ray.put(fn)
        refs = {task.remote(fn_ref, jobs[i]): i for i in todo}
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for r in done:
                    i = refs[r]
                    try:
                        text, meta = ray.get(r)
                    except Exception as exc:
                        raise _noted(exc, keys[i])
                    record(i, text, meta)
        finally:
            for r in pending:
                ray.cancel(r, force=True)
    finally:
        if own:
            ray.shutdown()

