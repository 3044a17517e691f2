"""Faults on a two-node Ray cluster (issue 15, point 3): a head and a second node on 127.0.0.1, started and
stopped by the test (``huminitive_env.ray_local.LocalCluster``); a slice of ``eval/evaluate.py``'s grid
runs on it, a worker process is killed (SIGKILL) in the middle of a job, Ray's task retry runs that job
again, and the study completes with every job's result identical to the serial run, each job once in the
output.

About 40-60 s on 2 cores (the two nodes take most of it). Skipped without Ray (``pip install
'huminitive-env[ray]'``; the ``test`` extra includes it). The benchmark ``bench/bench_parallel.py`` runs a
larger study on Ray. Run from ``tests/`` with ``MUJOCO_GL=egl``.
"""

from __future__ import annotations

import functools
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

from huminitive_env.jobs import Backend, job_key, run_jobs  # noqa: E402
from huminitive_env.ray_local import LocalCluster, _alive  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "eval"))


def probe(inner, marks: str, job: dict):
    """Run ``inner(job)``, first leaving a marker ``<key>.<pid>`` (content: the Ray node) per attempt."""
    import ray

    node = ray.get_runtime_context().get_node_id() if ray.is_initialized() else "local"
    Path(marks, f"{job['key']}.{os.getpid()}").write_text(node)
    time.sleep(0.3)  # every attempt is in flight for a while: the kill below lands inside the job
    return inner(job)


def _jobs() -> list[dict]:
    import evaluate

    conds = evaluate.conditions(True, [0.7, 1.3])[:3]  # nominal, friction x0.7, friction x1.3
    return [{"key": job_key(c["name"], "pid_baseline", obj), "label": "pid_baseline", "policy": None, "object": obj,
             "condition": c, "seed": 1000, "episodes": 1} for c in conds for obj in ("egg", "tomato")]


def _kill_first_attempt(marks: Path, allowed, killed: dict, stop: threading.Event) -> None:
    """Wait for the first job to start, SIGKILL its worker process (one of this cluster's processes only)."""
    while not stop.is_set():
        found = sorted(marks.iterdir(), key=lambda p: p.stat().st_mtime)
        if found:
            key, pid = found[0].name.rsplit(".", 1)
            assert int(pid) in allowed(), "the process to kill is not one of this test's cluster"
            os.kill(int(pid), signal.SIGKILL)
            killed.update(key=key, pid=int(pid))
            return
        time.sleep(0.02)


def test_killed_worker_is_retried_and_results_match_serial(tmp_path):
    import evaluate

    jobs = _jobs()
    serial = run_jobs(evaluate.run_job, jobs, progress=False)
    marks, out = tmp_path / "marks", tmp_path / "jobs"
    marks.mkdir()
    with LocalCluster(nodes=2, cpus_per_node=1) as cluster:
        killed: dict = {}
        stop = threading.Event()
        killer = threading.Thread(target=_kill_first_attempt, args=(marks, cluster.pids, killed, stop), daemon=True)
        killer.start()
        try:
            got = run_jobs(functools.partial(probe, evaluate.run_job, str(marks)), jobs, out_dir=out, progress=False,
                           backend=Backend("ray", address=cluster.address, max_retries=2))
        finally:
            stop.set()
            killer.join(timeout=5)
        left = cluster.pids()
    assert killed, "no worker was killed"
    assert got == serial  # bit for bit, the retried job included
    # each job once in the output, none lost
    assert sorted(p.stem for p in out.glob("*.json")) == sorted(j["key"] for j in jobs)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    attempts: dict = {}
    nodes = set()
    for m in marks.iterdir():
        key, pid = m.name.rsplit(".", 1)
        attempts.setdefault(key, []).append(int(pid))
        nodes.add(m.read_text())
    assert len(attempts[killed["key"]]) == 2 and killed["pid"] in attempts[killed["key"]]  # killed, then retried
    assert all(len(v) == 1 for k, v in attempts.items() if k != killed["key"])
    assert len(nodes) == 2  # both nodes ran jobs
    rec = json.loads((out / f"{killed['key']}.json").read_text())
    assert rec["meta"]["pid"] != killed["pid"] and rec["result"] == serial[[j["key"] for j in jobs].index(killed["key"])]
    assert all(not _alive(pid) for pid in left)  # the cluster is gone
