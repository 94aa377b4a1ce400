"""Chebyshev interpolants of a smooth function of a few parameters, known at Chebyshev–
Lobatto nodes of a box and evaluated anywhere in it (the surrogate of the transition
searches of a population, :mod:`pipeline.experiments.population`).

- :class:`TensorChebyshev`: the tensor product. Along each dimension the n nodes are
  x_k = cos(πk/(n−1)) mapped onto [lo, hi]; the interpolant is the polynomial of degree
  n−1 through them (barycentric Lagrange formula, stable at any n). Lobatto nodes are
  nested: n → 2n − 1 keeps every node, so a refinement reuses every value computed. A
  node is named by the fractions k/(n−1) of its dimensions, which stay the same under
  refinement (:meth:`TensorChebyshev.keys`).
- :class:`SparseChebyshev`: a Smolyak sparse grid (combination technique) of such
  tensor grids, levels 0, 1, 2, 3 ↔ 1, 3, 5, 9 nodes. With the largest level a_k in
  dimension k it holds the level multi-indices i with Σ i_k/a_k ≤ 1: at a = (2, 2, 2)
  25 nodes reach the accuracy of 5 nodes along each axis (where the dimensions do not
  interact strongly), where the tensor grid needs 125.

The size of a dimension's highest Chebyshev coefficient (:meth:`TensorChebyshev.tail`)
estimates the interpolation error along it: refine the dimension where it is largest.
"""
from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np


def lobatto_fractions(n: int) -> list[Fraction]:
    """The positions k/(n−1) of n Chebyshev–Lobatto nodes (node = cos(π k/(n−1))), ordered
    so that the nodes increase; n = 1 gives the middle (1/2: node 0)."""
    if int(n) < 1:
        raise ValueError(f"nodes per dimension must be >= 1; got {n}")
    if n == 1:
        return [Fraction(1, 2)]
    return [Fraction(n - 1 - k, n - 1) for k in range(n)]


def node_of(fraction: Fraction) -> float:
    """The node cos(π·fraction) in [−1, 1] (0 exactly in the middle)."""
    return 0.0 if fraction == Fraction(1, 2) else math.cos(math.pi * float(fraction))


