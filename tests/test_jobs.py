"""huminitive_env.jobs: the same per-job results serially, in processes and on a local Ray (bit for bit);
results stream to the jobs folder atomically and a rerun skips the finished ones; a killed run loses
only the job in flight; bad input fails clearly; ``--ray`` without Ray says how to install it.

The Ray tests are skipped when Ray is not installed (``pip install 'huminitive-env[ray]'``; the
``test`` extra includes it). Run from ``tests/`` with ``MUJOCO_GL=egl``.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from huminitive_env.jobs import Backend, file_digest, job_key, run_jobs, submission_order

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "eval"))
WALL_CLOCK = ("meta",)  # the only part of a job file that differs between backends


def _eval_jobs() -> list[dict]:
    """A small slice of eval/evaluate.py's grid: the PID baseline, both objects, nominal and friction x1.3."""
    import evaluate

    conds = evaluate.conditions(True, [1.3])[:2]
    return [{"key": job_key(c["name"], "pid_baseline", obj), "label": "pid_baseline", "policy": None, "object": obj,
             "condition": c, "seed": 1000, "episodes": 1} for c in conds for obj in ("egg", "tomato")]


def _job_files(folder: Path) -> dict:
    out = {}
    for p in sorted(folder.glob("*.json")):
        rec = json.loads(p.read_text())
        out[p.stem] = {k: v for k, v in rec.items() if k not in WALL_CLOCK}
    return out


@pytest.fixture(scope="module")
def serial_eval(tmp_path_factory):
    import evaluate

    folder = tmp_path_factory.mktemp("serial") / "jobs"
    res = run_jobs(evaluate.run_job, _eval_jobs(), out_dir=folder, progress=False)
    return res, folder


def test_processes_match_serial_bit_for_bit(serial_eval, tmp_path):
    import evaluate

    res, folder = serial_eval
    got = run_jobs(evaluate.run_job, _eval_jobs(), backend=Backend("processes", workers=2), out_dir=tmp_path,
                   progress=False)
    assert got == res and _job_files(tmp_path) == _job_files(folder)
    assert all(r["results"][0]["success"] for r in res)  # real episodes, not empty results


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray (2 CPUs) for this module's Ray tests (run_jobs uses a Ray it finds connected)."""
    ray = pytest.importorskip("ray")
    from huminitive_env.jobs import init_ray

    backend = Backend("ray", workers=2)
    init_ray(backend)
    yield backend
    ray.shutdown()


def test_local_ray_matches_serial_bit_for_bit(serial_eval, local_ray, tmp_path):
    import evaluate

    res, folder = serial_eval
    got = run_jobs(evaluate.run_job, _eval_jobs(), backend=local_ray, out_dir=tmp_path, progress=False)
    assert got == res
    files = _job_files(tmp_path)
    assert files == _job_files(folder) and len(files) == 4
    # the floats are the same bits, not just equal after rounding
    a = np.array([r["results"][0]["peak_contact_force_n"] for r in got])
    b = np.array([r["results"][0]["peak_contact_force_n"] for r in res])
    assert a.tobytes() == b.tobytes()


def test_grasp_sweep_on_ray_matches_serial(local_ray):
    """The bond-graph sweep's linear algebra: a BLAS with 2 threads (this process) and 1 (a Ray worker) differ in
    the last bit unless every job runs with one thread."""
    from huminitive_env.bondgraph.sweep import run_sweep

    grid = ((200.0,), (5.0, 10.0), (5.0,))
    assert run_sweep(*grid, backend=local_ray) == run_sweep(*grid)


def started(job: dict) -> dict:
    """A job that notes when it started [s, time.time()] and then takes ``job["sleep_s"]``."""
    t = time.time()
    time.sleep(job["sleep_s"])
    return {"key": job["key"], "started": t}


def test_ray_submits_longest_first_and_returns_in_given_order(local_ray):
    jobs = [{"key": f"j{i}", "sleep_s": 0.4, "cost": i} for i in range(4)]  # j3 is the longest
    seen = []
    got = run_jobs(started, jobs, backend=local_ray, cost="cost", progress=False,
                   on_result=lambda job, res: seen.append(job["key"]))
    assert [r["key"] for r in got] == ["j0", "j1", "j2", "j3"]  # the caller's order
    by_start = [r["key"] for r in sorted(got, key=lambda r: r["started"])]
    assert set(by_start[:2]) == {"j3", "j2"} and set(by_start[2:]) == {"j1", "j0"}, by_start  # 2 CPUs
    assert set(seen[:2]) == {"j3", "j2"}  # results arrive as they finish


