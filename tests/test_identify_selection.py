"""Selection rules of ``diagnose`` that the generalization benchmark showed to matter: a shared lag time constant,
neighbours told apart by decisive evidence only, a simulation check that sees an effect acting on a few windows."""

import json

import numpy as np
import pytest

from huminitive_env.identify import Model
from huminitive_env.identify.diagnose import (DECISIVE_BIC, SIM_MIN_GAIN, Candidate, _arbitrate_neighbours,
                                              _order_equivalents)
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


def test_a_general_friction_that_leaves_far_less_on_the_joints_it_acts_on_is_not_folded_into_the_simpler():
    """Load-dependent friction on a 2-joint arm whose yaw joint neither explains: the mean over joints of the remaining
    error hides that Coulomb leaves 20 times more on the loaded joint; joint by joint it does not."""
    from huminitive_env.identify.diagnose import PARSIMONY_TOL, _rank, _remaining_ratio

    rng = np.random.default_rng(1)
    base = rng.normal(size=(400, 2))
    left_lf = np.c_[0.85 * base[:, 0], 0.01 * base[:, 1]]
    left_co = np.c_[0.85 * base[:, 0], 0.045 * base[:, 1]]  # same on yaw; on the loaded joint 20x the squared error

    def cand(effect, dbic, left):
        per = {j: 1 - float(np.mean(left[:, i] ** 2) / np.mean(base[:, i] ** 2)) for i, j in enumerate("yb")}
        return Candidate(effect=effect, action="add", joints=["y", "b"], params={}, intervals={},
                         heldout_error_reduction=float(np.mean(list(per.values()))), per_joint_reduction=per,
                         delta_bic=dbic, train_error_reduction=0.5, n_params=2, accepted=True, evidence={},
                         residual=left)

    lf, co = cand("load_friction", -2500.0, left_lf), cand("coulomb", -550.0, left_co)
    pooled = lambda c: np.mean([1 - v for v in c.per_joint_reduction.values()])  # noqa: E731
    assert pooled(co) <= pooled(lf) * (1 + PARSIMONY_TOL)  # the old pooled rule called them the same
    assert _remaining_ratio(co, lf) > 2 * (1 + PARSIMONY_TOL)
    ranked = _order_equivalents(_rank([lf, co]), base, np.ones(400, bool), np.ones(2))
    assert ranked[0].effect == "load_friction" and ranked[0].equivalent == []
    # on data Coulomb explains as well (the same remainder on both joints), Coulomb is named, load friction beside it
    lf2 = cand("load_friction", -560.0, left_co * 0.999)
    ranked = _order_equivalents(_rank([lf2, cand("coulomb", -550.0, left_co)]), base, np.ones(400, bool), np.ones(2))
    assert ranked[0].effect == "coulomb" and ranked[0].equivalent == ["load_friction"]



def test_a_general_transmission_whose_simulated_motion_is_worse_does_not_beat_the_rotor_inertia_it_contains():
    """Elasticity removes decisively more held-out torque error than armature (it contains it), but the motion it
    simulates is worse: the torque gain is an artefact (the filtered acceleration), armature is named. Simulated
    alike, the torque evidence decides: elasticity is named."""
    from huminitive_env.identify.diagnose import _rank

    rng = np.random.default_rng(2)
    base = rng.normal(size=(400, 1))

    def cand(effect, dbic, left_frac, sim_ratio, n_params):
        c = _cand(effect, dbic, left_frac * base, n_params)
        c.per_joint_reduction = {"a": 1 - left_frac ** 2}
        c.heldout_error_reduction = 1 - left_frac ** 2
        c.sim_check = {"pooled_ratio": sim_ratio}
        if effect == "elasticity":  # a compliance clearly above zero: it does not reduce to armature
            c.intervals = {"compliance_rad_per_nm": {"a": (0.0012, 0.0021)}}
            c.kind = "transmission"
        return c

    worse = _rank([cand("elasticity", -395.0, 0.22, 0.229, 2), cand("armature", -331.0, 0.30, 0.191, 1)])
    assert [c.effect for c in worse] == ["armature", "elasticity"]
    alike = _rank([cand("elasticity", -355.0, 0.08, 0.0461, 2), cand("armature", -55.0, 0.61, 0.0461, 1)])
    assert [c.effect for c in alike] == ["elasticity", "armature"]


