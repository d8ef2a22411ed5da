"""Taylor models with a remainder that vanishes at the origin: rigorous polynomial enclosures.

A ``TaylorModel`` over n variables z on the box B = [-1, 1]^n is a polynomial
P(z) of degree <= N and a number e >= 0 such that the function f it stands
for satisfies, for every z in B,

    |f(z) - P(z)| <= e m(z)^(N+1),        m(z) = max_i |z_i|  (<= 1 on B).

Unlike an interval remainder, this one is zero at z = 0 and of order N + 1,
so a Lyapunov decrease proved for P near an equilibrium at z = 0 survives the
remainder (``analysis.roa_certificate``). Arithmetic keeps the enclosure:

- a sum adds polynomials and remainders;
- a product multiplies the polynomials, moves every term of degree > N into
  the remainder (|c z^a| <= |c| m^|a| <= |c| m^(N+1) on B) and adds
  sup|P_f| e_g + sup|P_g| e_f + e_f e_g, with sup_B |P| <= sum |c_a|;
- phi(f) for a smooth univariate phi (sin, cos, 1/x, asin, asin'), with
  f = c0 + h and |h| <= H m: the Taylor polynomial of phi at c0 of degree N
  in h (by the products above) and Lagrange's remainder
  sup_{|t - c0| <= H} |phi^(N+1)(t)| / (N+1)! H^(N+1) m^(N+1).

The objects support +, -, *, / and numpy's sin, cos and arcsin on object
arrays, so ``plants.dynamics``' generic functions run on them unchanged.
The argument is one of exact arithmetic: floating-point rounding of the
coefficients (relative 1e-16) is not enclosed.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class MonomialBasis:
    """The monomials of degree <= degree in n variables, and their product table.

    Attributes
    ----------
    n : int
        Number of variables, >= 1.
    degree : int
        The models' polynomial degree N, >= 1.
    """

    n: int
    degree: int

    @cached_property
    def exponents(self) -> np.ndarray:
        """(K, n) int exponents, graded: degree 0 first."""
        rows = [
            e
            for d in range(self.degree + 1)
            for e in itertools.product(range(d + 1), repeat=self.n)
            if sum(e) == d
        ]
        return np.array(rows, dtype=int)

    @cached_property
    def degrees(self) -> np.ndarray:
        """(K,) total degree of each monomial."""
        return self.exponents.sum(axis=1)

    @cached_property
    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        index = {tuple(e): k for k, e in enumerate(self.exponents)}
        left, right, target, over_left, over_right = [], [], [], [], []
        for i, ei in enumerate(self.exponents):
            for j, ej in enumerate(self.exponents):
                k = index.get(tuple(ei + ej))
                if k is None:
                    over_left.append(i)
                    over_right.append(j)
                else:
                    left.append(i)
                    right.append(j)
                    target.append(k)
        as_int = [np.array(a, dtype=int) for a in (left, right, target, over_left, over_right)]
        return tuple(as_int)

    def variable(self, i: int) -> np.ndarray:
        """Coefficients of z_i.

        Parameters
        ----------
        i : int
            The variable's index.
        """
        c = np.zeros(len(self.exponents))
        e = np.zeros(self.n, dtype=int)
        e[i] = 1
        c[np.flatnonzero((self.exponents == e).all(axis=1))[0]] = 1.0
        return c

    def multiply(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
        """(c, excess): c the product's terms of degree <= N, excess the summed |coefficients| above.

        Parameters
        ----------
        a, b : arrays (K,)
            The factors' coefficients.
        """
        left, right, target, over_left, over_right = self._tables
        c = np.zeros(len(a))
        np.add.at(c, target, a[left] * b[right])
        excess = float(np.abs(a[over_left] * b[over_right]).sum())
        return c, excess


class TaylorModel:
    """A polynomial enclosure P + e m^(N+1) on [-1, 1]^n (module docstring).

    Parameters
    ----------
    basis : MonomialBasis
        The variables and the degree N.
    coefficients : array (K,)
        P's coefficients in the basis' order.
    remainder : float
        e >= 0.
    """

    def __init__(self, basis: MonomialBasis, coefficients: np.ndarray, remainder: float = 0.0):
        self.basis = basis
        self.c = np.asarray(coefficients, dtype=float)
        self.e = float(remainder)

    # -- construction and bounds
    @classmethod
    def constant(cls, basis: MonomialBasis, value: float) -> TaylorModel:
        """The constant ``value``."""
        c = np.zeros(len(basis.exponents))
        c[0] = value
        return cls(basis, c)

    @classmethod
    def variable(cls, basis: MonomialBasis, i: int, scale: float = 1.0, offset: float = 0.0) -> TaylorModel:
        """offset + scale z_i (exact).

        Parameters
        ----------
        basis : MonomialBasis
            The variables.
        i : int
            The variable's index.
        scale : float
            Its coefficient.
        offset : float
            The constant.
        """
        return cls(basis, offset * np.eye(len(basis.exponents))[0] + scale * basis.variable(i))

    @property
    def value(self) -> float:
        """P(0) = f(0)."""
        return float(self.c[0])

    def slope_bound(self) -> float:
        """H with |f(z) - f(0)| <= H m(z) on B."""
        return float(np.abs(self.c[1:]).sum()) + self.e

    def sup(self) -> float:
        """An upper bound of |f| on B."""
        return abs(self.value) + self.slope_bound()

    def linear(self) -> np.ndarray:
        """(n,) the gradient of P at 0."""
        return np.array([self.c[np.flatnonzero(self.basis.variable(i))[0]] for i in range(self.basis.n)])

    def range_on(self, radius: float) -> tuple[float, float]:
        """Bounds of f on {m(z) <= radius} (radius <= 1), from the terms' degrees."""
        r = radius ** self.basis.degrees[1:]
        spread = float((np.abs(self.c[1:]) * r).sum()) + self.e * radius ** (self.basis.degree + 1)
        return self.value - spread, self.value + spread

    # -- arithmetic
    def _lift(self, other: object) -> TaylorModel:
        if isinstance(other, TaylorModel):
            return other
        return TaylorModel.constant(self.basis, float(other))

    def __add__(self, other: object) -> TaylorModel:
        o = self._lift(other)
        return TaylorModel(self.basis, self.c + o.c, self.e + o.e)

    __radd__ = __add__

    def __neg__(self) -> TaylorModel:
        return TaylorModel(self.basis, -self.c, self.e)

    def __sub__(self, other: object) -> TaylorModel:
        return self + (-self._lift(other))

    def __rsub__(self, other: object) -> TaylorModel:
        return self._lift(other) - self

    def __mul__(self, other: object) -> TaylorModel:
        if not isinstance(other, TaylorModel):
            k = float(other)
            return TaylorModel(self.basis, k * self.c, abs(k) * self.e)
        c, excess = self.basis.multiply(self.c, other.c)
        cross = self.sup_poly() * other.e + other.sup_poly() * self.e + self.e * other.e
        return TaylorModel(self.basis, c, excess + cross)

    __rmul__ = __mul__

    def sup_poly(self) -> float:
        """sum |c_a| >= sup_B |P|."""
        return float(np.abs(self.c).sum())

    def __truediv__(self, other: object) -> TaylorModel:
        if not isinstance(other, TaylorModel):
            return self * (1.0 / float(other))
        return self * other.reciprocal()

    def __rtruediv__(self, other: object) -> TaylorModel:
        return self._lift(other) * self.reciprocal()

    def __pow__(self, k: int) -> TaylorModel:
        if not isinstance(k, int) or k < 0:
            raise ValueError(f"TaylorModel ** {k!r}: only non-negative integer powers")
        out = TaylorModel.constant(self.basis, 1.0)
        for _ in range(k):
            out = out * self
        return out

    # -- univariate functions
    def compose(
        self, derivatives: Callable[[float], Sequence[float]], top: Callable[[float, float], float]
    ) -> TaylorModel:
        """phi(f): ``derivatives(c0)`` the values phi^(k)(c0), k = 0..N; ``top(lo, hi)`` a bound of
        |phi^(N+1)| on [lo, hi]."""
        n = self.basis.degree
        c0, big_h = self.value, self.slope_bound()
        h = TaylorModel(self.basis, np.concatenate([[0.0], self.c[1:]]), self.e)
        d = derivatives(c0)
        out = TaylorModel.constant(self.basis, d[0])
        power = TaylorModel.constant(self.basis, 1.0)
        for k in range(1, n + 1):
            power = power * h
            out = out + power * (d[k] / math.factorial(k))
        lagrange = top(c0 - big_h, c0 + big_h) / math.factorial(n + 1) * big_h ** (n + 1)
        return TaylorModel(self.basis, out.c, out.e + lagrange)

    def sin(self) -> TaylorModel:
        """sin(f), Lagrange's remainder with |sin^(N+1)| <= 1."""
        n = self.basis.degree
        return self.compose(lambda x: [math.sin(x + k * math.pi / 2) for k in range(n + 1)], _unit)

    def cos(self) -> TaylorModel:
        """cos(f), Lagrange's remainder with |cos^(N+1)| <= 1."""
        n = self.basis.degree
        return self.compose(lambda x: [math.cos(x + k * math.pi / 2) for k in range(n + 1)], _unit)

    def reciprocal(self) -> TaylorModel:
        """1 / f; refuses a range of f that contains 0."""
        n = self.basis.degree

        def top(lo: float, hi: float) -> float:
            if lo <= 0.0 <= hi:
                raise ValueError(f"TaylorModel.reciprocal: the range [{lo:.3g}, {hi:.3g}] contains 0")
            least = min(abs(lo), abs(hi))
            return math.factorial(n + 1) / least ** (n + 2)

        return self.compose(
            lambda x: [(-1) ** k * math.factorial(k) / x ** (k + 1) for k in range(n + 1)], top
        )

    def arcsin(self) -> TaylorModel:
        """asin(f); refuses a range of f that leaves (-1, 1)."""
        n = self.basis.degree
        return self.compose(
            lambda x: [math.asin(x)] + [asin_derivative(k, x) for k in range(1, n + 1)],
            lambda lo, hi: _asin_top(n + 1, lo, hi),
        )

    def asin_prime(self) -> TaylorModel:
        """(1 - f^2)^(-1/2), the derivative of asin at f."""
        n = self.basis.degree
        return self.compose(
            lambda x: [asin_derivative(k + 1, x) for k in range(n + 1)],
            lambda lo, hi: _asin_top(n + 2, lo, hi),
        )


