"""Buffers from the closed loop's errors, and the confidence of a measured violation rate.

**Deficits.** In run ``k`` of the Monte Carlo, the clearance deficit is how far the flown paths
came inside the planning clearance, ``M_k = c_plan - min_{i,t} clearance_i(t)``, and the
separation deficit likewise ``S_k = s_plan - min_{i<j,t} |p_i(t) - p_j(t)|``. A plan made with
buffers ``b_c, b_s`` (``c_plan = c + b_c``) breaches the problem's own distances in run ``k``
when ``M_k > b_c`` or ``S_k > b_s``. The deficits are what the tracking errors do where the plan
is tight, so they carry from one plan to the next: the buffer of a distance is a high quantile
of its deficit, ``b = F^-1(1 - alpha)``. By the union bound a run breaches with probability at
most ``alpha_c + alpha_s``.

**Tail.** ``M_k`` is a maximum over drones and time of many errors, so it follows, to first
order, the Gumbel law ``F(x) = exp(-exp(-(x - mu) / beta))`` (the Fisher-Tippett limit of
maxima of light-tailed errors). ``mu, beta`` are fitted by maximum likelihood
(:func:`scipy.stats.gumbel_r.fit`) on the runs, and the quantile ``mu - beta ln(-ln(1 -
alpha))`` reaches past the largest of a few dozen runs, where the empirical quantile cannot.

**Confidence.** ``k`` violating runs of ``n`` give the Clopper-Pearson interval
``[B^-1(a/2; k, n-k+1), B^-1(1-a/2; k+1, n-k)]`` (``B`` the beta law, ``a = 0.05``). A claim
that the probability is at most ``p`` at 95 % confidence needs the one-sided bound
``1 - 0.05^(1/n) <= p`` with no violation at all: ``n >= ln 0.05 / ln(1 - p)`` runs (59 for 5 %).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import stats

FloatArray = NDArray[np.float64]


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact two-sided interval of a binomial probability from ``k`` successes in ``n``."""
    if n <= 0:
        return math.nan, math.nan
    a = 1.0 - level
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def upper_bound(k: int, n: int, level: float = 0.95) -> float:
    """Exact one-sided upper bound of a binomial probability from ``k`` successes in ``n``: the
    probability is at most this at confidence ``level`` (Clopper-Pearson, ``1 - (1 -
    level)^(1/n)`` for ``k = 0``)."""
    if n <= 0:
        return math.nan
    return 1.0 if k == n else float(stats.beta.ppf(level, k + 1, n - k))


def runs_for_claim(p: float, level: float = 0.95) -> int:
    """Least number of runs, all without a violation, that bound the probability by ``p`` at
    confidence ``level`` (one-sided Clopper-Pearson: ``1 - (1 - level)^(1/n) <= p``)."""
    return int(math.ceil(math.log(1.0 - level) / math.log(1.0 - p) - 1e-12))


def gumbel_fit(x: FloatArray) -> tuple[float, float] | None:
    """``(mu, beta)`` of the Gumbel law fitted to the finite samples ``x`` by maximum
    likelihood; None for fewer than 3 of them or samples that do not vary."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) < 3 or float(np.ptp(x)) < 1e-9:
        return None
    loc, scale = stats.gumbel_r.fit(x)
    return float(loc), float(scale)


def tail_quantile(deficits: FloatArray, q: float) -> float:
    """The ``q`` quantile of run maxima ``deficits`` [m] from a Gumbel fit (see the module
    docstring), and never below the largest sample when ``q >= 1 - 1/n``; the largest sample when
    there are fewer than 3 or they do not vary. Infinite
    entries (nothing to measure in a run) are left out; none left gives -inf."""
    x = np.asarray(deficits, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return -math.inf
    fit = gumbel_fit(x)
    if fit is None:
        return float(x.max())
    fitted = float(stats.gumbel_r.ppf(q, *fit))
    # a quantile beyond the sample's reach is never below its largest value
    return max(fitted, float(x.max())) if q >= 1.0 - 1.0 / len(x) else fitted


def size_buffer(pooled: FloatArray, alpha: float, current: float, breached: bool, step: float) -> float:
    """The next buffer of one distance [m]: the ``1 - alpha`` quantile of the pooled deficits,
    never below the current buffer, and at least ``step`` above it when this round breached;
    rounded up to whole centimetres, so that the buffer, and the plan made with it, does not move
    with the last digits of the flights' arithmetic (symmetric worlds have routes of equal
    length whose choice such a digit can flip)."""
    need = tail_quantile(pooled, 1.0 - alpha)
    nxt = max(current, need if math.isfinite(need) else 0.0, 0.0)
    if breached:
        nxt = max(nxt, current + step)
    return math.ceil(round(nxt * 100.0, 6)) / 100.0


__all__ = ["clopper_pearson", "gumbel_fit", "runs_for_claim", "size_buffer", "tail_quantile"]
