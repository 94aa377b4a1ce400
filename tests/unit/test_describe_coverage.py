"""Every key of the bundled scenes' results files that was written without a long name
(issue 24 item 1) has a description in the vocabulary, in the place the files keep it: the
example path of each key (its enclosing groups are the context of
:func:`pipeline.quantities.describe`). A key dropped from the vocabulary fails here."""
import pytest

from pipeline.quantities import describe

#: one example path (as in a results file) of each key described for issue 24 item 1
DESCRIBED = [
    'stages/potentials/parameters/summary/holds_budget/mirror_release/largest_release/force_pN',
    'stages/potentials/equilibria/phi0/asymmetry',
    'stages/potentials/parameters/summary/holds_budget/states/0/max_holding_force_pN',
    'stages/potentials/parameters/summary/holds_budget/states/0/hold_axis_pN',
    'stages/potentials/parameters/summary/holds_budget/states/0/hold_mirror_pN',
    'stages/potentials/parameters/summary/holds_budget/states/0/hold_tracers_pN',
    'stages/potentials/parameters/summary/holds_budget/mirror_release/largest_release/mirror_holding_force_pN',
    'stages/potentials/parameters/summary/holds_budget/mirror_release/largest_release/offset_um',
    'stages/potentials/fits/F1/n_points',
    'stages/potentials/fits/F1/data_alpha13_range',
    'stages/potentials/fits/F1/range_tolerance',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/holding_forces/0/holding_force_norm_pN',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/holding_forces/0/residual_um',
    'stages/potentials/fits/F2/coefficients/a^0',
    'stages/potentials/fits/F2/coefficients/a^1',
    'stages/potentials/parameters/summary/holds_budget/F2_window/n_states',
    'stages/potentials/parameters/summary/F2_constructions/force/min_F1_plus_F2/energy_muR0sq',
    'stages/potentials/fits/F1/coefficients/a^2',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/mirror_softening/steps/0/reasons',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/mirror_softening/steps/0/stiffness_pN_per_um',
    'stages/potentials/parameters/summary/direct_ellipsoid_factors/f2/max_rel_difference',
    'stages/potentials/fits/F1/coefficients/a^4',
    'stages/potentials/parameters/summary/integral_check_worst/discrepancy_E_int',
    'stages/potentials/parameters/summary/integral_check_worst/discrepancy_F',
    'stages/potentials/parameters/summary/reach/phi0/phi0_compression/last_valid_alpha13',
    'stages/potentials/parameters/summary/reach/phi0/phi0_compression/last_valid_force_pN',
    'stages/potentials/parameters/summary/reach/phi0/phi0_compression/last_valid_separation_um',
    'stages/potentials/parameters/summary/reach/phi0/phi0_compression/n_valid',
    'stages/potentials/parameters/summary/vs_fixed_fits/F1/check',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/L1_um',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/L2_um',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/L3_um',
    'stages/potentials/parameters/summary/F2_uncertainty/curve_sd_at_alpha13/alpha13_0',
    'stages/potentials/parameters/summary/F2_uncertainty/curve_sd_at_alpha13/zero_force_state',
    'stages/potentials/parameters/summary/integral_checks/phi0/0/discrepancy_F_trapezoid',
    'stages/potentials/parameters/summary/integral_checks/phi0/0/relative_discrepancy_F',
    'stages/sweep_calibrated/n_steps',
    'stages/sweep_calibrated/swinging/t_delta_max',
    'stages/sweep_calibrated/swinging/t_delta_min',
    'stages/potentials/fits/F1/coefficients/a^3',
    'stages/potentials/parameters/summary/F2_constructions/force/max_abs_vs_pi2_data_at_alpha13',
    'stages/potentials/parameters/summary/F2_constructions/force/max_abs_vs_pi2_data_muR0sq',
    'stages/potentials/parameters/summary/F2_constructions/force/rms_vs_pi2_data_all_muR0sq',
    'stages/potentials/parameters/summary/n_fitted/phi0',
    'stages/potentials/parameters/summary/n_fitted/phi90',
    'stages/potentials/parameters/n_vertices',
    'stages/sweep_calibrated/inferred',
    'stages/trajectory_calibrated/runs/run_0/classification/f_phi_per_tau',
    'stages/potentials/parameters/summary/displacement_zero_crossing/separation_um',
    'stages/potentials/parameters/summary/holding_forces_pN/median',
    'stages/potentials/parameters/summary/turned_body/body/x3_axis_thickness_um/1',
    'stages/potentials/parameters/summary/turned_body/body/x3_axis_thickness_um/2',
    'stages/transitions/points/point_0/TB/slope',
    'stages/transitions/points/point_0/TB/uncertainty',
    'stages/potentials/equilibria/phi0/converged',
    'stages/potentials/equilibria/phi0/cup',
    'stages/potentials/equilibria/phi0/fitted',
    'stages/potentials/equilibria/phi0/holds_exceed_share',
    'stages/potentials/equilibria/phi0/metastable',
    'stages/potentials/equilibria/phi0/valid',
    'stages/potentials/parameters/area_um2',
    'stages/potentials/parameters/summary/effective_forces/phi0/scale',
    'stages/potentials/parameters/summary/holds_budget/F2_window/n_marked',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/energy_J',
    'stages/potentials/parameters/summary/quarter_turn_start/max_angle_deg',
    'stages/potentials/parameters/summary/quarter_turn_start/min_angle_deg',
    'stages/potentials/parameters/summary/reach/phi0/phi0_compression/first_invalid_alpha13',
    'stages/potentials/parameters/summary/reach/phi0/phi0_compression/first_invalid_energy_muR0sq',
    'stages/potentials/parameters/summary/reach/phi0/phi0_compression/first_invalid_force_pN',
    'stages/potentials/parameters/summary/reach/phi0/phi0_compression/first_invalid_separation_um',
    'stages/potentials/parameters/summary/rest/volume_um3',
    'stages/potentials/parameters/summary/turned_body/body/centre_thickness_um',
    'stages/potentials/parameters/summary/turned_body/body/width_x1_um',
    'stages/potentials/parameters/summary/turned_body/body/width_x2_um',
    'stages/potentials/parameters/summary/turned_body/body/x3_axis_thickness_um/0',
    'stages/sweep_calibrated/point_shear_rate_per_s',
    'stages/trajectory_calibrated/runs/run_0/classification/f_theta_per_tau',
    'stages/transitions/shear_rate_tb_per_s',
    'stages/comparison/result/calibrated/points/0/f_phi_per_gamma',
    'stages/comparison/result/calibrated/points/0/f_theta_per_gamma',
    'stages/trajectory_calibrated/runs/run_0/point/shear_rate_per_s',
    'stages/transitions/shear_rate_tt_per_s',
    'stages/potentials/parameters/bending_rigidity_pNum',
    'stages/potentials/parameters/shear_modulus_pN_per_um',
    'stages/potentials/parameters/summary/R0_um',
    'stages/potentials/parameters/summary/energy_unit_J',
    'stages/potentials/parameters/summary/energy_unit_pNum',
    'stages/potentials/parameters/summary/holding_forces_pN/max',
    'stages/potentials/parameters/summary/holds_budget/largest_hold_pN',
    'stages/potentials/parameters/summary/holds_budget/mirror_release/n_scanned',
    'stages/potentials/parameters/summary/holds_budget/mirror_release/offsets_um',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/mirror_softening/cup_threshold',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/mirror_softening/energy_tol_pNum',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/mirror_softening/leaves_branch_at_pN_per_um',
    'stages/potentials/parameters/summary/phi90_branches/symmetric/mirror_softening/softest_on_branch_pN_per_um',
    'stages/potentials/parameters/summary/quarter_turn_zero_force/barrier_split/bending_muR0sq',
    'stages/potentials/parameters/summary/quarter_turn_zero_force/barrier_split/bond_muR0sq',
    'stages/potentials/parameters/summary/quarter_turn_zero_force/barrier_split/local_area_muR0sq',
    'stages/potentials/parameters/summary/quarter_turn_zero_force/barrier_split/total_muR0sq',
    'stages/potentials/parameters/summary/rest/edge_max_over_min',
    'stages/potentials/parameters/summary/rest/edge_max_um',
    'stages/potentials/parameters/summary/rest/edge_mean_um',
    'stages/potentials/parameters/summary/rest/edge_min_um',
    'stages/potentials/parameters/summary/rest/edge_rel_std',
    'stages/potentials/parameters/summary/rest/free_energy_pNum',
    'stages/potentials/parameters/summary/rest/mean_angle_deg',
    'stages/potentials/parameters/summary/rest/n_edges',
    'stages/potentials/parameters/summary/rest/n_faces',
    'stages/potentials/parameters/summary/rest/n_obtuse',
    'stages/potentials/parameters/summary/rest/rest_elastic_energy_pNum',
    'stages/potentials/parameters/summary/rest/rest_max_bond_strain',
    'stages/potentials/parameters/summary/rest/rest_max_residual_force_pN',
    'stages/transitions/uncertainty_tb',
    'stages/transitions/uncertainty_tt',
    'stages/trajectory_calibrated/runs/run_0/t_seconds',
]


@pytest.mark.parametrize("path", DESCRIBED)
def test_key_has_a_description_in_its_place(path):
    *groups, key = path.split("/")
    unit, long_name = describe(key, groups)
    assert long_name and long_name.strip(), path


def test_polynomial_coefficients_say_their_power():
    for k in range(5):
        assert describe(f"a^{k}", ("fits", "F1", "coefficients"))[1] == f"coefficient of alpha13^{k} of the fit"


def test_a_statistic_names_its_group_not_a_list_index():
    assert describe("median", ("summary", "holding_forces_pN"))[1] == "median of holding_forces_pN"
    assert describe("median", ("tank_treading", "0", "f_over_shear_rate"))[1] == "median of f_over_shear_rate"
    assert describe("max", ("tank_treading", "0"))[1] == "largest value of tank_treading"
