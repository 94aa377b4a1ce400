"""``rbcshear thresholds`` (issue 12): the threshold stresses are the transitions of
``rbcshear transitions`` in physical units, and behave as dimensional analysis says.

The unit conversion is computed here from the constants of spec 0 (S = 135 μm², μ = 6 μN/m),
not from the package: τ = γ̇* μ/R0 and γ̇ = γ̇* μ/(η0 R0) with R0 = √(S/4π).
"""
import json
import math

import pytest

from pipeline.cli import build_parser, main
from pipeline.commands.printing import json_safe

R0_M = math.sqrt(135.0 / (4.0 * math.pi)) * 1e-6     # spec 0: R0 = √(S/4π), S = 135 μm²
MU_N_PER_M = 6e-6                                     # spec 0: shear modulus
TOL = 1e-4                                            # coarse: the tests compare, not converge


def run_cli(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def thresholds(tmp_path_factory):
    """η0 = 25, 50 mPa·s with η_in = 10 mPa·s (fixed fits), with the figure: (JSON, folder)."""
    out = tmp_path_factory.mktemp("thresholds")
    args = build_parser().parse_args(["thresholds", "--outer-viscosity", "25,50", "--tol", str(TOL),
                                      "--out", str(out), "--json"])
    return json.loads(json.dumps(json_safe(args.handler(args)))), out


def _json(capsys, *argv):
    code, out, err = run_cli(capsys, *argv)
    assert code == 0, err
    return json.loads(out)


def test_thresholds_are_the_transitions_in_physical_units(thresholds, capsys):
    data, _ = thresholds
    assert data["outer_viscosity_mpas"] == [25.0, 50.0]
    for i, eta0 in enumerate(data["outer_viscosity_mpas"]):
        ref = _json(capsys, "transitions", "--model", "deformable", "--eta-in", repr(10.0 / eta0),
                    "--tol", str(TOL), "--no-finite-run", "--json")
        for k in ("tb", "tt"):
            g = ref[f"shear_rate_{k}"]
            assert data[f"tau_{k}_Pa"][i] == pytest.approx(g * MU_N_PER_M / R0_M, rel=1e-12)
            assert data[f"shear_rate_{k}_per_s"][i] == pytest.approx(
                g * MU_N_PER_M / (eta0 * 1e-3 * R0_M), rel=1e-12)
            # the threshold stress is the medium's shear stress at the threshold: τ = η0 γ̇
            assert data[f"tau_{k}_Pa"][i] == pytest.approx(eta0 * 1e-3 * data[f"shear_rate_{k}_per_s"][i], rel=1e-12)


def test_tumbling_ends_before_tank_treading_begins_and_viscous_cells_need_more_stress(thresholds):
    data, _ = thresholds
    tb, tt = data["tau_tb_Pa"], data["tau_tt_Pa"]
    slack = 2 * TOL * MU_N_PER_M / R0_M
    assert all(a < b + slack for a, b in zip(tb, tt))
    assert tb[0] < tt[0]        # η_in* = 0.4: the intermittent band between them is wide
    # a more viscous interior (η_in* = 0.4 against 0.2) tumbles up to a higher stress
    assert tb[0] > tb[1] and tt[0] > tt[1]


def test_only_the_viscosity_ratio_matters_to_the_stress(thresholds, capsys):
    """η_in = 10, η0 = 25 and η_in = 20, η0 = 50 are the same reduced cell (η_in* = 0.4): the
    same threshold stresses, and shear rates in the ratio of the viscosities."""
    a, _ = thresholds
    b = _json(capsys, "thresholds", "--outer-viscosity", "50", "--inner-viscosity", "20", "--tol", str(TOL),
              "--no-figures", "--json")
    for k in ("tb", "tt"):
        assert b[f"tau_{k}_Pa"][0] == pytest.approx(a[f"tau_{k}_Pa"][0], rel=1e-12)
        assert b[f"shear_rate_{k}_per_s"][0] == pytest.approx(a[f"shear_rate_{k}_per_s"][0] / 2, rel=1e-12)


def test_the_figure_is_written(thresholds):
    data, out = thresholds
    assert data["figures"] == [str(out / "thresholds.png"), str(out / "thresholds.pdf")]
    assert (out / "thresholds.png").stat().st_size > 0
    assert (out / "thresholds.pdf").stat().st_size > 0


def test_the_shipped_calibration_gives_thresholds(capsys):
    data = _json(capsys, "thresholds", "--outer-viscosity", "50", "--coefficients", "shipped",
                 "--tol", str(TOL), "--no-figures", "--json")
    assert data["coefficients_source"].endswith("calibration_N578.h5")
    assert 0 < data["tau_tb_Pa"][0] < data["tau_tt_Pa"][0] + 2 * TOL * MU_N_PER_M / R0_M
    assert data["missing"] == {}


@pytest.mark.parametrize("argv,fragment", [
    (["--potential", "F4"], "F4 is a barrier of the fixed-shape model only"),
    (["--potential", "F9"], "accepted: F0, Fa"),
    (["--outer-viscosity", "10,abc"], "--outer-viscosity: '10,abc': 'abc' is not accepted"),
    (["--outer-viscosity", "10,-5"], "--outer-viscosity: '-5' is not a number > 0"),
    (["--outer-viscosity", "10,,25"], "--outer-viscosity: '10,,25': an empty value; expected comma-separated "
                                      "numbers in mPa·s, e.g. 10,25,50"),
    (["--coefficients", "/no/such/file.h5"], "no such file"),
    (["--inner-viscosity", "0"], "--inner-viscosity must be a finite number > 0"),
    (["--tol", "-1"], "--tol must be a finite number > 0"),
])
def test_bad_arguments_are_one_line_and_exit_2(capsys, argv, fragment):
    args = ["thresholds", "--outer-viscosity", "25", "--no-figures"]
    if argv[0] == "--outer-viscosity":
        args = ["thresholds", "--no-figures"]
    code, out, err = run_cli(capsys, *args, *argv)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and fragment in err, err


def test_a_file_that_is_not_a_calibration_is_refused(capsys, tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    code, out, err = run_cli(capsys, "thresholds", "--outer-viscosity", "25", "--coefficients", str(bad),
                             "--no-figures")
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "not a usable potentials file" in err, err
