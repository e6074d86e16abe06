"""``[elastic] type = "custom"``: a user's elastic field in model and parameters files.

The field's function lives in ``tests/_custom_springs.py``. Checked: the written table
loads back to the same torques and stiffness (and the finite-difference stiffness of a
field without a Jacobian against the analytic one); errors name the module, the
attribute and the signature; the calibrate command through the model file recovers the
parameters of a synthetic free closure (solved by the quasi-static solver with the true
field) and equals the Python API's fit.
"""

from __future__ import annotations

import numpy as np
import pytest
from _custom_springs import stiffening, stiffening_jacobian

import handmodel as hm
from handmodel import cli, designs, modelfile
from handmodel.sensing import synthetic
from handmodel.sensing.logs import read_table, write_log
from handmodel.sim import QuasiStaticSolver

ROOT = designs.URDF_DIR
G = (0.0, 0.0, -9.81)
R = np.array([0.010, 0.008])  # the OpenHand model file's moment arms [m]
F = np.linspace(0.5, 20.0, 120)
TRUE = {"k": [0.12, 0.07], "c": 1.3}
Q = np.array([[-0.1, 0.2], [0.4, 0.9], [1.0, 0.3]])  # [rad]


def _table(**extra) -> dict:
    return {"type": "custom", "callable": "_custom_springs:stiffening", "n": 2, **extra}


def test_written_field_loads_back_the_same(tmp_path):
    field = hm.CustomField(stiffening, 2, jacobian=stiffening_jacobian, params=TRUE)
    model = modelfile.load(ROOT / "openhand_finger.toml").with_elastic(field)
    path = model.save(tmp_path / "custom.toml")
    text = path.read_text()
    assert 'callable = "_custom_springs:stiffening"' in text
    back = modelfile.load(path)
    assert back.elastic_params == model.elastic_params
    again = back.elastic()
    assert isinstance(again, hm.CustomField) and again.func is stiffening
    np.testing.assert_array_equal(again.torque(Q), field.torque(Q))
    np.testing.assert_array_equal(again.stiffness(Q), field.stiffness(Q))
    # without a Jacobian: central differences, against the analytic one
    plain = modelfile.elastic_field(modelfile.elastic_params(_table(params=TRUE), "t"))
    np.testing.assert_allclose(plain.stiffness(Q), field.stiffness(Q), rtol=1e-7)
    # a parameters file too
    p = modelfile.save_params(tmp_path / "params.toml", field)
    assert modelfile.load_params(p)["elastic"] == model.elastic_params


def test_errors_name_the_module_the_attribute_and_the_signature(tmp_path):
    def load(**extra):
        return modelfile.elastic_field(modelfile.elastic_params(_table(**extra), "m.toml"))

    cases = [
        ({"callable": "no_such_module_xyz:f"}, "module 'no_such_module_xyz' cannot be imported"),
        ({"callable": "_custom_springs:missing"}, "has no attribute 'missing'; define"),
        ({"callable": "_custom_springs:missing"}, "function(q, **params) -> E"),
        ({"callable": "_custom_springs:NOT_A_FUNCTION"}, "is a float, not a function"),
        ({"callable": "_custom_springs.stiffening"}, "must be 'package.module:function'"),
        ({"jacobian": "_custom_springs:nope"}, "jacobian = '_custom_springs:nope'"),
        ({"n": 0}, "n must be an integer >= 1"),
        ({"params": {"k": "stiff"}}, "[elastic.params] k must be a number"),
        ({"params": {"k": [1.0, True]}}, "[elastic.params] k must be a number"),
        ({"spring": 1.0}, "unknown key(s) spring"),
    ]
    for extra, message in cases:
        with pytest.raises(hm.ModelFileError) as e:
            load(**extra)
        assert message in str(e.value), extra
    with pytest.raises(hm.ModelFileError, match="missing n"):
        modelfile.elastic_params({"type": "custom", "callable": "a:b"}, "m.toml")
    # a field whose function has no importable name cannot be written
    model = modelfile.load(ROOT / "openhand_finger.toml")
    with pytest.raises(hm.ModelFileError, match="no importable name"):
        model.with_elastic(hm.CustomField(lambda q: q, 2))


def test_calibrate_and_estimate_through_the_model_file(tmp_path, capsys):
    finger = hm.Finger.from_urdf(ROOT / "openhand_finger.urdf")
    true = hm.CustomField(stiffening, 2, params=TRUE)
    eq = QuasiStaticSolver(finger, true, R).free_closure(F, g=G)
    assert eq.converged.all()
    base = modelfile.load(ROOT / "openhand_finger.toml")
    start = hm.CustomField(stiffening, 2, params={"k": [0.1, 0.1], "c": 0.5})
    model = base.with_elastic(start).save(tmp_path / "custom.toml")
    log = synthetic.synthetic_log(
        finger,
        np.arange(len(F)) * 0.01,
        eq.q,
        F,
        G,
        motor=base.motor(),
        imus=False,
        encoders=True,
    )
    src = write_log(tmp_path / "free.csv", log)
    out = tmp_path / "params.toml"
    args = ["calibrate", "--model", str(model), "--log", str(src), "--out", str(out)]
    assert cli.main(args) == 0
    assert "least_squares" in capsys.readouterr().out
    fitted = modelfile.load_params(out)["elastic"]
    np.testing.assert_allclose(fitted["params"]["k"], TRUE["k"], rtol=1e-6)
    np.testing.assert_allclose(fitted["params"]["c"], TRUE["c"], rtol=1e-6)
    # the Python API on the same samples gives the same fit
    api = hm.calibrate_elastic(finger, eq.q, F, R, start, g=G)
    np.testing.assert_allclose(fitted["params"]["k"], api.parameters["k"], rtol=1e-9)
    # estimating the free closure with the fitted field: no contact force
    forces = tmp_path / "forces.csv"
    est = ["estimate", "--model", str(model), "--params", str(out), "--log", str(src)]
    assert cli.main([*est, "--method", "paper", "--out", str(forces)]) == 0
    t = read_table(forces, finite=False)
    ok = t.column("valid") == 1
    assert ok.sum() > len(F) // 2
    lam = np.column_stack([t.column(f"lambda{j}") for j in (1, 2)])[ok]
    assert np.max(np.abs(lam)) < 1e-4


def test_a_custom_field_cannot_be_split_over_the_fingers_of_a_hand(tmp_path):
    from handmodel.modelfile.hand_terms import split_elastic

    hand_file = tmp_path / "hand.toml"
    gripper = (ROOT.parent / "tests" / "data" / "one_motor_gripper.urdf").resolve()
    text = (
        gripper.read_text()
        .replace('<mimic joint="right_proximal_joint" multiplier="-1" offset="0"/>', "")
        .replace('<mimic joint="motor_joint" multiplier="1" offset="0"/>', "")
    )
    (tmp_path / "g.urdf").write_text(text)
    hand_file.write_text('[model]\nurdf = "g.urdf"\n[hand]\n')
    mf = modelfile.load(hand_file)
    hand = mf.hand()
    assert not hand.shared and len(hand.fingers) == 2
    params = modelfile.elastic_params(_table(n=hand.n), "t")
    with pytest.raises(hm.ModelFileError, match="cannot be split per finger"):
        split_elastic(mf, hand, params)
