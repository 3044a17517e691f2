"""A candidate the held-out blocks cannot test is cross-validated over the folds of the block split.

The data come from the benchmark's independent simulator (``eval/generalization/independent_sim.py``, no code shared
with ``identify.Plant`` or ``make-data``): a 1-DOF pendulum whose drive clips the command at 3.85 N m, tracked with
a Fourier excitation of period 3.15 s. Its peaks, where the clipping happens, drift through 1 s blocks 0 and 1 modulo 3
over the 20 s log and never reach block 2 modulo 3, the one :meth:`Bundle.split` holds out.
"""

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

from huminitive_env.identify import Measurement, Model, diagnose
from huminitive_env.identify.residual import Bundle

diagnose_mod = importlib.import_module("huminitive_env.identify.diagnose")  # the module (the package exports the function)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "eval" / "generalization"))
import independent_sim as S  # noqa: E402


@pytest.fixture(scope="module")
def clipped_pendulum(tmp_path_factory):
    out = S.generate("pendulum1", "saturation", 0, tmp_path_factory.mktemp("sat"), record=True)
    ans = out["answer"]
    meas = Measurement.load(out["csv"])
    model = Model(str(ROOT / ans["mjcf"]), joints=ans["joints"])
    return out, meas, model


def test_the_folds_hold_out_every_valid_sample_once(clipped_pendulum):
    _, meas, model = clipped_pendulum
    b = Bundle(model, meas)
    tests = [b.fold(k)[1] for k in range(3)]
    assert np.array_equal(sum(t.astype(int) for t in tests), b.valid.astype(int))
    for k in range(3):
        train, test = b.fold(k)
        assert not np.any(train & test) and np.array_equal(train | test, b.valid)
    assert all(np.array_equal(x, y) for x, y in zip(b.split(), b.fold(2)))
    with pytest.raises(ValueError, match="fold 3 of 3"):
        b.fold(3)


def test_a_torque_limit_met_only_in_training_blocks_is_cross_validated_and_found(clipped_pendulum, monkeypatch):
    out, meas, model = clipped_pendulum
    sim = out["sim"]
    clipped = np.abs(sim["u"][:, 0] - sim["applied"][:, 0]) > 1e-9
    b = Bundle(model, meas)
    _, test = b.split()
    assert clipped.sum() > 100 and not np.any(clipped & test)  # the premise: the held-out blocks never clip
    limit = out["answer"]["hidden"][0]["params"]["limit_nm"]["pivot"]

    d = diagnose(meas, model)
    assert d.best is not None and d.best.effect == "saturation" and d.best.accepted
    cv = d.best.cross_validated
    assert cv is not None and cv["folds"] == 3 and cv["heldout_activity_ratio"] < diagnose_mod.SILENT_FRACTION
    fitted = float(np.atleast_1d(d.best.params["limit_nm"]["pivot"] if isinstance(d.best.params["limit_nm"], dict)
                                 else d.best.params["limit_nm"])[0])
    assert fitted == pytest.approx(limit, rel=0.02)
    assert d.best.sim_check is not None and d.best.sim_check["improved"]
    assert d.as_dict()["candidates"][0]["cross_validated"] == cv

    # without the rule the held-out blocks decide alone: they hold no clipped sample, so nothing is found
    monkeypatch.setattr(diagnose_mod, "SILENT_FRACTION", 0.0)
    d0 = diagnose(meas, model)
    assert d0.best is None or d0.best.effect != "saturation"
    assert all(c.cross_validated is None for c in d0.candidates)


def test_the_torque_limit_is_judged_on_the_commands_the_drive_received(clipped_pendulum, monkeypatch):
    """A limit counts as an effect when it clips at least 1 % of the commands (validation.SATURATION_ACTIVE_FRACTION).
    The drive clips each held command; the residual's hold mean ``(u[k-1] + u[k]) / 2`` averages a noisy command's
    peaks away (white noise: its 99 % level falls by 1 / sqrt(2)), so the check must see ``Bundle.u_held``."""
    _, meas, model = clipped_pendulum
    b = Bundle(model, meas)
    assert np.array_equal(b.u_held, meas.tau) and not np.array_equal(b.u_raw, meas.tau)
    noise = np.random.default_rng(0).normal(size=100_000)
    held_mean = 0.5 * (noise[1:] + noise[:-1])
    assert np.quantile(np.abs(held_mean), 0.99) == pytest.approx(np.quantile(np.abs(noise), 0.99) / np.sqrt(2), rel=0.03)
    seen = []
    real = diagnose_mod.null_in_interval

    def spy(e, intervals, ctx, u=None, joints=None):
        if e.name == "saturation":
            seen.append(u)
        return real(e, intervals, ctx, u, joints)

    monkeypatch.setattr(diagnose_mod, "null_in_interval", spy)
    diagnose(meas, model, candidates=["saturation"])
    assert seen and all(np.array_equal(u, meas.tau) for u in seen)
