"""No silent wrong answer (issue 11 item 2): a run knows whether it settled, a run that
failed or measured nothing says "undetermined" with the reason (exit status 1 on the
command line), angles are reduced mod π on input, and bounds refuse parameters where the
model stops meaning anything. Property-based over the parameter space (hypothesis)."""
from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.cli import main
from reduced_model.models import DeformableModel, FixedShapeModel
from reduced_model.observables import REGIMES, UNDETERMINED, classify
from reduced_model.simulate import Accuracy


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_a_fast_relaxation_far_from_the_transient_is_measured_settled():
    """The reproducer: at γ̇* = 1e4 the default transient (300/γ̇) is far shorter than the
    elastic relaxation, and the α13, θ amplitudes came out 0.47 and 0.12 for settled values
    ≈ 1e-4 and 2e-5. The settle test sees the envelope shrink and runs on until it holds."""
    c = classify(DeformableModel(1e4, 0.5))
    assert c.regime == "TT" and c.settled
    assert c.swinging["alpha13_amplitude"] < 3e-4 and c.swinging["theta_amplitude"] < 5e-5
    ref = classify(DeformableModel(1e4, 0.5), Accuracy(t_transient=20000.0))
    assert c.f_phi == pytest.approx(ref.f_phi, rel=1e-3)


def test_measuring_nothing_is_undetermined_and_exit_1(capsys):
    code, out, err = _run(["classify", "--model", "fixed", "--potential", "F0", "--axes", "1", "0.25", "1",
                           "--U-e", "0.78", "--t-measure", "0"], capsys)
    assert code == 1 and out.startswith("regime: undetermined")
    assert "nothing was measured" in err and len(err.strip().splitlines()) == 1


def test_a_huge_initial_angle_is_reduced_mod_pi(capsys):
    """θ = 1e16 used to leave the section events without resolution (TT, f = 0, for a
    locked cell); reduced mod π it gives the locked 1:1 cycle of θ = 0."""
    code, out, _ = _run(["classify", "--model", "fixed", "--potential", "F0", "--axes", "1", "0.25", "1",
                         "--U-e", "0.78", "--initial", "1e16", "0", "--json"], capsys)
    import json
    assert code == 0 and json.loads(out)["regime"] == "locked" and json.loads(out)["ratio"] == [1, 1]


def test_an_absurd_barrier_is_refused_with_the_reason(capsys):
    code, out, err = _run(["classify", "--model", "fixed", "--potential", "F0", "--axes", "1", "0.25", "1",
                           "--U-e", "1e300"], capsys)
    assert code == 2 and out == "" and "U_e" in err and "<= 10000" in err


def test_a_failed_integration_is_undetermined_not_a_regime():
    """A step-size underflow (a barrier far stiffer than the tolerance can follow) is
    reported, never classified."""
    c = classify(FixedShapeModel((1.0, 0.25, 1.0), 1e4), Accuracy(rtol=1e-13, atol=1e-15, max_steps=2000))
    assert c.regime == UNDETERMINED and "failed" in c.undetermined_reason


FIXED = st.tuples(st.floats(0.0, 2.0), st.floats(0.15, 0.9), st.floats(0.1, 5.0))
DEFORMABLE = st.tuples(st.floats(-3.0, 4.0), st.floats(math.log10(0.05), math.log10(5.0)))
FAST = Accuracy(t_transient=200.0, t_measure=2000.0, stop_sections=20)


def _invariants(c):
    assert c.regime in REGIMES + (UNDETERMINED,)
    if c.regime == UNDETERMINED:
        assert c.undetermined_reason
        return
    assert math.isfinite(c.f_theta) and math.isfinite(c.f_phi)
    assert c.f_theta >= 0 and c.f_phi >= 0
    if c.regime == "TT":
        assert c.theta_rotations < 2
    if c.regime == "TB":
        assert c.phi_rotations < 2 or c.decided_by.startswith("B")
    if c.regime == "locked":
        p, q = c.ratio
        assert c.f_theta / c.f_phi == pytest.approx(p / q, rel=1e-6)


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(FIXED)
def test_fixed_shape_invariants(params):
    U_e, a2, eta = params
    _invariants(classify(FixedShapeModel((1.0, a2, 1.0), U_e, eta_eff=eta), FAST))


@settings(max_examples=10, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(DEFORMABLE)
def test_deformable_invariants_and_amplitudes_do_not_grow_with_a_longer_transient(params):
    log_rate, log_eta = params
    model = DeformableModel(10.0 ** log_rate, 10.0 ** log_eta)
    c = classify(model, FAST)
    _invariants(c)
    if c.regime in ("TT", "TB") and c.settled:
        longer = classify(model, FAST.but(t_transient=2 * FAST.t_transient))
        if longer.regime == c.regime:
            for key in ("alpha13_amplitude", "theta_amplitude"):
                a, b = c.swinging.get(key, math.nan), longer.swinging.get(key, math.nan)
                if math.isfinite(a) and math.isfinite(b):
                    assert b <= a * 1.02 + 2e-5, (key, a, b)