# ----------------------------------------------------------------------------- streaming and resume
def counted(job: dict) -> dict:
    """A deterministic job that leaves one marker file per call (to count how often it ran)."""
    Path(job["marks"], f"{job['key']}.{os.getpid()}.{len(os.listdir(job['marks']))}").touch()
    if job.get("kill_me"):
        os.kill(os.getpid(), signal.SIGKILL)
    if job.get("fail"):
        raise ValueError("bad parameter in this job")
    rng = np.random.default_rng(job["seed"])
    return {"x": rng.normal(size=3).tolist(), "seed": job["seed"]}


def _count_jobs(marks: Path, n: int = 5, **extra) -> list[dict]:
    return [{"key": f"case-{i}", "seed": 10 + i, "marks": str(marks), **extra} for i in range(n)]


def test_rerun_skips_finished_jobs_and_reruns_changed_ones(tmp_path, capsys):
    marks, folder = tmp_path / "marks", tmp_path / "jobs"
    marks.mkdir()
    jobs = _count_jobs(marks)
    first = run_jobs(counted, jobs, out_dir=folder)
    assert len(list(marks.iterdir())) == 5 and sorted(p.stem for p in folder.glob("*.json")) == [j["key"] for j in jobs]
    assert "5/5" in capsys.readouterr().err  # the progress bar counts finished jobs
    seen = []
    again = run_jobs(counted, jobs, out_dir=folder, on_result=lambda job, res: seen.append(job["key"]))
    assert again == first and len(list(marks.iterdir())) == 5 and len(seen) == 5  # nothing ran again
    assert "5 of 5 jobs already finished" in capsys.readouterr().err
    jobs[2]["seed"] = 99  # a changed job is a new job
    third = run_jobs(counted, jobs, out_dir=folder)
    assert len(list(marks.iterdir())) == 6 and third[2]["seed"] == 99 and third[:2] == first[:2]
    assert "1 made with other parameters" in capsys.readouterr().err
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]  # no temporary files left


def _run_order(marks: Path) -> list[str]:
    """The jobs' keys in the order they ran (``counted`` numbers its marker files)."""
    return [name.split(".")[0] for name in sorted(os.listdir(marks), key=lambda n: int(n.rsplit(".", 1)[1]))]


def test_parallel_backends_start_longest_first_serial_in_given_order(tmp_path):
    """A cost estimate reorders the submission (longest first, ties in the given order) of the processes
    backend, not the serial one; both return the results in the given order, equal to the serial ones."""
    marks = tmp_path / "marks"
    marks.mkdir()
    jobs = _count_jobs(marks)
    cost = {"case-0": 1.0, "case-1": 5.0, "case-2": 1.0, "case-3": 7.0, "case-4": 5.0}
    serial = run_jobs(counted, jobs, cost=lambda j: cost[j["key"]], progress=False)
    assert _run_order(marks) == [j["key"] for j in jobs]
    shutil.rmtree(marks)
    marks.mkdir()
    # one worker process runs the jobs exactly in their submission order
    got = run_jobs(counted, jobs, backend=Backend("processes", workers=1), cost=lambda j: cost[j["key"]],
                   out_dir=tmp_path / "jobs", progress=False)
    assert _run_order(marks) == ["case-3", "case-1", "case-4", "case-0", "case-2"]
    assert got == serial and [r["seed"] for r in got] == [10, 11, 12, 13, 14]
    assert submission_order(jobs, lambda j: cost[j["key"]]) == [3, 1, 4, 0, 2] and submission_order(jobs) == [
        0, 1, 2, 3, 4]
    assert submission_order([{"c": 2}, {"c": 3}], "c") == [1, 0]  # the job's own field


