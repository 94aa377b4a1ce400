"""The calibration sensitivity study (issue 10 item 5): its variants, its table, and (slow)
what it measures."""
import pytest

from pipeline.calibration.sensitivity import run_sensitivity, sensitivity_table, sensitivity_variants


def test_variants_change_one_thing_at_a_time_around_the_presets_base():
    v = sensitivity_variants("standard")
    base = v[0]
    assert base == dict(name="base", changed="base", n_vertices=578, branch="symmetric", local_area=True,
                        contact_diameter_um=2.0)
    keys = ("n_vertices", "branch", "local_area", "contact_diameter_um")
    for item in v[1:]:
        differs = [k for k in keys if item[k] != base[k]]
        assert differs == [{"branch": "branch"}.get(item["changed"], item["changed"])]
    assert sorted(x["n_vertices"] for x in v if x["changed"] == "n_vertices") == [300, 1200, 2500]
    assert len(v) == 8     # base, free, 3 N, local area off, 2 diameters
    fast = sensitivity_variants("fast")
    assert fast[0]["n_vertices"] == 300
    assert max(x["n_vertices"] for x in fast) == 578          # fast stops the N axis at 578
    with pytest.raises(ValueError, match="preset"):
        sensitivity_variants("quick")
    with pytest.raises(ValueError, match="branches"):
        sensitivity_variants("fast", branches=("cup",))


def test_table_names_failed_searches(monkeypatch):
    rows = [dict(variant="base", construction="tangent", F2_0=0.17, F2_slope=0.74, zero_force_energy_muR0sq=0.14,
                 zero_force_alpha13=-0.097, zero_force_asymmetry=-0.003, cup=False, shear_rate_tb=0.0166,
                 shear_rate_tt=0.0182, ratio_tb=1.03, ratio_tt=0.996, errors=""),
            dict(variant="patches 1.2 um", construction="full", F2_0=0.15, F2_slope=0.18,
                 zero_force_energy_muR0sq=0.13, zero_force_alpha13=-0.12, zero_force_asymmetry=0.2, cup=True,
                 shear_rate_tb=None, shear_rate_tt=None, ratio_tb=None, ratio_tt=None,
                 errors="TB: integration failed near α13 = -0.142")]
    lines = sensitivity_table({"rows": rows})
    assert lines[2].startswith("| base | tangent | 0.17 | 0.74 |") and "1.030, 0.996" in lines[2]
    assert "cup" in lines[3] and "—, —" in lines[3]
    assert any("integration failed" in line for line in lines[4:])
    with pytest.raises(ValueError, match="constructions"):
        run_sensitivity([], constructions=("quadratic",))


@pytest.mark.slow
def test_fast_study_the_branch_matters_more_than_the_rest():
    """At the fast preset (N = 300 base): the free (cup) branch lowers γ̇*_tb by 30–50 %
    whatever the F2 line; on the symmetric branch the tangent construction stays within
    10 % of the fixed fits for the base, N = 578, local area off and 3 μm patches."""
    res = run_sensitivity(sensitivity_variants("fast"), "fast")
    by = {(r["variant"], r["construction"]): r for r in res["rows"]}
    for c in ("tangent", "window", "full"):
        assert by[("branch free", c)]["cup"] and by[("branch free", c)]["ratio_tb"] < 0.75
    for v in ("base", "N 578", "local area off", "patches 3 um"):
        assert 0.9 <= by[(v, "tangent")]["ratio_tb"] <= 1.1, v
