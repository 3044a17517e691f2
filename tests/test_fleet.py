"""``huminitive diagnose-fleet``: one ``huminitive-id diagnose`` job per robot's log, a table of which effect
each log is missing, a bad log reported in its row (exit 2) while the others run; the JSON contract; a
rerun with the same --out skips unchanged logs; Ray gives the same diagnoses (skipped without Ray).

Run from ``tests/``.
"""

from __future__ import annotations

import json

import pytest

from huminitive_env.cli import main as cli
from huminitive_env.identify.cli import main as id_cli

HIDDEN = ("coulomb", "lag", "none")


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    d = tmp_path_factory.mktemp("fleet")
    for h in HIDDEN:
        assert id_cli(["make-data", "--hidden", h, "--seed", "3", "--duration", "8", "--out", str(d / f"{h}.csv")]) == 0
    (d / "broken.csv").write_text("t,q\n")  # no sidecar
    return d


def _logs(d):
    return [str(d / f"{h}.csv") for h in HIDDEN] + [str(d / "broken.csv")]


def test_table_names_what_each_log_misses(fleet, capsys):
    out = fleet / "out"
    capsys.readouterr()
    assert cli(["diagnose-fleet", *_logs(fleet), "--out", str(out), "--json"]) == 2  # one log is broken
    data = json.loads(capsys.readouterr().out)
    rows = {r["log"].rsplit("/", 1)[1]: r for r in data["logs"]}
    assert rows["coulomb.csv"]["missing_effect"] == "coulomb" and rows["lag.csv"]["missing_effect"] == "lag"
    assert rows["none.csv"]["missing_effect"] is None and rows["none.csv"]["verdict"] == "none"
    assert rows["broken.csv"]["verdict"] == "error" and "sidecar" in rows["broken.csv"]["message"]
    assert data["command"] == "diagnose-fleet" and set(data["diagnoses"]) == {r["log"] for r in data["logs"]}
    table = (out / "fleet.md").read_text()
    assert "| coulomb | yaw,shoulder,elbow,wrist |" in table and "Across the fleet: " in table
    assert json.loads((out / "fleet.json").read_text()) == data
    assert len(list((out / "jobs").glob("*.json"))) == 4
    # rerun: every log is found in jobs/, nothing is diagnosed again
    assert cli(["diagnose-fleet", *_logs(fleet), "--out", str(out), "--json"]) == 2
    cap = capsys.readouterr()
    assert "4 of 4 jobs already finished" in cap.err and json.loads(cap.out) == data


def test_ray_gives_the_same_diagnoses(fleet, capsys):
    pytest.importorskip("ray")
    logs = _logs(fleet)[:2]
    capsys.readouterr()
    assert cli(["diagnose-fleet", *logs, "--json"]) == 0
    serial = json.loads(capsys.readouterr().out)
    assert cli(["diagnose-fleet", *logs, "--json", "--ray", "--workers", "2"]) == 0
    ray = json.loads(capsys.readouterr().out)

    def strip(x):  # wall-clock seconds are the only thing that may differ
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k != "seconds"}
        return [strip(v) for v in x] if isinstance(x, list) else x

    assert strip(ray) == strip(serial)


def test_huminitive_id_has_the_same_fleet_command(fleet, capsys):
    """``huminitive-id diagnose-fleet`` is the same command as ``huminitive diagnose-fleet``: the same JSON."""
    logs = _logs(fleet)[:1]
    capsys.readouterr()
    assert cli(["diagnose-fleet", *logs, "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert id_cli(["diagnose-fleet", *logs, "--json"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert a["logs"] == b["logs"] and a["logs"][0]["missing_effect"] == "coulomb"


def test_bad_options_are_refused_before_any_job(fleet, capsys):
    assert cli(["diagnose-fleet", _logs(fleet)[0], "--diagnose-args=--no-such-option"]) == 2
    assert "--diagnose-args" in capsys.readouterr().err
    assert cli(["diagnose-fleet", str(fleet / "missing.csv")]) == 2
