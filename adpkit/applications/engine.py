r"""Lean spark-ignition engine: the Daw et al. cyclic-dispersion model (seed-spec S0-08, S0-09).

C. S. Daw, C. E. A. Finney, J. B. Green, M. B. Kennel, J. F. Thomas, F. T. Connolly, "A simple
model for cyclic variations in a spark-ignition engine," SAE 962086, 1996, in the form used by
S. Jagannathan & P. He, IEEE TNN 19(12):2073-2087, 2008 and Vance et al., IEEE TCST 16(2), 2008.

State (before the k-th burn): x1 total air mass, x2 total fuel mass in the cylinder; input u:
fuel perturbation; output: heat release y (in fuel-mass units; multiply by the fuel's heating
value for joules). Nonstrict-feedback form, x_{k+1} = f(x_k) + g u_k + d_k, g = [0, 1]^T::

    x1(k+1) = AF + F x1(k) - R F CE(k) x2(k) + d1(k)
    x2(k+1) = (1 - CE(k)) F x2(k) + MF + u(k) + d2(k)
    y(k)    = x2(k) CE(k)
    CE(k)   = CE_max / (1 + 100^{-(phi(k) - phi_m)/(phi_u - phi_l)}),   phi(k) = R x2(k)/x1(k)

CE rises from CE_max/11 = 9.1 % at phi_l to 10/11 = 90.9 % at phi_u (phi_m the midpoint).

Parameters (R = 14.6, CE_max = 1, phi_m = 0.665, phi_u = 0.685, phi_l = 0.645, F = 0.14) are
literature values that the spec marks UNVERIFIED. AF is normalized to 1 and MF = phi0 AF / R sets
the nominal fresh equivalence ratio phi0 (AF, MF UNKNOWN). The noise d is UNKNOWN; the default (not
in the source) is Daw's mechanism: the fresh air and fuel of each cycle are AF (1 + s_AF xi1),
MF (1 + s_MF xi2), xi ~ N(0, 1), s_AF = s_MF = 1 %, so d1 = AF s_AF xi1, d2 = MF s_MF xi2.

The deterministic map has a stable fixed point for every phi0 (spec lesson, tested): cyclic
dispersion appears only with noise, and its COV sigma_y / mu_y grows as phi0 leans out.

EGR variant (S0-09): the EGR model equations are UNKNOWN; :func:`egr_engine` is a RECONSTRUCTION
on the Daw map (see its docstring).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from adpkit._linalg import as_generator
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis, check_positive
from adpkit.errors import DivergenceError, InvalidParameterError
from adpkit.systems.base import DiscreteTimeSystem

#: a policy u(k) = policy(y_k, k) of the measured heat release (batched: y (B,) -> u (B,))
EnginePolicy = Callable[[FloatArray, int], FloatArray]


@dataclass(frozen=True)
class DawEngine(DiscreteTimeSystem):
    """Daw cyclic-dispersion model of a lean SI engine (module docstring for the equations).

    Attributes
    ----------
    phi0 : nominal fresh equivalence ratio, MF = phi0 AF / R (slides: 0.76-0.77 lean; UNKNOWN
        which phi the slides mean: here the fresh-charge ratio)
    R : stoichiometric air-fuel ratio (14.6, UNVERIFIED)
    CE_max : maximum combustion efficiency (1, UNVERIFIED)
    phi_m, phi_u, phi_l : CE curve midpoint, upper and lower limits (0.665, 0.685, 0.645)
    F : residual gas fraction (0.14, UNVERIFIED)
    AF : fresh air mass per cycle (normalized to 1; UNKNOWN)
    noise_AF, noise_MF : relative std of the fresh air and fuel per cycle (1 %: not in the source)
    """

    phi0: float = 0.77
    R: float = 14.6
    CE_max: float = 1.0
    phi_m: float = 0.665
    phi_u: float = 0.685
    phi_l: float = 0.645
    F: float = 0.14
    AF: float = 1.0
    noise_AF: float = 0.01
    noise_MF: float = 0.01

    n_states = 2
    n_inputs = 1

    def __post_init__(self) -> None:
        for name in ("R", "CE_max", "phi_m", "phi_u", "phi_l", "AF"):
            check_positive(name, getattr(self, name))
        check_positive("noise_AF", self.noise_AF, allow_zero=True)
        check_positive("noise_MF", self.noise_MF, allow_zero=True)
        if not 0.0 < float(self.phi0) <= 2.0:
            raise InvalidParameterError(f"phi0 must lie in (0, 2], got {self.phi0!r}")
        if not 0.0 <= float(self.F) < 1.0:
            raise InvalidParameterError(f"F (residual fraction) must lie in [0, 1), got {self.F!r}")
        if not self.CE_max <= 1.0:
            raise InvalidParameterError(f"CE_max must lie in (0, 1], got {self.CE_max!r}")
        if not self.phi_l < self.phi_m < self.phi_u:
            raise InvalidParameterError(
                f"need phi_l < phi_m < phi_u, got {self.phi_l}, {self.phi_m}, {self.phi_u}")

    @property
    def MF(self) -> float:
        """Fresh fuel mass per cycle, MF = phi0 AF / R."""
        return self.phi0 * self.AF / self.R

    # ---- combustion --------------------------------------------------------------------
    def combustion_efficiency(self, phi: ArrayLike) -> FloatArray:
        """CE(phi) = CE_max / (1 + 100^{-(phi - phi_m)/(phi_u - phi_l)}), batched."""
        phi = np.asarray(phi, dtype=float)
        z = -(phi - self.phi_m) / (self.phi_u - self.phi_l) * math.log(100.0)
        return self.CE_max / (1.0 + np.exp(np.clip(z, -700.0, 700.0)))

    def combustion_efficiency_derivative(self, phi: ArrayLike) -> FloatArray:
        """dCE/dphi = CE (1 - CE/CE_max) ln(100)/(phi_u - phi_l)."""
        ce = self.combustion_efficiency(phi)
        return ce * (1.0 - ce / self.CE_max) * math.log(100.0) / (self.phi_u - self.phi_l)

    def equivalence_ratio(self, x: ArrayLike) -> FloatArray:
        """phi = R x2 / x1, shape (...,)."""
        x = self._check_x(x)
        return self.R * x[..., 1] / x[..., 0]

    def heat_release(self, x: ArrayLike) -> FloatArray:
        """y = x2 CE(phi), shape (...,)."""
        x = self._check_x(x)
        return x[..., 1] * self.combustion_efficiency(self.R * x[..., 1] / x[..., 0])

    # ---- control-affine form -----------------------------------------------------------
    def f(self, x: FloatArray) -> FloatArray:
        x = self._check_x(x)
        x1, x2 = x[..., 0], x[..., 1]
        ce = self.combustion_efficiency(self.R * x2 / x1)
        return np.stack([self.AF + self.F * x1 - self.R * self.F * ce * x2,
                         (1.0 - ce) * self.F * x2 + self.MF], axis=-1)

    def g(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        check_last_axis("x", x, 2)
        out = np.zeros(x.shape + (1,))
        out[..., 1, 0] = 1.0
        return out

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        """Analytic df/dx (..., 2, 2), with dphi/dx1 = -phi/x1, dphi/dx2 = R/x1."""
        x = self._check_x(x)
        x1, x2 = x[..., 0], x[..., 1]
        phi = self.R * x2 / x1
        ce = self.combustion_efficiency(phi)
        dce = self.combustion_efficiency_derivative(phi)
        dce1, dce2 = -dce * phi / x1, dce * self.R / x1
        RF, F = self.R * self.F, self.F
        J = np.empty(x.shape + (2,))
        J[..., 0, 0] = F - RF * x2 * dce1
        J[..., 0, 1] = -RF * (ce + x2 * dce2)
        J[..., 1, 0] = -F * x2 * dce1
        J[..., 1, 1] = F * (1.0 - ce - x2 * dce2)
        return J

    def _check_x(self, x: ArrayLike) -> FloatArray:
        x = as_float_array("x", x)
        check_last_axis("x", x, 2)
        if np.any(x[..., 0] <= 0.0) or np.any(x[..., 1] < 0.0):
            raise InvalidParameterError(
                "x holds masses: need air x1 > 0 and fuel x2 >= 0; got min x1 = "
                f"{float(np.min(x[..., 0])):.4g}, min x2 = {float(np.min(x[..., 1])):.4g}")
        return x

    # ---- equilibrium and rollouts ------------------------------------------------------
    def fixed_point(self, u: float = 0.0, tol: float = 1e-14, max_iter: int = 100) -> FloatArray:
        """Deterministic fixed point x* = f(x*) + g u (Newton on x - f(x) - g u), shape (2,).

        Starts from the full-burn point (CE = CE_max); raises :class:`DivergenceError` if Newton
        does not converge.
        """
        x2 = (self.MF + u) / (1.0 - (1.0 - self.CE_max) * self.F)
        x = np.array([(self.AF - self.R * self.F * self.CE_max * x2) / (1.0 - self.F), x2])
        if x[0] <= 0:
            x[0] = self.AF
        b = np.array([0.0, u])
        for _ in range(max_iter):
            r = x - self.f(x) - b
            J = np.eye(2) - self.f_jacobian(x)
            dx = np.linalg.solve(J, r)
            step = 1.0
            while np.any((x - step * dx)[0] <= 0) or (x - step * dx)[1] < 0:
                step *= 0.5
            x = x - step * dx
            if np.max(np.abs(dx)) < tol:
                return x
        raise DivergenceError(f"fixed_point: Newton did not converge in {max_iter} iterations "
                              f"(residual {np.max(np.abs(r)):.3g})")

    def sample_noise(self, rng: np.random.Generator | int, shape: tuple[int, ...]) -> FloatArray:
        """d = [AF s_AF xi1, MF s_MF xi2], xi ~ N(0, 1), shape ``shape + (2,)``.

        ``rng`` is a Generator or an int seed.
        """
        xi = as_generator(rng).standard_normal(shape + (2,))
        return xi * np.array([self.AF * self.noise_AF, self.MF * self.noise_MF])

    def rollout(
        self,
        x0: ArrayLike,
        n_steps: int,
        rng: np.random.Generator | int | None = None,
        *,
        noise: ArrayLike | None = None,
        policy: EnginePolicy | None = None,
    ) -> EngineRollout:
        """Batched stochastic rollout of x(k+1) = f(x(k)) + g u(k) + d(k).

        Parameters
        ----------
        x0 : (2,) or (B, 2) initial masses
        n_steps : number of cycles T
        rng : draws d (:meth:`sample_noise`) when ``noise`` is not given (a Generator or an
            int seed; one of ``rng`` and ``noise`` is required)
        noise : optional (T, 2) or (T, B, 2) disturbances d(k) (e.g. the same noise for two runs)
        policy : u(k) = policy(y(k), k) from the measured heat release y(k) of burn k (default 0)

        Returns
        -------
        EngineRollout with states (T+1, [B,] 2), inputs (T, [B]) and heat release y (T, [B]).
        """
        x = self._check_x(x0)
        single = x.ndim == 1
        X = x[None, :] if single else x
        if X.ndim != 2:
            raise InvalidParameterError(f"x0 must have shape (2,) or (B, 2), got {x.shape}")
        T, B = int(n_steps), X.shape[0]
        if T < 1:
            raise InvalidParameterError(f"n_steps must be >= 1, got {n_steps!r}")
        if noise is None:
            if rng is None:
                raise InvalidParameterError(
                    "rollout needs rng (a Generator or an int seed) to draw the noise, or the "
                    "noise itself; nothing is seeded silently")
            d = self.sample_noise(rng, (T, B))
        else:
            d = as_float_array("noise", noise)
            d = d[:, None, :] if d.ndim == 2 else d
            if d.shape != (T, B, 2):
                raise InvalidParameterError(f"noise must have shape ({T}, [{B},] 2), got "
                                            f"{np.shape(noise)}")
        states = np.empty((T + 1, B, 2))
        states[0] = X
        y = np.empty((T, B))
        u = np.zeros((T, B))
        for k in range(T):
            xk = states[k]
            x1, x2 = xk[:, 0], xk[:, 1]
            ce = self.combustion_efficiency(self.R * x2 / x1)
            y[k] = x2 * ce
            if policy is not None:
                u[k] = np.broadcast_to(np.asarray(policy(y[k], k), dtype=float), (B,))
            nxt = np.stack([self.AF + self.F * x1 - self.R * self.F * y[k],
                            self.F * (x2 - y[k]) + self.MF + u[k]], axis=-1) + d[k]
            if not np.all(np.isfinite(nxt)) or np.any(nxt[:, 0] <= 0) or np.any(nxt[:, 1] < 0):
                raise DivergenceError(f"engine rollout left the physical region (x1 <= 0 or "
                                      f"x2 < 0 or non-finite) at cycle {k + 1}")
            states[k + 1] = nxt
        if single:
            return EngineRollout(states[:, 0], u[:, 0], y[:, 0])
        return EngineRollout(states, u, y)


@dataclass(frozen=True)
class EngineRollout:
    """Rollout of :meth:`DawEngine.rollout`: states (T+1, [B,] 2), inputs u (T, [B]), heat
    release y (T, [B]) (y[k] of the burn of cycle k)."""

    states: FloatArray
    inputs: FloatArray
    heat_release: FloatArray

    def cov(self, discard: int = 0) -> FloatArray:
        """COV of heat release sigma_y / mu_y over cycles ``discard:`` (per batch member)."""
        return coefficient_of_variation(self.heat_release[discard:], axis=0)


def coefficient_of_variation(y: ArrayLike, axis: int = 0) -> FloatArray:
    """COV = std(y) / mean(y) along ``axis`` (population std, ddof = 0)."""
    y = as_float_array("y", y)
    mu = np.mean(y, axis=axis)
    if np.any(mu <= 0):
        raise InvalidParameterError("COV needs a positive mean heat release")
    return np.std(y, axis=axis) / mu


def egr_engine(base: DawEngine, egr_fraction: float, phi_shift: float = 1.75) -> DawEngine:
    """EGR variant of the Daw model (S0-09): a RECONSTRUCTION, the source's equations are UNKNOWN.

    A fraction E of each cycle's exhaust is recirculated. Built on the Daw map with three
    assumptions (none in the source):

    * the gas carried into cycle k+1 is the residual F plus the recirculated share E (1 - F) of
      the expelled gas, so the carry-over fraction is F_E = F + E (1 - F) (the unburned air and
      fuel of a partial burn come back with it);
    * the fresh charge is diluted: AF_E = (1 - E) AF, MF_E = (1 - E) MF (same phi0);
    * inert products slow the flame: the CE curve shifts to leaner-intolerant values,
      phi_{m,u,l} + phi_shift * E; the default 1.75 (not in the source) puts the dilution
      limit near the slides' EGR = 18 % for stoichiometric fueling (phi0 = 1).

    Returns a :class:`DawEngine` with these parameters (its ``AF`` is AF_E, and ``MF`` = phi0 AF_E
    / R = MF_E).
    """
    E = float(egr_fraction)
    if not 0.0 <= E < 1.0:
        raise InvalidParameterError(f"egr_fraction must lie in [0, 1), got {egr_fraction!r}")
    check_positive("phi_shift", phi_shift, allow_zero=True)
    s = phi_shift * E
    return replace(base, F=base.F + E * (1.0 - base.F), AF=(1.0 - E) * base.AF,
                   phi_m=base.phi_m + s, phi_u=base.phi_u + s, phi_l=base.phi_l + s)
