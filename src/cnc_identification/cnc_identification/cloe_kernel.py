r"""Compiled inner loop of the CLOE family: one pass of predictor + PAA (numba).

This is the loop of :func:`.cloe._run_pass_python` (the algebra of :mod:`.cloe` and
:mod:`.paa`, eqs. A-3 ... A-30) written once more with fixed-size arrays instead of Python
lists, and compiled by numba (``cache=True``: the machine code is kept under
``__pycache__`` and later processes load it in about 0.1 s instead of compiling it again).

**Same result, bit for bit.** Every sum is evaluated in the order of the reference:

* the short sums of the reference (``sum(map(mul, a, b))``) become loops that add the
  products from the first element on, as Python does;
* :math:`F\Phi`, :math:`g^T\Phi` and :math:`g^Tg` are ``np.dot`` here as there; numba
  routes them through the same OpenBLAS kernels (scipy's ``cython_blas``) that numpy
  uses, so the rounding agrees too;
* :math:`\mathrm{tr} F` (constant-trace profile only) is :func:`_numpy_sum`, numpy's
  pairwise summation.

The test ``test_ident_kernel.py`` checks the agreement for every method and gain profile.

**Why numba.** The recursion (the estimate of sample k enters the predictor of sample
k+1, and the gain matrix is updated every sample) cannot be vectorised; what costs time in
the reference is the Python interpreter around 5-10 small operations per sample. A
compiled loop removes that (about 0.3-0.6 µs per sample instead of 6-10 µs). The cost:
numba and llvmlite, about 210 MB installed (llvmlite carries LLVM), ``import numba``
about 0.3 s, and one compilation of this loop (a few seconds) per machine, cached after.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba
import numpy as np

if TYPE_CHECKING:
    from .polynomials import FloatArray

#: Status of :func:`run_pass` when the predictor stayed within its limit.
OK = -1

#: Gain profile codes of :func:`run_pass` (the :class:`.paa.GainProfile` members).
PROFILE_DECREASING = 0
PROFILE_FORGETTING = 1
PROFILE_VARIABLE_FORGETTING = 2
PROFILE_CONSTANT_TRACE = 3


@numba.njit(cache=True)
def _numpy_sum(values: FloatArray) -> float:  # pragma: no cover - compiled
    """Sum in numpy's own order (pairwise, blocks of 8, below 128 elements one block)."""
    n = values.size
    if n < 8:
        res = 0.0
        for i in range(n):
            res += values[i]
        return float(res)
    r = values[:8].copy()
    i = 8
    while i < n - n % 8:
        for j in range(8):
            r[j] += values[i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += values[i]
        i += 1
    return float(res)


@numba.njit(cache=True)
def _dot_short(a: FloatArray, b: FloatArray, n: int) -> float:  # pragma: no cover
    """``sum(map(mul, a[:n], b[:n]))`` in Python's order."""
    acc = 0.0
    for i in range(n):
        acc += a[i] * b[i]
    return acc


@numba.njit(cache=True)
def _shift_in(register: FloatArray, value: float) -> None:  # pragma: no cover - compiled
    """``register.insert(0, value); register.pop()``."""
    for i in range(register.size - 1, 0, -1):
        register[i] = register[i - 1]
    if register.size:
        register[0] = value


@numba.njit(cache=True)
def _assemble(
    phi: FloatArray, obs: FloatArray, layout: tuple[int, int, int, int, int],
    registers: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray], mode: int,
) -> None:  # pragma: no cover - compiled
    r"""Regressor :math:`\phi(k)` (A-13, A-26) and observation :math:`\Phi(k)` (A-11/17/19)."""
    _, n_a, d, n_h, n_b = layout
    ny, uh, eh, nyf, ufh = registers
    n_plant = n_a + n_b + 1
    for i in range(n_a):
        phi[i] = ny[i]
    for i in range(n_b + 1):
        phi[n_a + i] = uh[d - 1 + i]
    for i in range(n_h):
        phi[n_plant + i] = eh[i]
    if mode:
        for i in range(n_a):
            obs[i] = nyf[i]
        for i in range(n_b + 1):
            obs[n_a + i] = ufh[d - 1 + i]
    else:
        obs[:] = phi


@numba.njit(cache=True)
def _gain_factors(
    fm: FloatArray, g: FloatArray, gphi: float, schedule: tuple[int, float, float],
    state: FloatArray,
) -> tuple[float, float]:  # pragma: no cover - compiled
    r"""``(c, l)`` of eq. A-9, as :meth:`.paa.GainSchedule.coefficients`.

    ``state`` holds :math:`\lambda_1(k)` and the constant-trace flag, advanced in place.
    """
    profile, lam0, target = schedule
    if profile == PROFILE_DECREASING:
        return 1.0 / (1.0 + gphi), 1.0
    if profile == PROFILE_CONSTANT_TRACE:
        gg = np.dot(g, g)
        c = 1.0 / (1.0 + gphi)
        reduced = _numpy_sum(np.diag(fm).copy()) - c * gg
        if state[1] or reduced <= target:
            state[1] = 1.0
            return c, target / reduced
        return c, 1.0
    lam = state[0]
    if profile == PROFILE_VARIABLE_FORGETTING:
        state[0] = lam0 * lam + 1.0 - lam0
    return 1.0 / (lam + gphi), 1.0 / lam


