"""The vendored Butcher tableaus (reduced_model.tableaus, issue 13): the Runge–Kutta order
conditions of every rooted tree up to each method's order hold, and fail one order above
(so the check can fail); the embedded estimators have their stated orders; and, where
SciPy's private tables can still be imported, the vendored values are SciPy's exactly.

The order conditions (Hairer, Nørsett & Wanner, Solving ODEs I, section II.2): for every
rooted tree t with |t| ≤ p, Σ_i b_i Φ_i(t) = 1/γ(t), where for t = [t_1, …, t_m]
Φ(t) = Π_k (A Φ(t_k)) componentwise (Φ(•) = 1) and γ(t) = |t| Π_k γ(t_k). The bushy trees
give Σ b_i c_i^(k−1) = 1/k; the row sums c_i = Σ_j a_ij are checked separately.
"""
import importlib
from functools import lru_cache
from itertools import combinations_with_replacement

import numpy as np
import pytest

from reduced_model import tableaus as T


@lru_cache(maxsize=None)
def trees(order: int) -> tuple:
    """All rooted trees with ``order`` vertices, each a sorted tuple of its subtrees."""
    if order == 1:
        return ((),)
    out = set()
    for parts in partitions(order - 1):
        pools = [trees(k) for k in parts]
        for choice in _choices(pools):
            out.add(tuple(sorted(choice)))
    return tuple(sorted(out))


def _choices(pools):
    if not pools:
        yield ()
        return
    # group equal sizes so that a multiset of subtrees is produced once
    first, rest = pools[0], pools[1:]
    same = 1
    while same <= len(rest) and rest[same - 1] is first:
        same += 1
    for combo in combinations_with_replacement(first, same):
        for tail in _choices(rest[same - 1:]):
            yield combo + tail


def partitions(n, largest=None):
    largest = n if largest is None else largest
    if n == 0:
        yield ()
        return
    for k in range(min(n, largest), 0, -1):
        for rest in partitions(n - k, k):
            yield (k,) + rest


def gamma(tree) -> int:
    g = size(tree)
    for sub in tree:
        g *= gamma(sub)
    return g


def size(tree) -> int:
    return 1 + sum(size(sub) for sub in tree)


def phi(tree, a):
    out = np.ones(a.shape[0])
    for sub in tree:
        out = out * (a @ phi(sub, a))
    return out


def order_residuals(a, b, order):
    """max |Σ b_i Φ_i(t) − 1/γ(t)| over the trees of each order 1..order."""
    return [max(abs(b @ phi(t, a) - 1.0 / gamma(t)) for t in trees(k)) for k in range(1, order + 1)]


def test_tree_counts():
    """The number of rooted trees of order 1..8 (OEIS A000081): the enumeration is complete."""
    assert [len(trees(k)) for k in range(1, 9)] == [1, 1, 2, 4, 9, 20, 48, 115]


def _fsal(a, b):
    """The tableau extended by the stage at the new point (row b, c = 1): the stage every
    error estimate E uses last."""
    s = a.shape[0]
    ext = np.zeros((s + 1, s + 1))
    ext[:s, :s] = a
    ext[s, :s] = b
    return ext


DP54_A = np.zeros((T.DP54_N_STAGES, T.DP54_N_STAGES))
DP54_A[:, :T.DP54_N_STAGES - 1] = T.DP54_A
S853 = T.DOP853_N_STAGES
DOP853_A = T.DOP853_A[:S853, :S853]
# (name, A, weights, order, tolerance of the conditions up to that order)
METHODS = [
    ("dopri5", DP54_A, T.DP54_B, T.DP54_ORDER),
    ("dopri5 embedded", _fsal(DP54_A, T.DP54_B), np.append(T.DP54_B, 0.0) - T.DP54_E, T.DP54_ERROR_ORDER),
    ("dop853", DOP853_A, T.DOP853_B, T.DOP853_ORDER),
    ("dop853 embedded 5", _fsal(DOP853_A, T.DOP853_B), np.append(T.DOP853_B, 0.0) - T.DOP853_E5, 5),
    ("dop853 embedded 3", _fsal(DOP853_A, T.DOP853_B), np.append(T.DOP853_B, 0.0) - T.DOP853_E3, 3),
]


@pytest.mark.parametrize("name,a,b,order", METHODS, ids=[m[0] for m in METHODS])
def test_order_conditions(name, a, b, order):
    """Every condition up to the stated order holds to round-off (the coefficients are
    30-digit decimals rounded to doubles; sums of terms up to ~50 in size: 1e-12 is
    ~100 ulp of them), and some condition of the next order fails by far more."""
    res = order_residuals(a, b, order + 1)
    assert max(res[:order]) < 1e-12, (name, res)
    assert res[order] > 1e-6, (name, res)


@pytest.mark.parametrize("a,c", [(DP54_A, T.DP54_C), (T.DOP853_A, T.DOP853_C)],
                         ids=["dopri5", "dop853 (all 16 stages)"])
def test_row_sums_are_the_nodes(a, c):
    """c_i = Σ_j a_ij for every stage, the dense-output stages of DOP853 included."""
    assert np.max(np.abs(a.sum(axis=1) - c)) < 1e-14


def test_bushy_conditions_spelled_out():
    """The first conditions written out (Σ b = 1, Σ b c = 1/2, Σ b c² = 1/3, Σ b c³ = 1/4)."""
    for a, b, c in ((DP54_A, T.DP54_B, T.DP54_C), (DOP853_A, T.DOP853_B, T.DOP853_C[:S853])):
        for k in range(1, 5):
            assert abs(b @ c ** (k - 1) - 1.0 / k) < 1e-14


def test_a_wrong_coefficient_is_caught():
    """The order check is not vacuous: one DOP853 coefficient off by 1e-9 breaks order 8."""
    a = DOP853_A.copy()
    a[8, 5] += 1e-9
    assert max(order_residuals(a, T.DOP853_B, 8)) > 1e-11


def _scipy(module):
    try:
        return importlib.import_module(module)
    except ImportError:
        return None


@pytest.mark.skipif(_scipy("scipy.integrate._ivp.dop853_coefficients") is None,
                    reason="scipy's private DOP853 table is not importable")
def test_dop853_equals_scipys():
    ref = _scipy("scipy.integrate._ivp.dop853_coefficients")
    assert T.DOP853_N_STAGES == ref.N_STAGES and T.DOP853_N_STAGES_EXTENDED == ref.N_STAGES_EXTENDED
    for name in ("A", "B", "C", "E3", "E5", "D"):
        np.testing.assert_array_equal(getattr(T, f"DOP853_{name}"), getattr(ref, name), err_msg=name)


@pytest.mark.skipif(_scipy("scipy.integrate._ivp.rk") is None,
                    reason="scipy's private RK45 class is not importable")
def test_dopri5_equals_scipys():
    ref = _scipy("scipy.integrate._ivp.rk").RK45
    assert (T.DP54_N_STAGES, T.DP54_ORDER, T.DP54_ERROR_ORDER) == (ref.n_stages, ref.order,
                                                                  ref.error_estimator_order)
    for name in ("A", "B", "C", "E"):
        np.testing.assert_array_equal(getattr(T, f"DP54_{name}"), getattr(ref, name), err_msg=name)
