"""Adaptive sampling of regime maps (reduced_model.adaptive): the plan's bookkeeping on
synthetic maps with known boundaries, its cost law, and exact resumption."""
import numpy as np
import pytest

from reduced_model.adaptive import (NOT_COMPUTED, AdaptivePlan, decode_labels, labels_of,
                                    run_adaptive)


def _disc_map(n, radius=0.7, regime_in=0, regime_out=1):
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    inside = x ** 2 + y ** 2 < radius ** 2
    reg = np.where(inside, regime_in, regime_out)
    return labels_of(reg, np.zeros_like(reg), np.zeros_like(reg)).ravel()


@pytest.mark.parametrize("n", [33, 64, 200])
def test_smooth_boundary_is_recovered_exactly(n):
    truth = _disc_map(n)
    lab, inferred, counts = run_adaptive(AdaptivePlan((n, n)), lambda idx: truth[idx])
    assert np.array_equal(lab, truth)
    assert sum(counts) == (~inferred).sum()
    assert sum(counts) < 0.5 * n * n


def test_cost_grows_like_the_boundary_not_the_area():
    # a 2-D map with a 1-D boundary: computed points ∝ n (log–log slope ≈ 1), not n²
    ns = np.array([64, 128, 256, 512])
    cost = []
    for n in ns:
        truth = _disc_map(n)
        _, _, counts = run_adaptive(AdaptivePlan((n, n)), lambda idx: truth[idx])
        cost.append(sum(counts))
    slope = np.polyfit(np.log(ns), np.log(cost), 1)[0]
    assert 0.8 < slope < 1.2, slope


def test_intermittent_and_failed_cells_are_always_refined():
    n = 33
    reg = np.full((n, n), 3)           # intermittent everywhere: nothing may be inferred
    lab = labels_of(reg, np.zeros_like(reg), np.zeros_like(reg)).ravel()
    _, inferred, _ = run_adaptive(AdaptivePlan((n, n)), lambda idx: lab[idx])
    assert not inferred.any()
    reg = np.full((n, n), -1)
    lab = labels_of(reg, np.zeros_like(reg), np.zeros_like(reg)).ravel()
    _, inferred, _ = run_adaptive(AdaptivePlan((n, n)), lambda idx: lab[idx])
    assert not inferred.any()


def test_locked_ratios_are_distinct_labels():
    # two tongues of different p:q meeting along a line must be resolved as a boundary
    n = 65
    x = np.linspace(0, 1, n)[:, None] * np.ones((1, n))
    reg = np.full((n, n), 2)
    p = np.where(x < 0.43, 1, 2)
    q = np.ones_like(p)
    truth = labels_of(reg, p, q).ravel()
    lab, inferred, _ = run_adaptive(AdaptivePlan((n, n)), lambda idx: truth[idx])
    assert np.array_equal(lab, truth)
    r, pp, qq = decode_labels(lab)
    assert np.array_equal(pp.reshape(n, n), p) and np.all(r == 2)


def test_resuming_from_partial_labels_asks_for_the_same_points():
    n = 100
    truth = _disc_map(n, 0.55)
    plan = AdaptivePlan((n, n))
    asked = []
    full, _, _ = run_adaptive(plan, lambda idx: (asked.append(idx.copy()), truth[idx])[1])
    # interrupt after the first two batches: keep their labels, run again
    known = np.full(n * n, NOT_COMPUTED, dtype=np.int64)
    for idx in asked[:2]:
        known[idx] = truth[idx]
    again = []
    resumed, _, _ = run_adaptive(plan, lambda idx: (again.append(idx.copy()), truth[idx])[1], known)
    assert np.array_equal(resumed, full)
    assert np.array_equal(np.sort(np.concatenate(again)), np.sort(np.concatenate(asked[2:])))


def test_one_dimensional_and_degenerate_shapes():
    n = 300
    truth = labels_of((np.arange(n) > 137).astype(int), np.zeros(n, int), np.zeros(n, int))
    lab, inferred, counts = run_adaptive(AdaptivePlan((n,)), lambda idx: truth[idx])
    assert np.array_equal(lab, truth) and sum(counts) < 60
    one = labels_of(np.zeros(1, int), np.zeros(1, int), np.zeros(1, int))
    lab, inferred, _ = run_adaptive(AdaptivePlan((1,)), lambda idx: one[idx])
    assert lab.tolist() == one.tolist() and not inferred.any()
    with pytest.raises(ValueError, match="coarse_points must be >= 2"):
        AdaptivePlan((10, 10), coarse_points=1)


def test_interrupted_adaptive_store_sweep_resumes_to_identical_numbers(tmp_path):
    from pipeline.sweeps.store import SweepStore, run_sweep
    from reduced_model.models import FixedShapeModel
    from reduced_model.simulate import Accuracy
    acc = Accuracy(t_transient=50, t_measure=300, stop_sections=20, settle_tol=1e-9)
    U, E = np.linspace(0.6, 1.0, 9), np.linspace(0.5, 4.0, 9)
    models = [FixedShapeModel((1.0, 0.25, 1.0), u, "F0", e) for u in U for e in E]
    coords = {"U_e": U, "eta_eff": E}
    whole, info = run_sweep(SweepStore(tmp_path / "a.h5", "k", (9, 9), coords), models, acc,
                            adaptive=True, coarse_points=3, chunk_size=4)

    class Stop(Exception):
        pass

    def interrupt(indices, calls=[0]):
        calls[0] += 1
        if calls[0] == 3:
            raise Stop

    store = SweepStore(tmp_path / "b.h5", "k", (9, 9), coords)
    with pytest.raises(Stop):
        run_sweep(store, models, acc, adaptive=True, coarse_points=3, chunk_size=4,
                  on_chunk=interrupt)
    partial = int(store.done_mask().sum())
    assert 0 < partial < info["computed"]
    resumed, info2 = run_sweep(SweepStore(tmp_path / "b.h5", "k", (9, 9), coords), models, acc,
                               adaptive=True, coarse_points=3, chunk_size=4)
    assert info2["already_done"] == partial
    assert info2["already_done"] + info2["computed"] == info["computed"]
    assert resumed.same_as(whole)