@numba.njit(cache=True)
def _update_gain(
    fm: FloatArray, g: FloatArray, c: float, scale: float
) -> None:  # pragma: no cover - compiled
    r""":math:`F \leftarrow l\,[F - c\, g g^T]` in place (eq. A-9, :func:`.paa.update_gain`)."""
    gc = g * c
    n = g.size
    for i in range(n):
        for j in range(n):
            fm[i, j] = fm[i, j] - g[i] * gc[j]
    if scale != 1.0:
        for i in range(n):
            for j in range(n):
                fm[i, j] = fm[i, j] * scale


@numba.njit(cache=True)
def _advance(
    registers: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    controller: tuple[FloatArray, FloatArray, float], filt: tuple[FloatArray, FloatArray, float],
    inputs: tuple[float, float, float], n_h: int,
) -> None:  # pragma: no cover - compiled
    r"""Shift :math:`\hat z(k+1)` into the registers; controller (A-5), A-27, the filter.

    ``inputs`` is (v(k+1), z(k+1), :math:`\hat z(k+1)`); ``filt`` is (num, P_hat tail,
    :math:`p_0`) of this sample (an empty num: no filter).
    """
    ny, uh, eh, nyf, ufh = registers
    rc, s_tail, s0 = controller
    v_next, z_next, z_hat = inputs
    _shift_in(ny, -z_hat)
    _shift_in(uh, (v_next + _dot_short(rc, ny, min(rc.size, ny.size))
                   - _dot_short(s_tail, uh, min(s_tail.size, uh.size))) / s0)
    if n_h:
        _shift_in(eh, (z_next - z_hat - _dot_short(s_tail, eh, min(s_tail.size, eh.size)))
                  / s0)
    num, p_tail, p0 = filt
    if num.size:
        lp = p_tail.size
        _shift_in(nyf, (_dot_short(num, ny, min(num.size, ny.size))
                        - _dot_short(p_tail, nyf, min(lp, nyf.size))) / p0)
        _shift_in(ufh, (_dot_short(num, uh, min(num.size, uh.size))
                        - _dot_short(p_tail, ufh, min(lp, ufh.size))) / p0)


@numba.njit(cache=True)
def run_pass(  # noqa: PLR0917 - numba compiles positional arguments only
    signals: tuple[FloatArray, FloatArray], controller: tuple[FloatArray, FloatArray, float],
    layout: tuple[int, int, int, int, int],
    registers: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    filt: tuple[int, FloatArray, FloatArray, float, FloatArray, FloatArray],
    schedule: tuple[int, float, float, float],
    estimate: tuple[FloatArray, FloatArray, FloatArray], limit: float,
) -> tuple[int, float]:  # pragma: no cover - compiled
    r"""One sweep of the closed-loop predictor + PAA; estimate and registers in place.

    Args:
        signals: Identification-domain output z(k) and excitation v(k) = T r(k).
        controller: (R', :math:`s_1 \dots` of S', :math:`s_0`) of the equivalent loop.
        layout: (k_first, nA, d, nH, nB).
        registers: (ny, uh, eh, nyf, ufh) shift registers (most recent first).
        filt: (mode, num, p_tail, p0, pc_tail, m_tail) of the observation filter.
        schedule: (profile code, lambda0, lambda1(0), constant-trace target).
        estimate: (:math:`\hat\theta`, F, :math:`\hat z`), updated in place; the
            prediction comes pre-filled with z and is written from ``k_first`` on.
        limit: Divergence limit on :math:`|\hat z|`.

    Returns:
        (status, value): ``(OK, 0)``, or the sample index and :math:`|\hat z|` where the
        predictor left its limit.
    """
    z, v = signals
    th, fm, prediction = estimate
    mode, num, p_tail, p0, pc_tail, m_tail = filt
    n = th.size
    phi, obs = np.empty(n), np.empty(n)
    state = np.array([schedule[2], 0.0])
    factors = (schedule[0], schedule[1], schedule[3])
    no_filter = np.zeros(0)
    for k in range(layout[0] - 1, z.size - 1):
        _assemble(phi, obs, layout, registers, mode)
        z_prior = _dot_short(th, phi, n)  # a priori output, eq. A-3
        g = np.dot(fm, obs)
        gphi = np.dot(g, obs)
        e_post = (z[k + 1] - z_prior) / (1.0 + gphi)  # eqs.
        for i in range(n):
            th[i] = th[i] + g[i] * e_post  # eq. A-8
        c, scale = _gain_factors(fm, g, gphi, factors, state)
        _update_gain(fm, g, c, scale)
        z_hat = z_prior + e_post * (_dot_short(g, phi, n) if mode else gphi)  # eq. A-4
        if not abs(z_hat) < limit:
            return k + 1, abs(z_hat)
        prediction[k + 1] = z_hat
        if mode == 2:  # AF-CLOE: P_hat(k) = P_c + M theta(k), eq. A-18
            p_tail = pc_tail + np.dot(m_tail, th)
        _advance(registers, controller, (num if mode else no_filter, p_tail, p0),
                 (v[k + 1], z[k + 1], z_hat), layout[3])
    return OK, 0.0
