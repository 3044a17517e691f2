"""Packaging and evaluation defects that RL users hit (issue 13, point 5): the ``zoo`` extra
declares ``requests`` (rl_zoo3.enjoy imports it; rl_zoo3 2.9.2 does not declare it), and
``eval/evaluate.py --json`` runs with only the ``train`` extra, without matplotlib (the figures are
optional; ``--plots`` requires them).

Run from ``tests/`` with ``MUJOCO_GL=egl``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _child_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env.setdefault("MUJOCO_GL", "egl")
    return env


def test_zoo_extra_declares_requests():
    tomllib = pytest.importorskip("tomllib")
    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    names = {req.split(">")[0].split("=")[0].split("<")[0].strip().lower() for req in extras["zoo"]}
    assert {"rl_zoo3", "requests"} <= names


def _no_matplotlib(tmp_path: Path) -> str:
    """A folder whose ``matplotlib`` package fails to import as if it were not installed."""
    pkg = tmp_path / "blocked" / "matplotlib"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text('raise ModuleNotFoundError("No module named \'matplotlib\'", name="matplotlib")\n')
    return str(pkg.parent)


def test_evaluate_json_runs_without_matplotlib(tmp_path):
    pytest.importorskip("stable_baselines3")
    blocked = _no_matplotlib(tmp_path)
    env = _child_env()
    env["PYTHONPATH"] = os.pathsep.join([blocked, env["PYTHONPATH"]])
    out = tmp_path / "eval"
    proc = subprocess.run([sys.executable, str(REPO / "eval" / "evaluate.py"), "--json", "--episodes", "1",
                           "--objects", "egg", "--workers", "1", "--out", str(out)],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads(proc.stdout)
    assert {"pid_baseline", "ppo_residual"} <= set(data) and data["pid_baseline"]["egg"]["success_rate"] == 1.0
    assert "matplotlib is not installed" in proc.stderr
    assert (out / "results.json").is_file() and not list(out.glob("*.png"))


def test_evaluate_plots_flag_needs_matplotlib(tmp_path):
    blocked = _no_matplotlib(tmp_path)
    env = _child_env()
    env["PYTHONPATH"] = os.pathsep.join([blocked, env["PYTHONPATH"]])
    proc = subprocess.run([sys.executable, str(REPO / "eval" / "evaluate.py"), "--plots", "--no-baseline",
                           "--out", str(tmp_path / "eval")], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode != 0 and "--plots needs matplotlib" in proc.stderr
    assert not (tmp_path / "eval").exists()