def _unit(lo: float, hi: float) -> float:
    return 1.0


#: The k-th derivative of asin is p_k(x) (1 - x^2)^(1/2 - k), p_k these polynomials (ascending powers).
_ASIN_NUMERATORS = {
    1: (1.0,),
    2: (0.0, 1.0),
    3: (1.0, 0.0, 2.0),
    4: (0.0, 9.0, 0.0, 6.0),
    5: (9.0, 0.0, 72.0, 0.0, 24.0),
}


def asin_derivative(k: int, x: float) -> float:
    """The k-th derivative of asin at x, 1 <= k <= 5, |x| < 1.

    Parameters
    ----------
    k : int
        The order.
    x : float
        Where.
    """
    p = _ASIN_NUMERATORS[k]
    return sum(a * x**i for i, a in enumerate(p)) * (1.0 - x * x) ** (0.5 - k)


def _asin_top(k: int, lo: float, hi: float) -> float:
    """sup |asin^(k)| on [lo, hi]: every derivative's magnitude grows with |x| (positive series)."""
    far = max(abs(lo), abs(hi))
    if far >= 1.0:
        raise ValueError(f"TaylorModel.arcsin: the range [{lo:.3g}, {hi:.3g}] leaves (-1, 1)")
    return abs(asin_derivative(k, far))


def variables(basis: MonomialBasis, transform: np.ndarray, offsets: Sequence[float]) -> list[TaylorModel]:
    """x_i = offset_i + sum_j T_ij z_j for each coordinate: the physical coordinates on the unit box.

    Parameters
    ----------
    basis : MonomialBasis
        The variables z.
    transform : array (n, n)
        T, the physical coordinates per unit z (a diagonal T scales each coordinate).
    offsets : sequence of float
        The box's centre x(z = 0) (the equilibrium).
    """
    t = np.asarray(transform, dtype=float)
    out = []
    for i, o in enumerate(offsets):
        c = np.zeros(len(basis.exponents))
        c[0] = o
        for j in range(basis.n):
            c += t[i, j] * basis.variable(j)
        out.append(TaylorModel(basis, c))
    return out
