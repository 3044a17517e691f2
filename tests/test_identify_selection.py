"""Selection rules of ``diagnose`` that the generalization benchmark showed to matter: a shared lag time constant,
neighbours told apart by decisive evidence only, a simulation check that sees an effect acting on a few windows."""

import json

import numpy as np
import pytest

from huminitive_env.identify import Model
from huminitive_env.identify.diagnose import DECISIVE_BIC, SIM_MIN_GAIN, Candidate, _order_equivalents
from huminitive_env.identify.effects import get_effect
from huminitive_env.identify.validation import SimError, window_ratio


def test_shared_parameter_is_one_position_and_round_trips_through_the_model_file(tmp_path):
    model = Model(joints=None)
    lag = get_effect("lag").on_model(model.ctx)
    assert len(lag.theta()) == len(model.ctx.joints) > 1
    sh = lag.sharing()
    assert sh.shared == {"time_constant_s"} and lag.shared == frozenset()
    assert len(sh.theta()) == 1 and sh.theta_names() == ["time_constant_s"]
    lo, hi = sh.bounds()
    assert lo.shape == hi.shape == (1,)
    vals = sh.unpack(np.array([0.012]))
    assert np.allclose(vals["time_constant_s"], 0.012) and vals["time_constant_s"].shape == (len(model.ctx.joints),)
    fitted = sh.with_values(vals)
    assert fitted.shared == sh.shared and np.allclose(fitted.values["time_constant_s"], 0.012)
    d = fitted.to_dict()
    assert d["shared"] == ["time_constant_s"] and set(d["params"]["time_constant_s"]) == set(model.ctx.joints)
    m2 = model.with_effects([fitted])
    path = m2.save(tmp_path / "m.json")
    back = Model.load(path).get("lag")
    assert back.shared == {"time_constant_s"} and len(back.theta()) == 1
    with pytest.raises(ValueError, match="only per-joint parameters"):
        get_effect("delay").on_model(model.ctx).sharing(["delay_s"])
    bad = json.loads(path.read_text())
    bad["effects"][0]["shared"] = "time_constant_s"
    with pytest.raises(ValueError, match="shared must be a list"):
        Model.from_dict(bad)


def _sim(per_window):
    pw = np.asarray(per_window, float)
    return SimError(rmse=np.sqrt(np.median(pw, axis=0)), windows=len(pw), joints=("a",), per_window=pw)


def test_window_ratio_sees_an_effect_on_few_windows_and_ignores_runaways_in_both():
    base = _sim([[1.0]] * 15 + [[100.0], [50.0]])
    new = _sim([[1.0]] * 15 + [[0.5], [2.0]])  # a torque limit fixes the two peak windows only
    assert np.median(new.per_window) == np.median(base.per_window)  # the median window does not move
    ratio = window_ratio(base, new)
    assert ratio == pytest.approx(np.exp(np.log(0.5 / 100 * 2 / 50) / 17)) and ratio < SIM_MIN_GAIN
    same = _sim([[1.0]] * 15 + [[100.0], [50.0]])
    assert window_ratio(base, same) == pytest.approx(1.0)
    worse = _sim([[1.5]] * 17)
    assert window_ratio(_sim([[1.0]] * 17), worse) == pytest.approx(1.5)
    assert window_ratio(base, _sim([[np.inf]] * 17)) == np.inf


def _cand(effect, dbic, residual, n_params=1):
    return Candidate(effect=effect, action="add", joints=["a"], params={}, intervals={},
                     heldout_error_reduction=0.5, per_joint_reduction={"a": 0.5}, delta_bic=dbic,
                     train_error_reduction=0.5, n_params=n_params, accepted=True, evidence={}, residual=residual)


def test_neighbours_with_the_same_torque_are_equivalent_unless_the_evidence_is_decisive():
    rng = np.random.default_rng(0)
    base = rng.normal(size=(300, 1))
    r1 = 0.3 * rng.normal(size=(300, 1))
    r2 = r1 + 0.01 * rng.normal(size=(300, 1))  # the same held-out torque within far less than 30 % of the rest
    test = np.ones(300, bool)
    w = np.ones(1)
    close = _order_equivalents([_cand("delay", -100.0, r1), _cand("lag", -100.0 + DECISIVE_BIC / 2, r2)], base, test, w)
    assert close[0].equivalent == ["lag"] and close[0].effect == "delay"  # better evidence first among equals
    far = _order_equivalents([_cand("lag", -120.0, r1), _cand("delay", -120.0 + 2 * DECISIVE_BIC, r2)], base, test, w)
    assert far[0].effect == "lag" and far[0].equivalent == []
    # a general effect and the simpler one it contains stay equivalent however the BIC differ: the simpler is named
    nested = _order_equivalents([_cand("load_friction", -150.0, r1), _cand("coulomb", -120.0, r2)], base, test, w)
    assert nested[0].effect == "coulomb" and nested[0].equivalent == ["load_friction"]