def barycentric_matrix(nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
    """L[i, k] = ℓ_k(x_i), the Lagrange basis of ``nodes`` at the points ``x`` (rows sum
    to 1; exactly the unit vector at a node)."""
    nodes = np.asarray(nodes, dtype=float)
    x = np.asarray(x, dtype=float).ravel()
    n = nodes.size
    if n == 1:
        return np.ones((x.size, 1))
    w = np.array([1.0 / np.prod([nodes[k] - nodes[j] for j in range(n) if j != k]) for k in range(n)])
    diff = x[:, None] - nodes[None, :]
    exact = diff == 0.0
    diff[exact] = 1.0
    terms = w[None, :] / diff
    out = terms / terms.sum(axis=1, keepdims=True)
    rows = exact.any(axis=1)
    out[rows] = exact[rows].astype(float)
    return out


class TensorChebyshev:
    """The interpolant's grid: per dimension its bounds (lo, hi) and node count."""

    def __init__(self, lo, hi, counts):
        self.lo = np.asarray(lo, dtype=float).ravel()
        self.hi = np.asarray(hi, dtype=float).ravel()
        self.counts = [int(c) for c in counts]
        if not (self.lo.size == self.hi.size == len(self.counts)):
            raise ValueError("lo, hi and counts need one entry per dimension")
        if np.any(self.hi < self.lo):
            raise ValueError(f"every dimension needs lo <= hi; got lo={self.lo}, hi={self.hi}")

    @property
    def dims(self) -> int:
        return len(self.counts)

    @property
    def size(self) -> int:
        return int(np.prod(self.counts)) if self.counts else 1

    def _map(self, d: int, node: float) -> float:
        return 0.5 * (self.lo[d] + self.hi[d]) + 0.5 * (self.hi[d] - self.lo[d]) * node

    def nodes(self, d: int) -> np.ndarray:
        """The node coordinates of dimension d (increasing)."""
        return np.array([self._map(d, node_of(f)) for f in lobatto_fractions(self.counts[d])])

    def keys(self) -> list[tuple]:
        """Every node's key (its fractions), in C order of the grid."""
        return list(itertools.product(*(lobatto_fractions(c) for c in self.counts)))

    def point(self, key) -> np.ndarray:
        """The coordinates of the node ``key``."""
        return np.array([self._map(d, node_of(f)) for d, f in enumerate(key)])

    def refined(self, d: int) -> "TensorChebyshev":
        """The grid with dimension d refined n → 2n − 1 (1 → 3), keeping every node."""
        counts = list(self.counts)
        counts[d] = 3 if counts[d] == 1 else 2 * counts[d] - 1
        return TensorChebyshev(self.lo, self.hi, counts)

    def grid_values(self, values: dict) -> np.ndarray:
        """The values of the nodes (a dict key → value) as an array of shape ``counts``."""
        return np.array([values[k] for k in self.keys()], dtype=float).reshape(self.counts)

    def __call__(self, grid: np.ndarray, x) -> np.ndarray:
        """The interpolant of the node values ``grid`` (shape ``counts``) at the points x
        (m, dims); NaN where a node value is NaN."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.shape[1] != self.dims:
            raise ValueError(f"points need {self.dims} coordinates; got shape {x.shape}")
        t = np.broadcast_to(np.asarray(grid, dtype=float), (x.shape[0],) + tuple(self.counts))
        for d in range(self.dims):
            L = barycentric_matrix(self.nodes(d), x[:, d])
            t = np.einsum("sk,sk...->s...", L, t)
        return np.asarray(t, dtype=float).reshape(x.shape[0])

    def tail(self, grid: np.ndarray) -> list[float]:
        """Per dimension, the largest |highest Chebyshev coefficient| along it (over the
        other dimensions' nodes): the size of the last term the nodes resolve, an estimate
        of the interpolation error along that dimension (0 for one node)."""
        grid = np.asarray(grid, dtype=float)
        out = []
        for d, n in enumerate(self.counts):
            if n == 1:
                out.append(0.0)
                continue
            # values at cos(πk/(n−1)), k = 0..n−1 (the grid holds them increasing: reverse)
            f = np.flip(np.moveaxis(grid, d, 0), axis=0)
            k = np.arange(n)
            weights = np.where((k == 0) | (k == n - 1), 0.5, 1.0)
            last = np.cos(math.pi * (n - 1) * k / (n - 1)) * weights
            c = np.tensordot(last, f, axes=(0, 0)) / (n - 1)   # halved end coefficient
            out.append(float(np.nanmax(np.abs(c))) if np.size(c) else 0.0)
        return out


def level_count(level: int) -> int:
    """Nodes of a sparse-grid level: 1, 3, 5, 9, 17, … (nested Lobatto sets)."""
    return 1 if level == 0 else 2 ** int(level) + 1


class SparseChebyshev:
    """The Smolyak combination Σ_i c_i T_i of the tensor interpolants T_i with
    level_count(i_k) nodes, over the downward-closed set {i : Σ_k i_k/a_k ≤ 1} (a_k = 0:
    that dimension at its middle only); c_i = Σ_{z ∈ {0,1}^d, i+z in the set} (−1)^|z|."""

    def __init__(self, lo, hi, max_levels):
        self.lo = np.asarray(lo, dtype=float).ravel()
        self.hi = np.asarray(hi, dtype=float).ravel()
        self.max_levels = [int(a) for a in max_levels]
        index_set = {i for i in itertools.product(*(range(a + 1) for a in self.max_levels))
                     if sum(l / a for l, a in zip(i, self.max_levels) if a) <= 1 + 1e-12}
        self.components = []
        for i in sorted(index_set):
            c = sum((-1) ** sum(z) for z in itertools.product((0, 1), repeat=len(i))
                    if tuple(a + b for a, b in zip(i, z)) in index_set)
            if c:
                self.components.append((c, TensorChebyshev(self.lo, self.hi, [level_count(l) for l in i])))
        seen = {}
        for _, grid in self.components:
            for k in grid.keys():
                seen.setdefault(k, None)
        self._keys = list(seen)

    @property
    def dims(self) -> int:
        return len(self.max_levels)

    @property
    def size(self) -> int:
        return len(self._keys)

    @property
    def counts(self) -> list[int]:
        """Nodes along each axis (through the middle)."""
        return [level_count(a) for a in self.max_levels]

    def keys(self) -> list[tuple]:
        return list(self._keys)

    def point(self, key) -> np.ndarray:
        return self.components[0][1].point(key)

    def refined(self, d: int) -> "SparseChebyshev":
        """One level more in dimension d (its axis 5 → 9 nodes, …)."""
        levels = list(self.max_levels)
        levels[d] += 1
        return SparseChebyshev(self.lo, self.hi, levels)

    def refined_all(self) -> "SparseChebyshev":
        """One level more in every dimension (the Smolyak level + 1)."""
        return SparseChebyshev(self.lo, self.hi, [a + 1 for a in self.max_levels])

    def coarser(self) -> "SparseChebyshev":
        """One level less in every dimension: its nodes are a subset of these, so the
        difference of the two interpolants costs no new value (an error indicator)."""
        return SparseChebyshev(self.lo, self.hi, [max(a - 1, 0) for a in self.max_levels])

    def __call__(self, values: dict, x) -> np.ndarray:
        """The interpolant of the node values (dict key → value) at the points x (m, dims)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        return sum(c * grid(grid.grid_values(values), x) for c, grid in self.components)

    def tail(self, values: dict) -> list[float]:
        """Per dimension, the last Chebyshev coefficient along its axis through the middle."""
        out = []
        for d, a in enumerate(self.max_levels):
            counts = [1] * self.dims
            counts[d] = level_count(a)
            axis = TensorChebyshev(self.lo, self.hi, counts)
            out.append(axis.tail(axis.grid_values(values))[d])
        return out


__all__ = ["TensorChebyshev", "SparseChebyshev", "level_count", "lobatto_fractions", "node_of",
           "barycentric_matrix"]
