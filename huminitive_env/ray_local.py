"""A throw-away multi-node Ray cluster on this machine's loopback, for tests and benchmarks.

``LocalCluster(nodes=2, cpus_per_node=1)`` runs ``ray start --head`` on 127.0.0.1 and ``ray start
--address`` for each further node, each with ``--block`` in a process group of its own and all under
one fresh temporary folder, and stops exactly those processes again (SIGTERM to each node's group,
then SIGKILL to what is left of it); it never runs ``ray stop``, which ends every Ray on the machine.

    with LocalCluster(nodes=2) as cluster:
        run_jobs(fn, jobs, backend=Backend("ray", address=cluster.address))
        cluster.pids()             # every process of the cluster (all stopped on exit)
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["LocalCluster"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_command() -> list[str]:
    exe = Path(sys.executable).with_name("ray")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("ray")
    if found is None:
        raise RuntimeError("the 'ray' command is not installed: pip install 'huminitive-env[ray]'")
    return [found]


class LocalCluster:
    """``nodes`` Ray nodes (the first the head) with ``cpus_per_node`` CPUs each, on 127.0.0.1."""

    def __init__(self, nodes: int = 2, cpus_per_node: int = 1, start_timeout_s: float = 120.0,
                 env: dict | None = None):
        if nodes < 1 or cpus_per_node < 1:
            raise ValueError(f"nodes and cpus_per_node must be >= 1, got {nodes}, {cpus_per_node}")
        self.nodes, self.cpus_per_node, self.timeout = nodes, cpus_per_node, start_timeout_s
        self.env = env
        self.procs: list[subprocess.Popen] = []
        self.temp_dir: Path | None = None
        self.address: str | None = None

    # ------------------------------------------------------------------ start / stop
    def __enter__(self) -> "LocalCluster":
        try:
            self.start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def _spawn(self, args: list[str], log_name: str) -> subprocess.Popen:
        env = dict(os.environ if self.env is None else self.env)
        env.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        env.setdefault("RAY_worker_niceness", "0")  # as huminitive_env.jobs.init_ray: workers at the driver's nice 0
        log = open(self.temp_dir / log_name, "w")
        try:
            p = subprocess.Popen(_ray_command() + ["start", *args, "--block", "--disable-usage-stats",
                                                   f"--num-cpus={self.cpus_per_node}", f"--temp-dir={self.temp_dir}"],
                                 stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                                 start_new_session=True)
        finally:
            log.close()
        self.procs.append(p)
        return p

    def start(self) -> None:
        self.temp_dir = Path(tempfile.mkdtemp(prefix="hray_"))
        port = _free_port()
        self.address = f"127.0.0.1:{port}"
        self._spawn(["--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--include-dashboard=false"],
                    "head.log")
        self._wait(lambda: self._alive_nodes() >= 1, "the head node")
        for k in range(1, self.nodes):
            self._spawn([f"--address={self.address}", "--node-ip-address=127.0.0.1"], f"node{k}.log")
        self._wait(lambda: self._alive_nodes() >= self.nodes, f"{self.nodes} nodes")

    def _alive_nodes(self) -> int:
        for p in self.procs:
            if p.poll() is not None:
                raise RuntimeError(f"a Ray node exited with code {p.returncode}; logs in {self.temp_dir}:\n"
                                   + self.logs()[-3000:])
        probe = subprocess.run(_ray_command() + ["status", f"--address={self.address}"], capture_output=True,
                               text=True, timeout=60)
        if probe.returncode != 0:
            return 0
        return probe.stdout.count("node_")

    def _wait(self, ok, what: str) -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < self.timeout:
            if ok():
                return
            time.sleep(1.0)
        raise TimeoutError(f"{what} did not come up within {self.timeout:g} s; logs in {self.temp_dir}:\n"
                           + self.logs()[-3000:])

    def logs(self) -> str:
        if self.temp_dir is None:
            return ""
        return "\n".join(f"--- {p.name}\n{p.read_text(errors='replace')}" for p in sorted(self.temp_dir.glob("*.log")))

    def pids(self) -> list[int]:
        """Every live process of this cluster: the ``ray start`` processes and all their descendants, and any
        process whose command line names this cluster's temporary folder (a Ray daemon that left the tree)."""
        import ray  # noqa: F401  (Ray puts the psutil it bundles on sys.path)
        import psutil

        mine: set[int] = set()
        for p in self.procs:
            try:
                root = psutil.Process(p.pid)
                mine.add(root.pid)
                mine.update(c.pid for c in root.children(recursive=True))
            except psutil.Error:
                continue
        if self.temp_dir is not None:
            for proc in psutil.process_iter(["pid", "cmdline"]):
                try:
                    if str(self.temp_dir) in " ".join(proc.info["cmdline"] or []):
                        mine.add(proc.pid)
                except psutil.Error:
                    continue
        mine.discard(os.getpid())
        return sorted(mine)

    def stop(self) -> None:
        """SIGTERM to this cluster's processes (:meth:`pids`), SIGKILL to those left after 3 s (a throw-away cluster: its nodes need no graceful shutdown)."""
        pids = self.pids() if self.procs else []
        for sig, grace in ((signal.SIGTERM, 3.0), (signal.SIGKILL, 5.0)):
            for pid in pids:
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass
            t0 = time.monotonic()
            while time.monotonic() - t0 < grace:
                for p in self.procs:
                    p.poll()  # reap the ray start processes
                pids = [pid for pid in pids if _alive(pid)]
                if not pids:
                    break
                time.sleep(0.2)
        self.procs = []
        if self.temp_dir is not None:
            shutil.rmtree(self.temp_dir, ignore_errors=True)
            self.temp_dir = None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie (exited, not yet reaped by its parent) counts as gone
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