def test_a_parameter_charge_alone_does_not_make_two_candidates_distinct():
    """A 4-parameter payload and a 1-parameter link mass that leave the same held-out torque differ in delta BIC by
    the parameter charge alone (more than DECISIVE_BIC): they are equivalent, the simpler one named. A data term
    decisively better keeps the payload first and distinct."""
    rng = np.random.default_rng(3)
    base = rng.normal(size=(300, 1))
    r1 = 0.03 * rng.normal(size=(300, 1))
    r2 = r1 + 0.001 * rng.normal(size=(300, 1))
    test, w = np.ones(300, bool), np.ones(1)
    lm, pl = _cand("link_mass", -794.0, r1), _cand("payload", -779.0, r2, n_params=4)
    lm.delta_bic_data, pl.delta_bic_data = -800.0, -803.0  # the charge: 6 for one parameter, 24 for four
    out = _order_equivalents([lm, pl], base, test, w)
    assert out[0].effect == "link_mass" and out[0].equivalent == ["payload"]
    lm2, pl2 = _cand("link_mass", -632.7, r1), _cand("payload", -636.0, r2, n_params=4)
    lm2.delta_bic_data, pl2.delta_bic_data = -638.7, -660.0
    out = _order_equivalents([pl2, lm2], base, test, w)
    assert out[0].effect == "payload" and out[0].equivalent == []


def _step(label, sim: SimError, tau_rmse=1.0):
    from huminitive_env.identify.fit import LadderStep

    d = sim.as_dict()
    return LadderStep(label=label, model=None, heldout_fit_percent={"a": 50.0}, heldout_rmse={"a": tau_rmse},
                      heldout_sim_rmse=d["rmse"], heldout_sim_window_gm_rmse=d["window_gm_rmse"],
                      tau_blocks=np.full((9, 1), tau_rmse ** 2), sim_windows=sim.per_window)


def test_the_ladder_keeps_a_step_by_the_simulated_measure_diagnose_accepts_it_by():
    from huminitive_env.identify.fit import step_verdict

    base = _sim([[1.0]] * 15 + [[100.0], [50.0]])
    fixed = _sim([[1.0]] * 15 + [[0.5], [2.0]])  # a torque limit fixes the two peak windows only
    gm = fixed.window_gm_rmse
    assert gm ** 2 / base.window_gm_rmse ** 2 == pytest.approx(window_ratio(base, fixed))
    floors = (np.zeros(1), np.zeros(1))
    s0, s1 = _step("nominal", base), _step("+saturation", fixed, tau_rmse=0.9)
    assert s1.heldout_sim_window_gm_rmse["a"] == pytest.approx(float(gm[0]))
    ok, reasons, helped = step_verdict(s0, s1, s0, floors)
    assert ok and helped == ["a"], reasons
    # the same torque gain with a simulation that is worse in every window is dropped, and says why
    worse = _step("+saturation", _sim([[1.5]] * 15 + [[150.0], [75.0]]), tau_rmse=0.9)
    ok, reasons, _ = step_verdict(s0, worse, s0, floors)
    assert not ok and any("simulated motion error does not fall" in r for r in reasons)


