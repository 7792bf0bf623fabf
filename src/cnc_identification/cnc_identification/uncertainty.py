r"""Uncertainty of an identified axis model: covariance, ± 3σ, frequency-response band.

Every model comes with the asymptotic covariance P of its coefficients
:math:`\theta = [a_1 \dots a_{n_A}, b_0 \dots b_{n_B}]` (:mod:`.output_error`, from the
record itself) and, when the experiment was planned, the predicted Cramér-Rao bound.

**Accuracy of a coefficient** (the measure of the planner and of the report): relative to
the coefficient when it is above 5 % of the largest coefficient of its polynomial
(:math:`A_1 = (1, a_1, \dots)` with its leading 1, and B), absolute against that largest
coefficient for the small ones (:func:`coefficient_scale`).

**Frequency-response band.** To first order
:math:`\delta G/G = \delta B/B - \delta A_1/A_1 = J(\omega)\,\delta\theta` with
:math:`J_{a_i} = -e^{-j\omega i}/A_1(e^{j\omega})` and
:math:`J_{b_j} = e^{-j\omega j}/B(e^{j\omega})`, so the relative standard deviation of the
response is :math:`\sqrt{J P J^H}`; the band is :math:`|G|\,(1 \pm 3\sqrt{J P J^H})`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .polynomials import FloatArray

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from numpy.typing import ArrayLike

__all__ = ["SMALL_COEFFICIENT", "ModelUncertainty", "coefficient_names", "coefficient_scale"]

#: Coefficients below this fraction of their polynomial's largest are judged absolutely.
SMALL_COEFFICIENT = 0.05
#: Multiple of sigma the report and the checks use.
N_SIGMA = 3.0


def coefficient_names(n_a: int, n_b: int) -> tuple[str, ...]:
    """("a1", .., "a<nA>", "b0", .., "b<nB>")."""
    return tuple([f"a{i}" for i in range(1, n_a + 1)] + [f"b{j}" for j in range(n_b + 1)])


def coefficient_scale(theta: ArrayLike, *, n_a: int) -> FloatArray:
    """Denominators of the accuracy of each coefficient (see the module docstring)."""
    values = np.abs(np.asarray(theta, dtype=np.float64))
    a, b = values[:n_a], values[n_a:]
    out = []
    for part, top in ((a, max(1.0, float(np.max(a, initial=0.0)))),
                      (b, float(np.max(b, initial=0.0)))):
        out.append(np.where(part > SMALL_COEFFICIENT * top, part, top))
    return np.concatenate(out)


@dataclass(frozen=True, eq=False)
class ModelUncertainty:
    """Covariance of an identified model and what follows from it.

    Attributes:
        theta: [a_1 .. a_nA, b_0 .. b_nB] of the model (A1 without the integrator; B mm/V).
        covariance: Estimated covariance of θ (from the data).
        n_a: Degree of A1.
        delay: d [samples].
        ts: Sampling period [s].
        noise_std: Residual standard deviation of the output error [mm].
        bound: Predicted Cramér-Rao standard deviations of θ (None: no plan).
    """

    theta: tuple[float, ...]
    covariance: FloatArray
    n_a: int
    delay: int
    ts: float
    noise_std: float
    bound: tuple[float, ...] | None = None

    @property
    def names(self) -> tuple[str, ...]:
        """Coefficient names."""
        return coefficient_names(self.n_a, len(self.theta) - self.n_a - 1)

    @property
    def std(self) -> FloatArray:
        """Standard deviations of θ."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    @property
    def relative_std(self) -> FloatArray:
        """Standard deviations as accuracy fractions (:func:`coefficient_scale`)."""
        return self.std / coefficient_scale(self.theta, n_a=self.n_a)

    def relative_response_std(self, freqs_hz: ArrayLike) -> FloatArray:
        r""":math:`\sqrt{J P J^H}`: relative standard deviation of G at ``freqs_hz``."""
        f = np.asarray(freqs_hz, dtype=np.float64)
        w = 2.0 * np.pi * f * self.ts
        th = np.asarray(self.theta)
        a1 = np.concatenate([[1.0], th[: self.n_a]])
        b = th[self.n_a:]
        zinv = np.exp(-1j * w)
        a1_w = np.polyval(a1[::-1], zinv)
        b_w = np.polyval(b[::-1], zinv)
        jac = np.column_stack([-(zinv**i) / a1_w for i in range(1, self.n_a + 1)]
                              + [zinv**j / b_w for j in range(b.size)])
        var = np.einsum("fi,ij,fj->f", jac, self.covariance, jac.conj()).real
        return np.asarray(np.sqrt(np.clip(var, 0.0, None)), dtype=np.float64)

    def band(self, freqs_hz: ArrayLike, *, n_sigma: float = N_SIGMA
             ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(|G|, lower, upper) of the ``n_sigma`` band at ``freqs_hz`` [mm/V]."""
        f = np.asarray(freqs_hz, dtype=np.float64)
        magnitude = np.abs(self.frequency_response(f))
        rel = n_sigma * self.relative_response_std(f)
        return magnitude, magnitude * np.clip(1.0 - rel, 0.0, None), magnitude * (1.0 + rel)

    def frequency_response(self, freqs_hz: ArrayLike) -> FloatArray:
        """G(e^{jωTs}) with the integrator and the delay [mm/V]."""
        w = 2.0 * np.pi * np.asarray(freqs_hz, dtype=np.float64) * self.ts
        th = np.asarray(self.theta)
        a = np.convolve(np.concatenate([[1.0], th[: self.n_a]]), [1.0, -1.0])
        b = th[self.n_a:]
        zinv = np.exp(-1j * w)
        return np.asarray(zinv**self.delay * np.polyval(b[::-1], zinv)
                          / np.polyval(a[::-1], zinv))

    def extremes(self, *, n_sigma: float = N_SIGMA) -> list[tuple[str, FloatArray]]:
        """θ at ± ``n_sigma`` along each principal axis of the covariance, with a label."""
        values, vectors = np.linalg.eigh(self.covariance)
        th = np.asarray(self.theta)
        out = []
        for index in np.argsort(values)[::-1]:
            step = n_sigma * np.sqrt(max(float(values[index]), 0.0)) * vectors[:, index]
            main = self.names[int(np.argmax(np.abs(vectors[:, index])))]
            out += [(f"+{n_sigma:g} sigma along the direction of {main}", th + step),
                    (f"-{n_sigma:g} sigma along the direction of {main}", th - step)]
        return out

    def to_dict(self, *, f_max: float = 50.0) -> dict[str, Any]:
        """Plain data: θ, σ, the covariance and the band's largest relative half-width."""
        freqs = np.linspace(0.5, f_max, 100)
        return {
            "n_a": self.n_a, "delay": self.delay, "ts": self.ts,
            "names": list(self.names), "theta": list(self.theta),
            "std": self.std.tolist(), "relative_std": self.relative_std.tolist(),
            "covariance": np.asarray(self.covariance).tolist(),
            "noise_std_mm": self.noise_std,
            "bound_std": None if self.bound is None else list(self.bound),
            "band_f_max_hz": f_max,
            "band_relative_3sigma_max": float(np.max(N_SIGMA
                                                     * self.relative_response_std(freqs))),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ModelUncertainty:
        """Inverse of :meth:`to_dict`."""
        bound = data.get("bound_std")
        return uncertainty_from_fit(data["theta"], np.asarray(data["covariance"]),
                                    n_a=int(data["n_a"]), delay=int(data["delay"]),
                                    ts=float(data["ts"]), noise_std=float(data["noise_std_mm"]),
                                    bound=None if bound is None else list(bound))

    def with_bound(self, bound: Sequence[float]) -> ModelUncertainty:
        """The same record with the predicted bound attached."""
        return uncertainty_from_fit(self.theta, self.covariance, n_a=self.n_a,
                                    delay=self.delay, ts=self.ts, noise_std=self.noise_std,
                                    bound=bound)

    def lines(self) -> list[str]:
        """Report lines: coefficient ± 3σ (and the bound), the frequency-response band."""
        rel, std = self.relative_std, self.std
        out = []
        for i, name in enumerate(self.names):
            line = (f"  {name:>3} = {self.theta[i]: .8f} +- {N_SIGMA * std[i]:.2e} (3 sigma, "
                    f"{100 * N_SIGMA * rel[i]:.2f} %)")
            if self.bound is not None:
                scale = coefficient_scale(self.theta, n_a=self.n_a)[i]
                line += f", predicted {100 * N_SIGMA * self.bound[i] / scale:.2f} %"
            out.append(line)
        for f_max in (10.0, 50.0, 100.0):
            freqs = np.linspace(0.5, f_max, 100)
            worst = float(np.max(N_SIGMA * self.relative_response_std(freqs)))
            out.append(f"  |G| band to {f_max:g} Hz: within +-{100 * worst:.2f} % (3 sigma)")
        return out


def uncertainty_from_fit(theta: Sequence[float], covariance: FloatArray, *, n_a: int,
                         delay: int, ts: float, noise_std: float,
                         bound: Sequence[float] | None = None) -> ModelUncertainty:
    """Build the record (a helper that fixes the types)."""
    return ModelUncertainty(theta=tuple(float(t) for t in theta),
                            covariance=np.asarray(covariance, dtype=np.float64), n_a=int(n_a),
                            delay=int(delay), ts=float(ts), noise_std=float(noise_std),
                            bound=None if bound is None else tuple(float(b) for b in bound))
