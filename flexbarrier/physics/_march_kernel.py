r"""The compiled core of the time-marching solver (Appendix B): one sample per loop iteration,
parallel over samples. Issue 12.

:func:`~flexbarrier.physics.timemarch.march` keeps its numpy stepper (vectorised over samples,
looping over time) for the runs that keep the table columns (Tables B1 and B2, one scene); a
Monte Carlo march, which keeps only each sample's design energy, end of impact and last rate,
runs here. The arithmetic is the numpy stepper's, operation for operation (the helpers below
are the scalar forms of ``timemarch._positive_linear`` and ``timemarch._product_step``); the
two agree to rounding (tests/physics/test_timemarch_kernel.py).

What makes a step cheap is the separability of every inflow (``timemarch._Inflow``): the rate
of a sample is a per-sample factor times a base history shared by the samples, so the base is
evaluated once per grid time (``alpha``, ``beta`` below) and a step costs a few operations per
sample. The rate at the time the inflow stops (``t_stop``, inside a step for each sample that
stops) is evaluated beforehand, vectorised, by the numpy side.

numba is imported only when this module is (``timemarch._compiled``), compiled once and cached
on disk.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

#: mechanisms and schemes as the kernel numbers them
PILEUP, RUNUP = 0, 1
PRODUCT, TRAPEZOID, REPORT = 0, 1, 2
#: columns of the output: design energy [J], end of impact [s], the last rate [W]
DESIGN, T_DESIGN, RATE = 0, 1, 2
N_OUT = 3


@njit(cache=True, inline="always")
def _max0(x):
    """np.maximum(x, 0.0) (NaN propagates)."""
    return x if (x > 0.0 or x != x) else 0.0


@njit(cache=True, inline="always")
def _positive_linear(a, b, length):
    """Scalar ``timemarch._positive_linear``: (area, fraction of the step where it ends)."""
    ap, bp = _max0(a), _max0(b)
    area = 0.5 * (ap + bp)
    end = 1.0 if b > 0 else 0.0
    if (a > 0) != (b > 0):
        area = (bp * bp - ap * ap) / (2.0 * (b - a))
        end = a / (a - b) if a > 0 else 1.0
    return area * length, end


@njit(cache=True, inline="always")
def _sqrt_moments(t0, t1):
    s0, s1 = math.sqrt(t0), math.sqrt(t1)
    return (2.0 / 3.0) * (t1 * s1 - t0 * s0), 0.4 * (t1 * t1 * s1 - t0 * t0 * s0)


@njit(cache=True, inline="always")
def _step_terms(t0, t1):
    """What a product step over [t0, t1] shares among the samples: the length, its inverse,
    sqrt(t1), and the moments m1, m2 of sqrt(t) (:func:`_sqrt_moments`) with m2 - t0 m1."""
    length = t1 - t0
    m1, m2 = _sqrt_moments(t0, t1)
    return length, 1.0 / length if length > 0 else 0.0, math.sqrt(t1), m1, m2, m2 - t0 * m1


@njit(cache=True, inline="always")
def _product_step(a0, p0, a1, p1, t0, t1, sq0, length, inv, sq1, m1, m2, c):
    """Scalar ``timemarch._product_step``: (area, end of the positive part). ``sq0`` = sqrt(t0)
    and the rest are :func:`_step_terms` (computed once per grid step)."""
    dp = (p1 - p0) * inv
    fa = a0 - p0 * sq0
    fb = a1 - p1 * sq1
    ga, gb = fa > 0, fb > 0
    area = (0.5 * (a0 + a1) * length - (p0 * m1 + dp * c)) * (1.0 if (ga and gb) else 0.0)
    end = t0 + (t1 - t0) * (1.0 if area > 0 else 0.0)
    if ga != gb:
        da = (a1 - a0) / (t1 - t0)
        tc = t0 + (t1 - t0) * fa / (fa - fb)
        for _ in range(12):
            st = math.sqrt(tc)
            df = da - dp * st - (p0 + dp * (tc - t0)) / (2.0 * st) if st > 0 else -math.inf
            step = 0.0
            if math.isfinite(df) and df != 0:
                step = (a0 + da * (tc - t0) - (p0 + dp * (tc - t0)) * st) / df
            tc = min(max(tc - step, t0), t1)
        lo, hi = (t0, tc) if fa > 0 else (tc, t1)
        c1, c2 = _sqrt_moments(lo, hi)
        int_a = (a0 - da * t0) * (hi - lo) + 0.5 * da * (hi * hi - lo * lo)
        area = _max0(int_a - ((p0 - dp * t0) * c1 + dp * c2))
        end = hi if area > 0 else t0
    return _max0(area), end


@njit(cache=True)
def _pileup_sample(P, R, t_stop, rate_stop, d, alpha, beta, time, scheme, constant, out):
    """One sample of ``timemarch._PileUp`` stepped over the grid (``march``'s loop)."""
    n_steps = time.shape[0] - 1
    a = P * alpha[0]
    rate = min(a - R * beta[0], a) if t_stop > 0 else 0.0
    energy = design = t_design = 0.0
    for k in range(n_steps):
        t0, t1 = time[k], time[k + 1]
        a = P * alpha[k + 1]
        rb = min(a - R * beta[k + 1], a)
        length = t1 - t0
        if t0 < t_stop < t1:                   # the inflow stops inside this step
            rb, length = rate_stop, t_stop - t0
        if t_stop <= t0:
            length = 0.0
        area, frac = _positive_linear(rate, rb, length)
        if scheme == REPORT:
            energy += 0.5 * (rate + rb) * length   # unclipped: the running energy of Table B1
            if energy > design:
                design, t_design = energy, t1
        else:
            energy += area
            design = energy
            if area > 0:
                t_design = t0 + frac * length
        rate = rb if t1 < t_stop else 0.0
        # no more energy can come (timemarch._PileUp.finished, for this sample)
        if t1 >= t_stop or (constant and rate <= 0 and d >= 0):
            break
    out[DESIGN], out[T_DESIGN], out[RATE] = design, t_design, rate


@njit(cache=True)
def _runup_sample(P, R, t_stop, a_stop, p_stop, alpha, beta, time, terms, scheme, constant, out):
    """One sample of ``timemarch._RunUp`` stepped over the grid (``march``'s loop)."""
    n_steps = time.shape[0] - 1
    on = t_stop > 0
    a = P * alpha[0] if on else 0.0
    psi = R * beta[0] if on else 0.0
    rate = a
    energy = t_design = 0.0
    for k in range(n_steps):
        t0, t1 = time[k], time[k + 1]
        a1, p1 = P * alpha[k + 1], R * beta[k + 1]
        rb = a1 - p1 * terms[k, 2]             # signed rate: its zero is the end of impact
        cut = t0 < t_stop < t1                 # the inflow stops inside this step
        t_end = t_stop if cut else t1
        if scheme == REPORT:
            area = _max0(rate) * (t_end - t0)
            end = t_end if rate > 0 else t0
        elif scheme == TRAPEZOID:
            area, frac = _positive_linear(rate, a_stop - p_stop * math.sqrt(t_stop) if cut else rb, t_end - t0)
            end = t0 + frac * (t_end - t0)
        elif cut:
            ln, inv, sq, m1, m2, c = _step_terms(t0, t_stop)
            area, end = _product_step(a, psi, a_stop, p_stop, t0, t_stop, terms[k - 1, 2] if k else 0.0,
                                      ln, inv, sq, m1, m2, c)
        else:
            tk = terms[k]
            area, end = _product_step(a, psi, a1, p1, t0, t1, terms[k - 1, 2] if k else 0.0,
                                      tk[0], tk[1], tk[2], tk[3], tk[4], tk[5])
        if t_stop <= t0:
            area = 0.0
        energy += area
        if area > 0:
            t_design = end
        if t1 < t_stop:
            a, psi, rate = a1, p1, rb
        else:
            a, psi, rate = 0.0, 0.0, 0.0
        if t1 >= t_stop or (constant and rate <= 0):   # timemarch._RunUp.finished
            break
    out[DESIGN], out[T_DESIGN], out[RATE] = energy, t_design, rate


@njit(cache=True, parallel=True)
def march_batch(mechanism, scheme, constant, P, R, t_stop, stop_a, stop_b, d, alpha, beta, time, out):
    """March every sample: ``out[i]`` = (design energy, end of impact, last rate).

    ``stop_a``/``stop_b`` are the values at ``t_stop``: pile-up, the rate and unused; run-up, the
    two parts a and psi of the rate. ``alpha``/``beta`` are the base history on the grid ``time``.
    """
    terms = np.zeros((max(time.shape[0] - 1, 1), 6))     # _step_terms of each grid step
    for k in range(time.shape[0] - 1):
        v = _step_terms(time[k], time[k + 1])
        for j in range(6):
            terms[k, j] = v[j]
    for i in prange(P.shape[0]):
        if mechanism == PILEUP:
            _pileup_sample(P[i], R[i], t_stop[i], stop_a[i], d[i], alpha, beta, time, scheme, constant, out[i])
        else:
            _runup_sample(P[i], R[i], t_stop[i], stop_a[i], stop_b[i], alpha, beta, time, terms, scheme,
                          constant, out[i])


def zeros(n):
    """The output array of :func:`march_batch` for n samples."""
    return np.zeros((n, N_OUT))