def test_simulation_gates_per_kind_friction_refuted_actuators_must_improve_rotor_inertia_for_reference(monkeypatch):
    """The simulation gate per kind: a friction law is rejected when the simulated held-out motion is clearly worse
    with it (pooled mean-squared-error ratio above SIM_REFUTE_RATIO: the stiction catch-all on quantisation chatter,
    2.3 on the benchmark; a diverging simulation), kept when only somewhat worse (true Coulomb friction with a rotor
    inertia also missing, 1.16); an actuator effect must improve it (below SIM_MIN_GAIN). The rotor inertia an
    accepted transmission contains is simulated for reference only: kept whatever its ratio, and not used to tell
    candidates apart."""
    import importlib
    from types import SimpleNamespace

    D = importlib.import_module("huminitive_env.identify.diagnose")  # (the package exports a function of that name)
    lo, hi = 0.99 * D.SIM_REFUTE_RATIO, 1.01 * D.SIM_REFUTE_RATIO
    ratios = {"base": 1.0, "coulomb": 1.16, "stribeck": 2.3, "load_friction": lo, "viscous": hi,
              "contact_friction": np.inf, "lag": 1.16, "delay": 0.5, "elasticity": 0.3, "armature": 1.4}
    monkeypatch.setattr(D, "simulation_error", lambda model, b, test, w: _sim([[ratios[model]]] * 12))
    monkeypatch.setattr(D, "noise_floors", lambda b, test: (np.zeros(1), np.zeros(1)))
    monkeypatch.setattr(D, "_candidate_model", lambda model, c: c.effect)
    kinds = {"coulomb": "friction", "stribeck": "friction", "load_friction": "friction", "viscous": "friction",
             "contact_friction": "friction", "lag": "actuator", "delay": "actuator", "elasticity": "transmission",
             "armature": "body"}
    def simulable(name, kind):
        c = _cand(name, -100.0, np.zeros((10, 1)))
        c.kind, c.fitted = kind, object()
        return c

    cands = {name: simulable(name, kind) for name, kind in kinds.items()}
    D._simulation_checks(list(cands.values()), "base", SimpleNamespace(ctx=SimpleNamespace(joints=["a"])),
                         np.ones(10, bool), 0.25)
    got = {n: c.accepted for n, c in cands.items()}
    assert got == {"coulomb": True, "stribeck": False, "load_friction": True, "viscous": False,
                   "contact_friction": False, "lag": False, "delay": True, "elasticity": True, "armature": True}
    assert cands["stribeck"].sim_check["refuted"] and "clearly worse" in cands["stribeck"].rejected_because[0]
    assert cands["contact_friction"].rejected_because == ["its simulation diverges"]
    assert cands["coulomb"].sim_check["refuted"] is False and cands["coulomb"].sim_check["gate"] == "refute"
    assert cands["lag"].sim_check["gate"] == "improve" and not cands["lag"].sim_check["improved"]
    ref = cands["armature"].sim_check
    assert ref["gate"] == "reference" and ref["pooled_ratio"] == pytest.approx(1.4) and "improved" in ref
    # a reference or friction simulation does not make two candidates distinct; two gated ones can
    assert not D._sim_distinct(cands["armature"], cands["elasticity"])
    assert not D._sim_distinct(cands["coulomb"], cands["load_friction"])
    assert D._sim_distinct(cands["delay"], cands["elasticity"])
    # no transmission accepted: the rotor inertia is not simulated
    arm = simulable("armature", "body")
    D._simulation_checks([arm, cands["delay"]], "base", SimpleNamespace(ctx=SimpleNamespace(joints=["a"])),
                         np.ones(10, bool), 0.25)
    assert arm.sim_check is None


def test_the_simulation_neither_ranks_nor_separates_a_lag_and_a_delay():
    """SIM_BLIND: a lag whose simulated windows look far better (0.3 vs 0.5 of the starting model's) neither moves ahead
    of a delay with better torque evidence nor stops the two being equivalent; between a transmission with a gap and
    an elastic one the same simulation difference still decides."""
    rng = np.random.default_rng(1)
    base = rng.normal(size=(300, 1))
    r1 = 0.3 * rng.normal(size=(300, 1))
    r2 = r1 + 0.01 * rng.normal(size=(300, 1))
    test = np.ones(300, bool)
    w = np.ones(1)

    def simulated(effect, dbic, r, ratio, kind):
        c = _cand(effect, dbic, r)
        c.kind = kind
        c.heldout_error_reduction = 0.5
        c.sim_check = {"pooled_ratio": ratio, "gate": "improve", "improved": True, "joints_rising": []}
        return c

    out = _arbitrate_neighbours([simulated("delay", -100.0, r1, 0.5, "actuator"),
                                 simulated("lag", -99.0, r2, 0.3, "actuator")])
    assert [c.effect for c in out] == ["delay", "lag"]
    out = _order_equivalents(out, base, test, w)
    assert out[0].effect == "delay" and out[0].equivalent == ["lag"]
    # a transmission pair: the simulation still arbitrates and separates
    out = _arbitrate_neighbours([simulated("elasticity", -100.0, r1, 0.5, "transmission"),
                                 simulated("backlash", -99.0, r2, 0.3, "transmission")])
    assert out[0].effect == "backlash" and "neighbour" in out[0].evidence
    out = _order_equivalents(out, base, test, w)
    assert out[0].equivalent == []
