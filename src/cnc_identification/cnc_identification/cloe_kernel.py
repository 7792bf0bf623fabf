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

import numba
import numpy as np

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
        return res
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
    return res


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
def run_pass(  # noqa: PLR0913, PLR0915, C901 - the hot loop, kept in one piece
    z: FloatArray, v: FloatArray, rc: FloatArray, s_tail: FloatArray, s0: float,
    layout: tuple[int, int, int, int], registers: tuple[FloatArray, FloatArray,
                                                        FloatArray, FloatArray, FloatArray],
    filt: tuple[int, FloatArray, FloatArray, float, FloatArray, FloatArray],
    schedule: tuple[int, float, float, float],
    th: FloatArray, fm: FloatArray, prediction: FloatArray, limit: float,
) -> tuple[int, float]:  # pragma: no cover - compiled
    r"""One sweep of the closed-loop predictor + PAA; ``th``, ``fm``, registers in place.

    Args:
        z: Identification-domain output z(k).
        v: Excitation v(k) = T r(k) of the equivalent loop.
        rc: Coefficients of R'.
        s_tail: :math:`s_1 \dots` of S'.
        s0: :math:`s_0`.
        layout: (k_first, nA, d, nH) and, implicitly, u_end = d + nB from the registers.
        registers: (ny, uh, eh, nyf, ufh) shift registers (most recent first).
        filt: (mode, num, p_tail, p0, pc_tail, m_tail) of the observation filter.
        schedule: (profile code, lambda0, lambda1(0), constant-trace target).
        th: :math:`\hat\theta`, updated in place.
        fm: Gain matrix F, updated in place.
        prediction: :math:`\hat z` (pre-filled with z), written from ``k_first`` on.
        limit: Divergence limit on :math:`|\hat z|`.

    Returns:
        (status, value): ``(OK, 0)``, or the sample index and :math:`|\hat z|` where the
        predictor left its limit.
    """
    k_first, n_a, d, n_h = layout
    ny, uh, eh, nyf, ufh = registers
    mode, num, p_tail, p0, pc_tail, m_tail = filt
    profile, lam0, lam1, target = schedule
    n_plant = th.size - n_h
    u_end = d + n_plant - n_a - 1
    n = th.size
    phi = np.empty(n)
    obs = np.empty(n)
    reached = False
    for k in range(k_first - 1, z.size - 1):
        for i in range(n_a):
            phi[i] = ny[i]
        for i in range(u_end - d + 1):
            phi[n_a + i] = uh[d - 1 + i]
        for i in range(n_h):
            phi[n_plant + i] = eh[i]
        if mode:
            for i in range(n_a):
                obs[i] = nyf[i]
            for i in range(u_end - d + 1):
                obs[n_a + i] = ufh[d - 1 + i]
        else:
            obs[:] = phi
        z_next = z[k + 1]
        z_prior = _dot_short(th, phi, n)
        g = np.dot(fm, obs)
        gphi = np.dot(g, obs)
        e_post = (z_next - z_prior) / (1.0 + gphi)
        for i in range(n):
            th[i] = th[i] + g[i] * e_post
        scale = 1.0
        if profile == PROFILE_DECREASING:
            c = 1.0 / (1.0 + gphi)
        elif profile == PROFILE_CONSTANT_TRACE:
            gg = np.dot(g, g)
            trace = _numpy_sum(np.diag(fm).copy())
            c = 1.0 / (1.0 + gphi)
            reduced = trace - c * gg
            if reached or reduced <= target:
                reached = True
                scale = target / reduced
        else:
            lam = lam1
            if profile == PROFILE_VARIABLE_FORGETTING:
                lam1 = lam0 * lam + 1.0 - lam0
            c = 1.0 / (lam + gphi)
            scale = 1.0 / lam
        gc = g * c
        for i in range(n):
            for j in range(n):
                fm[i, j] = fm[i, j] - g[i] * gc[j]
        if scale != 1.0:
            for i in range(n):
                for j in range(n):
                    fm[i, j] = fm[i, j] * scale
        z_hat = z_prior + e_post * (_dot_short(g, phi, n) if mode else gphi)
        if not abs(z_hat) < limit:
            return k + 1, abs(z_hat)
        prediction[k + 1] = z_hat
        _shift_in(ny, -z_hat)
        u_new = (v[k + 1] + _dot_short(rc, ny, min(rc.size, ny.size))
                 - _dot_short(s_tail, uh, min(s_tail.size, uh.size))) / s0
        _shift_in(uh, u_new)
        if n_h:
            e_new = (z_next - z_hat - _dot_short(s_tail, eh, min(s_tail.size, eh.size))) / s0
            _shift_in(eh, e_new)
        if mode:
            if mode == 2:  # AF-CLOE: P_hat(k) = P_c + M theta(k), eq. A-18
                p_tail = pc_tail + np.dot(m_tail, th)
            lp = p_tail.size
            f_new = (_dot_short(num, ny, min(num.size, ny.size))
                     - _dot_short(p_tail, nyf, min(lp, nyf.size))) / p0
            _shift_in(nyf, f_new)
            f_new = (_dot_short(num, uh, min(num.size, uh.size))
                     - _dot_short(p_tail, ufh, min(lp, ufh.size))) / p0
            _shift_in(ufh, f_new)
    return OK, 0.0
