"""Monomial bases: all monomials of chosen degrees, and the quadratic basis of LQR.

phi_l(x) = prod_i x_i^{E[l, i]}; dphi_l/dx_i = E[l, i] x_i^{E[l, i]-1} prod_{j != i} x_j^{E[l, j]}.

Order within a degree is graded lexicographic with descending powers of x1, which is the order
of the slides (S0-05): x1^2, x1x2, x2^2, x1^4, x1^3x2, ..., x2^6 for the even 2,4,6 critic
(15 terms for n = 2) and x1, x2, x1^3, x1^2x2, ..., x2^5 for the odd 1,3,5 actor (12 terms).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from itertools import combinations_with_replacement
from typing import Literal

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, as_int, as_symmetric, check_option
from adpkit.bases.base import Basis
from adpkit.errors import InvalidParameterError, ShapeError


def monomial_exponents(n: int, degree: int) -> list[tuple[int, ...]]:
    """Exponent tuples of all monomials of total ``degree`` in ``n`` variables, graded-lex order."""
    out = []
    for combo in combinations_with_replacement(range(n), degree):
        e = [0] * n
        for i in combo:
            e[i] += 1
        out.append(tuple(e))
    return out


#: the largest number of monomials a PolynomialBasis may have (a larger one is surely a typo)
MAX_FEATURES = 100_000


class PolynomialBasis(Basis):
    """All monomials of the given total degrees in ``n`` variables (or explicit exponents).

    Parameters
    ----------
    n_inputs : number of variables n
    degrees : total degrees to include, e.g. ``(2, 4, 6)``
    exponents : optional explicit (L, n) integer exponent table; overrides ``degrees``

    Examples
    --------
    >>> PolynomialBasis(2, (2, 4, 6)).n_features
    15
    >>> PolynomialBasis(2, (1, 3, 5)).n_features
    12
    """

    def __init__(
        self,
        n_inputs: int,
        degrees: Iterable[int] | None = None,
        *,
        exponents: ArrayLike | None = None,
    ) -> None:
        self.n_inputs = as_int("n_inputs", n_inputs, minimum=1)
        if self.n_inputs > MAX_FEATURES:
            raise InvalidParameterError(
                f"n_inputs must be <= MAX_FEATURES = {MAX_FEATURES}, got {str(self.n_inputs):.40}"
            )
        if exponents is not None:
            try:
                E = np.asarray(exponents)
            except ValueError as exc:
                raise ShapeError(f"exponents must be an (L, {self.n_inputs}) integer table, "
                                 f"got a ragged {type(exponents).__name__}") from exc
            if E.ndim != 2 or E.shape[0] == 0 or E.shape[1] != self.n_inputs:
                raise ShapeError(
                    f"exponents must have shape (L, {self.n_inputs}), got {E.shape}"
                )
            if not np.issubdtype(E.dtype, np.integer) or np.any(E < 0):
                raise InvalidParameterError("exponents must be non-negative integers")
            self.degrees = tuple(sorted({int(d) for d in E.sum(axis=1)}))
        else:
            if degrees is None:
                raise InvalidParameterError("give either degrees or exponents")
            if isinstance(degrees, str | bytes) or not isinstance(degrees, Iterable):
                raise InvalidParameterError(
                    f"degrees must be an iterable of integers, got {degrees!r:.60}"
                )
            degs = tuple(as_int("degrees entry", d) for d in degrees)
            if not degs or any(d < 0 for d in degs) or len(set(degs)) != len(degs):
                raise InvalidParameterError(
                    f"degrees must be distinct non-negative integers, got {degrees!r}"
                )
            size = sum(math.comb(self.n_inputs + d - 1, d) for d in degs)
            if size > MAX_FEATURES:
                raise InvalidParameterError(
                    f"degrees {degs!r:.60} in {self.n_inputs} variables give more than "
                    f"MAX_FEATURES = {MAX_FEATURES} monomials"
                )
            self.degrees = degs
            E = np.array([e for d in degs for e in monomial_exponents(self.n_inputs, d)])
        self.exponents = E.astype(np.int64)
        self.exponents.setflags(write=False)
        self.n_features = self.exponents.shape[0]
        self._max_power = int(self.exponents.max()) if self.n_features else 0

    @classmethod
    def even(cls, n_inputs: int, max_degree: int) -> PolynomialBasis:
        """Even orders 2, 4, ..., max_degree (the critic of S0-05 with max_degree = 6)."""
        return cls(n_inputs, range(2, max_degree + 1, 2))

    @classmethod
    def odd(cls, n_inputs: int, max_degree: int) -> PolynomialBasis:
        """Odd orders 1, 3, ..., max_degree (the actor of S0-05 with max_degree = 5)."""
        return cls(n_inputs, range(1, max_degree + 1, 2))

    def _powers(self, x: FloatArray) -> FloatArray:
        """x_i^p for p = 0..max_power, shape (..., n, max_power + 1)."""
        p = np.arange(self._max_power + 1)
        return x[..., :, None] ** p

    def _factors(self, pw: FloatArray) -> FloatArray:
        """x_i^{E[l, i]}, shape (..., L, n)."""
        cols = np.arange(self.n_inputs)
        return pw[..., cols, self.exponents]

    def _features(self, x: FloatArray) -> FloatArray:
        return np.prod(self._factors(self._powers(x)), axis=-1)

    def _jacobian(self, x: FloatArray) -> FloatArray:
        pw = self._powers(x)
        fac = self._factors(pw)  # (..., L, n)
        cols = np.arange(self.n_inputs)
        dfac = self.exponents * pw[..., cols, np.maximum(self.exponents - 1, 0)]
        jac = np.empty(fac.shape, dtype=float)
        for i in range(self.n_inputs):
            others = np.delete(fac, i, axis=-1)
            jac[..., i] = dfac[..., i] * np.prod(others, axis=-1)
        return jac

    @property
    def feature_names(self) -> list[str]:
        names = []
        for e in self.exponents:
            parts = [
                f"x{i + 1}" if p == 1 else f"x{i + 1}^{p}" for i, p in enumerate(e) if p > 0
            ]
            names.append("*".join(parts) if parts else "1")
        return names


class QuadraticBasis(PolynomialBasis):
    """phi(x) = distinct entries of x (x) x, so that V = x^T P x = p^T phi(x) exactly.

    ``order="lex"`` (default): x1^2, x1x2, ..., x1xn, x2^2, ... (upper triangle row by row),
    so that for n = 2 the weights are p = [P11, 2 P12, P22] (S0-02).
    ``order="squares_first"``: x1^2, ..., xn^2, then x1x2, x1x3, ..., as in deck 001 (S1-09a).
    """

    def __init__(
        self, n_inputs: int, order: Literal["lex", "squares_first"] = "lex"
    ) -> None:
        check_option("order", order, ("lex", "squares_first"))
        n = as_int("n_inputs", n_inputs, minimum=1)
        if n * (n + 1) // 2 > MAX_FEATURES:
            raise InvalidParameterError(
                f"QuadraticBasis({str(n):.40}) would have n (n + 1) / 2 > MAX_FEATURES = "
                f"{MAX_FEATURES} features"
            )
        pairs = [(i, j) for i in range(n) for j in range(i, n)]
        if order == "squares_first":
            pairs = [(i, i) for i in range(n)] + [(i, j) for (i, j) in pairs if i != j]
        E = np.zeros((len(pairs), n), dtype=np.int64)
        for l, (i, j) in enumerate(pairs):
            E[l, i] += 1
            E[l, j] += 1
        super().__init__(n, exponents=E)
        self.order = order
        self._pairs: Sequence[tuple[int, int]] = pairs

    def weights_from_P(self, P: ArrayLike) -> FloatArray:
        """p with p^T phi(x) = x^T P x (off-diagonal weights are 2 P_ij)."""
        P = as_symmetric("P", P, self.n_inputs)
        return np.array([P[i, j] if i == j else 2.0 * P[i, j] for i, j in self._pairs])

    def P_from_weights(self, p: ArrayLike) -> FloatArray:
        """Symmetric P with x^T P x = p^T phi(x); inverse of :meth:`weights_from_P`."""
        p = as_float_array("p", p, finite=False)
        if p.ndim == 0 or p.shape[-1] != self.n_features:
            raise ShapeError(f"p must have shape (..., {self.n_features}), got {p.shape}")
        n = self.n_inputs
        P = np.zeros(p.shape[:-1] + (n, n))
        for l, (i, j) in enumerate(self._pairs):
            if i == j:
                P[..., i, i] = p[..., l]
            else:
                P[..., i, j] = P[..., j, i] = 0.5 * p[..., l]
        return P