def test_a_bad_cost_is_refused_before_any_job(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    for bad in (math.nan, "long", None, True):
        with pytest.raises(ValueError, match="job cost must be a finite number"):
            run_jobs(counted, _count_jobs(marks), cost=lambda j, bad=bad: bad, progress=False)
    assert not list(marks.iterdir())


_KILLED_RUN = """
import sys
sys.path.insert(0, {tests!r})
from test_jobs import counted, _count_jobs
from pathlib import Path
jobs = _count_jobs(Path({marks!r}))
jobs[3]["kill_me"] = {kill}
run = __import__("huminitive_env.jobs", fromlist=["run_jobs"]).run_jobs
print(len(run(counted, jobs, out_dir={folder!r}, progress=False)))
"""


def test_killed_run_loses_only_the_job_in_flight(tmp_path):
    marks, folder = tmp_path / "marks", tmp_path / "jobs"
    marks.mkdir()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    code = _KILLED_RUN.format(tests=str(Path(__file__).parent), marks=str(marks), folder=str(folder), kill=True)
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    assert sorted(p.name for p in folder.iterdir()) == ["case-0.json", "case-1.json", "case-2.json"]  # whole files only
    proc = subprocess.run([sys.executable, "-c", code.replace("= True", "= False")], env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "5", proc.stderr[-2000:]
    ran = sorted(p.name.split(".")[0] for p in marks.iterdir())
    # 0..2 ran once, 3 twice (killed, then finished), 4 once
    assert ran == ["case-0", "case-1", "case-2", "case-3", "case-3", "case-4"]


def test_a_failing_job_stops_the_run_and_keeps_the_finished(tmp_path):
    marks, folder = tmp_path / "marks", tmp_path / "jobs"
    marks.mkdir()
    jobs = _count_jobs(marks)
    jobs[2]["fail"] = True
    with pytest.raises(ValueError, match="bad parameter") as err:
        run_jobs(counted, jobs, out_dir=folder, progress=False)
    if sys.version_info >= (3, 11):  # exception notes
        assert "(in job case-2)" in err.value.__notes__
    assert sorted(p.stem for p in folder.glob("*.json")) == ["case-0", "case-1"]


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(ValueError, match="not unique"):
        run_jobs(counted, [{"key": "a"}, {"key": "a"}])
    with pytest.raises(ValueError, match="file-name safe"):
        run_jobs(counted, [{"key": "../escape"}])
    with pytest.raises(ValueError, match="kind"):
        Backend("threads")
    with pytest.raises(ValueError, match="workers"):
        Backend("processes", workers=0)
    with pytest.raises(ValueError, match="Ray address"):
        Backend("serial", address="auto")
    (tmp_path / "jobs").write_text("x")
    with pytest.raises(ValueError, match="is a file"):
        run_jobs(counted, [{"key": "a"}], out_dir=tmp_path / "jobs")
    folder = tmp_path / "j2"
    folder.mkdir()
    (folder / "a.json").write_text("{truncated")
    with pytest.raises(ValueError, match="not a job result file"):
        run_jobs(counted, [{"key": "a"}], out_dir=folder)
    assert job_key("nominal", "my policy/v2", "egg") == "nominal__my-policy-v2__egg"


_HOOKED_RAY = """
import os, sys
sys.path.insert(0, {hooks!r})  # the workers find the hook's module through the runner's PYTHONPATH
from huminitive_env.jobs import Backend, init_ray, run_jobs

def probe(job):
    return {{"hook": os.environ.get("HOOK_RAN"), "nice": os.nice(0)}}

assert init_ray(Backend("ray", workers=1), setup_hook="hook_mod.mark")
try:
    init_ray(Backend("ray", workers=1), setup_hook="hook_mod.mark")
except RuntimeError as exc:
    print("refused:", exc)
print(run_jobs(probe, [{{"key": "a"}}], backend=Backend("ray", workers=1), progress=False)[0], os.nice(0))
"""


def test_init_ray_gives_workers_the_setup_hook_path_and_niceness(tmp_path):
    """The one Ray start-up of the runner, tune.py and train_rllib.py: RLlib's setup hook runs in every worker
    (found through the PYTHONPATH the runner passes), and the workers run at the driver's niceness."""
    pytest.importorskip("ray")
    hooks = tmp_path / "hooks"
    hooks.mkdir()
    (hooks / "hook_mod.py").write_text("import os\n\ndef mark():\n    os.environ['HOOK_RAN'] = 'yes'\n")
    env = {k: v for k, v in os.environ.items() if k != "RAY_worker_niceness"}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))
    proc = subprocess.run([sys.executable, "-c", _HOOKED_RAY.format(hooks=str(hooks))], env=env,
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    assert lines[0].startswith("refused: Ray is already connected")
    result, driver_nice = lines[-1].rsplit(" ", 1)
    assert json.loads(result.replace("'", '"')) == {"hook": "yes", "nice": int(driver_nice)}


def test_ray_flag_without_ray_says_how_to_install(tmp_path):
    blocked = tmp_path / "blocked" / "ray"
    blocked.mkdir(parents=True)
    (blocked / "__init__.py").write_text('raise ModuleNotFoundError("No module named \'ray\'", name="ray")\n')
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=os.pathsep.join(
        filter(None, [str(blocked.parent), str(REPO), os.environ.get("PYTHONPATH")])))
    proc = subprocess.run([sys.executable, str(REPO / "eval" / "evaluate.py"), "--ray", "--no-baseline",
                           "--episodes", "1", "--out", str(tmp_path / "o")], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode != 0 and "pip install 'huminitive-env[ray]'" in proc.stderr
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------- the studies on the runner
def test_wear_study_jobs_resume_and_processes_agree(tmp_path, capsys):
    import wear_study

    base = ["--policy", "none", "--episodes", "1", "--hours", "0", "8"]
    serial = wear_study.main(base + ["--out", str(tmp_path / "a.md"), "--jobs-dir", str(tmp_path / "jobs")])
    assert sorted(p.name for p in (tmp_path / "jobs").iterdir()) == ["pid_baseline__0h.json", "pid_baseline__8h.json"]
    again = wear_study.main(base + ["--out", str(tmp_path / "b.md"), "--jobs-dir", str(tmp_path / "jobs")])
    assert "2 of 2 jobs already finished" in capsys.readouterr().err and again == serial
    procs = wear_study.main(base + ["--out", str(tmp_path / "c.md"), "--workers", "2"])
    assert procs == serial and serial["pid_baseline"][1]["factor"] == pytest.approx(5.0)  # 1 + 0.5/h x 8 h


def test_file_digest(tmp_path):
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    a.write_bytes(b"model v1")
    b.write_bytes(b"stats")
    d1 = file_digest(a, None, b)
    assert d1 == file_digest(a, b) and len(d1) == 64 and d1 != file_digest(b, a)  # None skipped; order counts
    a.write_bytes(b"model v2")
    assert file_digest(a, b) != d1
    folder = tmp_path / "f"
    folder.mkdir()
    (folder / "x.csv").write_bytes(b"1,2")
    d2 = file_digest(folder, names=True)
    (folder / "x.csv").rename(folder / "y.csv")
    assert file_digest(folder, names=True) != d2 and file_digest(folder) == file_digest(folder / "y.csv")
    with pytest.raises(FileNotFoundError, match="cannot digest"):
        file_digest(tmp_path / "missing.zip")
    import evaluate  # its jobs hash every file the policy loads, the statistics and config.yml found beside it too

    shipped = REPO / "policies" / "ppo_residual"
    assert evaluate.resolve_policy(str(shipped))["sha256"] == file_digest(
        *(shipped / n for n in ("model.zip", "vecnormalize.pkl", "config.yml")))


def test_wear_study_runs_a_policy_retrained_at_the_same_path_again(tmp_path, capsys):
    """The learned policy's jobs carry the sha256 of its files: a rerun with the same files reuses them, a
    different model (here the from-scratch policy copied over the residual one) at the same path runs again."""
    import wear_study

    pol = tmp_path / "policy"
    shutil.copytree(REPO / "policies" / "ppo_residual", pol)
    base = ["--policy", str(pol / "model.zip"), "--episodes", "1", "--hours", "0", "--jobs-dir",
            str(tmp_path / "jobs")]
    first = wear_study.main(base + ["--out", str(tmp_path / "a.md")])
    again = wear_study.main(base + ["--out", str(tmp_path / "b.md")])
    assert "2 of 2 jobs already finished" in capsys.readouterr().err and again == first
    for name in ("model.zip", "vecnormalize.pkl", "config.yml"):  # retrained: new files, same paths
        shutil.copy(REPO / "policies" / "ppo_scratch" / name, pol / name)
    third = wear_study.main(base + ["--out", str(tmp_path / "c.md")])
    assert "1 of 2 jobs already finished, reused; 1 made with other parameters" in capsys.readouterr().err
    assert third["pid_baseline"] == first["pid_baseline"]
    assert third["policy"] != first["policy"]  # the new model's episodes, not the cached ones
    job = json.loads((tmp_path / "jobs" / "policy__0h.json").read_text())["job"]
    assert job["sha256"] == file_digest(pol / "model.zip", pol / "vecnormalize.pkl", pol / "config.yml")


def test_identify_study_rows_through_the_runner(tmp_path, capsys):
    import identify_study

    args = ["--effects", "coulomb", "--seeds", "1", "--noise", "1", "--duration", "4", "--jobs-dir",
            str(tmp_path / "jobs")]
    assert identify_study.main(args + ["--json", str(tmp_path / "a.json")]) == 0
    assert identify_study.main(args + ["--json", str(tmp_path / "b.json")]) == 0
    assert "2 of 2 jobs already finished" in capsys.readouterr().err
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "b.json"))
    assert a == b and [r["effect"] for r in a["rows"]] == ["coulomb", "none"] and a["rows"][0]["top1"] is True
