"""Time-optimal speed along a path of lines and circular arcs (exact TOPP).

A multirotor flying a fixed path ``p(s)`` (arc length ``s``) with ``|v| <= v_max`` and
``|a| <= a_max`` has ``v = p'(s) sdot`` and ``a = p'(s) sddot + p''(s) sdot^2``; with
``x = sdot^2`` (so ``sddot = x' / 2``) and curvature ``kappa`` the limits read

    x <= v_max^2,        (x' / 2)^2 + kappa^2 x^2 <= a_max^2,

since on a line or an arc the tangential and the normal parts of ``a`` are orthogonal. The
*maximum velocity curve* is ``x <= min(v_max^2, a_max / kappa)`` (piecewise constant on a path of
lines and arcs). Its fastest forward curve from ``(s0, x0)`` is

* on a line: ``x = x0 + 2 a_max (s - s0)`` (full acceleration),
* on an arc: ``x = (a_max / kappa) sin(theta0 + 2 kappa (s - s0))``, ``sin theta0 = kappa x0 /
  a_max``, which solves ``x' = 2 sqrt(a_max^2 - kappa^2 x^2)``: the tangential part takes what the
  normal part leaves,

each clamped at the maximum velocity curve, where the drone holds its speed (``x' = 0`` is
feasible there). The fastest backward curve (braking) is the mirror image. With rest (or a
speed cap ``x <= c``) at given points, the time-optimal profile is

    x*(s) = min(F(s), B(s)),

``F`` the forward curve from rest at the start, restarted at every cap, and ``B`` the backward
curve from rest at the goal (Bobrow; Shin and McKay): every feasible profile lies below both,
and their minimum is feasible, because a forward curve only ever meets a backward one from below.
The time is ``t(s) = int ds / sqrt(x*(s))``, in closed form: ``2 ds / (sqrt(x_0) + sqrt(x_1))``
on a piece where ``x`` is linear, an incomplete elliptic integral where it follows the sine
(:func:`_sine_integral`; over a short stretch, where that difference would lose digits, a
Gauss-Legendre rule after a change of variable, :func:`_short_sine_integral`).

:func:`profile` builds ``x*`` as exact pieces (:class:`Profile`); the schedule takes its times,
the trajectory stage its states. It is tested against ``toppra`` (Pham and Pham, 2018), whose
polygonal limits bracket the circle from inside and outside.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import special

from ..linalg import vec_dot

FloatArray = NDArray[np.float64]
LIN, SIN = 0, 1
_EPS = 1e-12


@dataclass(frozen=True)
class Track:
    """The timing view of a path: element lengths and curvatures, and the drone's limits."""

    length: FloatArray
    """(n,) [m] element lengths (> 0)."""
    curvature: FloatArray
    """(n,) [1/m] 0 on lines, ``1 / R`` on arcs."""
    v_max: float
    """[m/s]"""
    a_max: float
    """[m/s^2]"""
    starts: FloatArray = field(init=False)
    """(n + 1,) [m] arc length at each element boundary."""

    def __post_init__(self) -> None:
        n = len(self.length)
        if n < 1 or np.shape(self.curvature) != (n,) or np.any(np.asarray(self.length) <= 0):
            raise ValueError("Track: one positive length and one curvature per element")
        if not (self.v_max > 0 and self.a_max > 0):
            raise ValueError("Track: v_max and a_max must be positive")
        object.__setattr__(self, "starts", np.concatenate([[0.0], np.cumsum(self.length)]))

    @property
    def total(self) -> float:
        return float(self.starts[-1])

    def ceiling(self, k: int) -> float:
        """Maximum velocity curve ``min(v_max^2, a_max / kappa)`` on element ``k`` [m^2/s^2]."""
        kappa = float(self.curvature[k])
        top = self.v_max * self.v_max
        return top if kappa <= 0 else min(top, self.a_max / kappa)

    def element(self, s: float) -> int:
        """Element that holds ``s`` (the later one at a boundary)."""
        k = int(np.searchsorted(self.starts, s, side="right") - 1)
        return min(max(k, 0), len(self.length) - 1)

    def mirrored(self) -> Track:
        return Track(self.length[::-1].copy(), self.curvature[::-1].copy(), self.v_max, self.a_max)


@dataclass
class _Curve:
    """Pieces of a function ``x(s)``: ``LIN`` ``x = p1 + 2 p2 (s - s0)``; ``SIN``
    ``x = p1 sin(p2 + p3 (s - s0))``."""

    s0: list[float] = field(default_factory=list)
    s1: list[float] = field(default_factory=list)
    kind: list[int] = field(default_factory=list)
    p1: list[float] = field(default_factory=list)
    p2: list[float] = field(default_factory=list)
    p3: list[float] = field(default_factory=list)

    def add(self, s0: float, s1: float, kind: int, p1: float, p2: float, p3: float = 0.0) -> None:
        if s1 - s0 > _EPS:
            self.s0.append(s0)
            self.s1.append(s1)
            self.kind.append(kind)
            self.p1.append(p1)
            self.p2.append(p2)
            self.p3.append(p3)

    def __len__(self) -> int:
        return len(self.s0)

    def piece(self, s: float) -> int:
        k = bisect.bisect_left(self.s1, s)
        return min(k, len(self.s0) - 1)

    def at(self, s: float) -> float:
        """``x(s)`` by the piece that holds ``s``."""
        return self.value(self.piece(s), s)

    def value(self, k: int, s: float) -> float:
        d = s - self.s0[k]
        if self.kind[k] == LIN:
            return max(self.p1[k] + 2.0 * self.p2[k] * d, 0.0)
        return max(self.p1[k] * math.sin(self.p2[k] + self.p3[k] * d), 0.0)


def _integrate(
    track: Track, s_from: float, x_from: float, s_to: float, caps: list[tuple[float, float]]
) -> _Curve:
    """Fastest forward curve from ``(s_from, x_from)`` to ``s_to`` (see the module docstring),
    clamped at the maximum velocity curve and at every cap ``(s, x_cap)`` it passes."""
    a = track.a_max
    out = _Curve()
    s, x = s_from, x_from
    cap_at = sorted(c for c in caps if s_from - _EPS <= c[0] <= s_to + _EPS)
    ci = 0
    while s < s_to - _EPS:
        k = track.element(s)
        while ci < len(cap_at) and cap_at[ci][0] <= s + _EPS:
            x = min(x, cap_at[ci][1])
            ci += 1
        end = min(float(track.starts[k + 1]), s_to)
        if ci < len(cap_at):
            end = min(end, cap_at[ci][0])
        top = track.ceiling(k)
        x = min(x, top)
        kappa = float(track.curvature[k])
        if kappa <= 0:
            need = (top - x) / (2.0 * a)
            if need > _EPS:
                step = min(need, end - s)
                out.add(s, s + step, LIN, x, a)
                x = top if step >= need else x + 2.0 * a * step
                s += step
        else:
            amp = a / kappa
            theta = math.asin(min(x / amp, 1.0))
            theta_top = math.asin(min(top / amp, 1.0))
            need = (theta_top - theta) / (2.0 * kappa)
            if need > _EPS:
                step = min(need, end - s)
                out.add(s, s + step, SIN, amp, theta, 2.0 * kappa)
                x = top if step >= need else amp * math.sin(theta + 2.0 * kappa * step)
                s += step
        if s < end - _EPS:
            out.add(s, end, LIN, x, 0.0)
        s = end
    return out


def _mirror(c: _Curve, total: float) -> _Curve:
    """The curve of the mirrored track (``u = total - s``) in the original coordinate."""
    out = _Curve()
    for k in reversed(range(len(c))):
        length = c.s1[k] - c.s0[k]
        s0 = total - c.s1[k]
        if c.kind[k] == LIN:
            x_end = c.p1[k] + 2.0 * c.p2[k] * length
            out.add(s0, total - c.s0[k], LIN, max(x_end, 0.0), -c.p2[k])
        else:
            theta_end = c.p2[k] + c.p3[k] * length
            out.add(s0, total - c.s0[k], SIN, c.p1[k], theta_end, -c.p3[k])
    return out


def _forward(track: Track, caps: list[tuple[float, float]]) -> _Curve:
    return _integrate(track, 0.0, 0.0, track.total, caps)


def _backward(track: Track, caps: list[tuple[float, float]]) -> _Curve:
    total = track.total
    mirrored_caps = [(total - s, x) for s, x in caps]
    return _mirror(_integrate(track.mirrored(), 0.0, 0.0, total, mirrored_caps), total)


def _lower_envelope(f: _Curve, g: _Curve, total: float) -> _Curve:
    """``min(f, g)`` as pieces, for ``f`` nondecreasing and ``g`` nonincreasing between their
    breakpoints (a forward and a backward curve): on each common interval ``f - g`` is
    nondecreasing, so it crosses zero at most once (found by bisection)."""
    return _envelope_over(f, g, sorted(set(f.s0) | set(f.s1) | set(g.s0) | set(g.s1) | {0.0, total}))


def _window_cuts(f: _Curve, g: _Curve, lo: float, hi: float) -> list[float]:
    """The breakpoints of ``f`` and ``g`` inside ``[lo, hi]``, with both ends, sorted."""
    cuts = {lo, hi}
    for c in (f, g):
        for ends in (c.s0, c.s1):
            cuts.update(ends[bisect.bisect_right(ends, lo) : bisect.bisect_left(ends, hi)])
    return sorted(cuts)


def _envelope_over(f: _Curve, g: _Curve, cuts: list[float], lines: bool = False) -> _Curve:
    """``min(f, g)`` on the intervals between ``cuts``; with ``lines`` a crossing of two
    lines is found in closed form instead of by bisection."""
    out = _Curve()
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        if hi - lo <= _EPS:
            continue
        kf, kg = f.piece(0.5 * (lo + hi)), g.piece(0.5 * (lo + hi))
        d_lo = f.value(kf, lo) - g.value(kg, lo)
        d_hi = f.value(kf, hi) - g.value(kg, hi)
        if d_hi <= 0.0:
            _copy(out, f, kf, lo, hi)
        elif d_lo >= 0.0:
            _copy(out, g, kg, lo, hi)
        elif lines and f.kind[kf] == LIN and g.kind[kg] == LIN and f.p2[kf] != g.p2[kg]:
            a = min(max(lo - d_lo / (2.0 * (f.p2[kf] - g.p2[kg])), lo), hi)
            _copy(out, f, kf, lo, a)
            _copy(out, g, kg, a, hi)
        else:
            a, b = lo, hi
            for _ in range(200):
                mid = 0.5 * (a + b)
                if mid <= a or mid >= b:
                    break
                if f.value(kf, mid) - g.value(kg, mid) <= 0.0:
                    a = mid
                else:
                    b = mid
            _copy(out, f, kf, lo, a)
            _copy(out, g, kg, a, hi)
    return out


def _copy(out: _Curve, c: _Curve, k: int, lo: float, hi: float) -> None:
    """Piece ``k`` of ``c`` restricted to ``[lo, hi]``, re-based at ``lo``."""
    d = lo - c.s0[k]
    if c.kind[k] == LIN:
        out.add(lo, hi, LIN, max(c.p1[k] + 2.0 * c.p2[k] * d, 0.0), c.p2[k])
    else:
        out.add(lo, hi, SIN, c.p1[k], c.p2[k] + c.p3[k] * d, c.p3[k])


def piece_time(kind: int, p1: float, p2: float, p3: float, length: float) -> float:
    """``int_0^length ds / sqrt(x(s))`` of one piece [s]."""
    if length <= 0:
        return 0.0
    if kind == LIN:
        x0, x1 = p1, max(p1 + 2.0 * p2 * length, 0.0)
        r0, r1 = math.sqrt(max(x0, 0.0)), math.sqrt(x1)
        if r0 + r1 <= 0:
            return math.inf
        return 2.0 * length / (r0 + r1)
    theta1 = p2 + p3 * length
    lo, hi = sorted((min(max(p2, 0.0), 0.5 * math.pi), min(max(theta1, 0.0), 0.5 * math.pi)))
    if hi - lo > 0.1:
        return (_sine_integral(hi) - _sine_integral(lo)) / (abs(p3) * math.sqrt(p1))
    return _short_sine_integral(lo, hi) / (abs(p3) * math.sqrt(p1))


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(24)


def _short_sine_integral(lo: float, hi: float) -> float:
    """``int_lo^hi dtheta / sqrt(sin theta)`` over a short interval, where the difference of
    :func:`_sine_integral` would lose digits: with ``theta = lo + u^2`` the integrand
    ``2 u / sqrt(sin(lo + u^2))`` is smooth even at ``lo = 0`` (rest), and 24-point
    Gauss-Legendre takes it to rounding."""
    width = math.sqrt(hi - lo)
    u = 0.5 * width * (_GL_NODES + 1.0)
    f = 2.0 * u / np.sqrt(np.maximum(np.sin(lo + u * u), 1e-300))
    return float(0.5 * width * vec_dot(_GL_WEIGHTS, f))


def _sine_integral(theta: float) -> float:
    """``G(theta) = int dtheta / sqrt(sin theta)`` for ``theta`` in ``[0, pi/2]`` (up to a
    constant), in closed form: with ``psi = pi/4 - theta/2``, ``sin theta = 1 - 2 sin^2 psi`` and
    ``G = -2 F(psi | 2) = -sqrt(2) F(beta | 1/2)``, ``sin beta = sqrt(2) sin psi`` (the reciprocal
    modulus), ``F`` the incomplete elliptic integral of the first kind."""
    theta = min(max(theta, 0.0), 0.5 * math.pi)
    psi = 0.25 * math.pi - 0.5 * theta
    beta = math.asin(min(1.0, math.sqrt(2.0) * math.sin(psi)))
    return -math.sqrt(2.0) * float(special.ellipkinc(beta, 0.5))


@dataclass(frozen=True)
class Profile:
    """A speed profile ``x(s) = sdot^2`` along a track, with optional hovers.

    Pieces ``k`` span ``[s[k], s[k + 1]]``: ``LIN`` ``x = p1 + 2 p2 (s - s[k])`` (``p2`` the
    tangential acceleration), ``SIN`` ``x = p1 sin(p2 + p3 (s - s[k]))``. ``hovers`` are
    ``(s, duration)``: the drone is at rest at ``s`` for that long.
    """

    s: FloatArray
    """(m + 1,) [m] piece boundaries, 0 to the track length."""
    kind: NDArray[np.int8]
    """(m,) LIN or SIN."""
    p1: FloatArray
    p2: FloatArray
    p3: FloatArray
    t: FloatArray
    """(m + 1,) [s] time at each boundary, from 0 at the start, hovers included (a hover at a
    boundary counts after it: ``t`` is the time the drone leaves)."""
    hovers: tuple[tuple[float, float], ...] = ()

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def x(self, s: FloatArray) -> FloatArray:
        """``sdot^2`` at arc lengths ``s`` [m^2/s^2]."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        k = self._piece(s)
        d = s - self.s[k]
        lin = self.p1[k] + 2.0 * self.p2[k] * d
        sin = self.p1[k] * np.sin(self.p2[k] + self.p3[k] * d)
        return np.maximum(np.where(self.kind[k] == LIN, lin, sin), 0.0)

    def x_at(self, s: float) -> float:
        """``sdot^2`` at one arc length (no arrays: for bisections)."""
        k = bisect.bisect_right(self._bounds, s) - 1
        k = min(max(k, 0), len(self.kind) - 1)
        d = s - self._bounds[k]
        if self.kind[k] == LIN:
            return max(float(self.p1[k]) + 2.0 * float(self.p2[k]) * d, 0.0)
        return max(float(self.p1[k]) * math.sin(float(self.p2[k]) + float(self.p3[k]) * d), 0.0)

    @property
    def _bounds(self) -> list[float]:
        cached = self.__dict__.get("_bounds_list")
        if cached is None:
            cached = [float(v) for v in self.s]
            object.__setattr__(self, "_bounds_list", cached)
        return cached

    def _piece(self, s: FloatArray) -> NDArray[np.int64]:
        k = np.searchsorted(self.s, s, side="right") - 1
        return np.clip(k, 0, len(self.kind) - 1)

    def state(self, s: float) -> tuple[float, float, float]:
        """``(sdot, sddot, sdddot)`` at arc length ``s`` (the piece that starts there)."""
        return self.state_in(int(self._piece(np.array([s]))[0]), s)

    def state_in(self, k: int, s: float) -> tuple[float, float, float]:
        """``(sdot, sddot, sdddot)`` at ``s`` by piece ``k``'s own formula (also at its end):
        ``sddot = x' / 2``, ``sdddot = x'' sdot / 2``."""
        d = s - self.s[k]
        if self.kind[k] == LIN:
            x = max(self.p1[k] + 2.0 * self.p2[k] * d, 0.0)
            return math.sqrt(x), float(self.p2[k]), 0.0
        theta = self.p2[k] + self.p3[k] * d
        x = max(self.p1[k] * math.sin(theta), 0.0)
        xp = self.p1[k] * self.p3[k] * math.cos(theta)
        xpp = -self.p1[k] * self.p3[k] ** 2 * math.sin(theta)
        sd = math.sqrt(x)
        return sd, 0.5 * xp, 0.5 * xpp * sd

    def time(self, s: FloatArray, leave: bool = False) -> FloatArray:
        """Time at arc lengths ``s`` [s]: when the drone reaches ``s``, or with ``leave`` when it
        leaves (after a hover there)."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, float(self.s[-1]))
        k = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.kind) - 1)
        length = s - self.s[k]
        # self.t[k] counts hovers at s[k] and before; those strictly after s never do
        at_bound = np.abs(length) <= _EPS
        here = np.zeros(len(s))
        for h, w in self.hovers:
            here[np.abs(h - s) <= _EPS] += w
        out = self.t[k] + np.where(at_bound, 0.0, self._part_times(k, length))
        out = np.where(at_bound, out, out + here) if leave else np.where(at_bound, out - here, out)
        return np.where(np.isnan(s), np.nan, out)

    def _part_times(self, k: NDArray[np.int64], length: FloatArray) -> FloatArray:
        """:func:`piece_time` of piece ``k`` over its first ``length`` [m], elementwise (the
        lines in closed form as :func:`piece_time` writes it, the same to the bit)."""
        p1, p2 = self.p1[k], self.p2[k]
        lin = (self.kind[k] == LIN) & (length > 0)
        x1 = np.maximum(p1 + 2.0 * p2 * length, 0.0)
        r = np.sqrt(np.maximum(p1, 0.0)) + np.sqrt(x1)
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.where(lin, np.where(r > 0, 2.0 * length / np.where(r > 0, r, 1.0), math.inf), 0.0)
        for q in np.flatnonzero((self.kind[k] != LIN) & (length > 0)):
            out[q] = piece_time(int(self.kind[k[q]]), self.p1[k[q]], self.p2[k[q]], self.p3[k[q]], length[q])
        return out


@dataclass(frozen=True)
class Envelope:
    """A time-optimal profile from rest to rest with rests at ``rests``, kept with its forward
    and backward curves ``F``, ``B`` (``x* = min(F, B)``) to find what one more cap changes
    (:meth:`cap_change`) without building the whole profile again."""

    track: Track
    rests: tuple[float, ...]
    """Sorted arc lengths [m] of the rests."""
    forward: _Curve
    backward: _Curve
    profile: Profile
    mirrored: Track

    def cap_change(self, s_cap: float, x_cap: float) -> tuple[float, float, float]:
        """``(loss, z_s, z_e)`` of one more cap ``x <= x_cap`` at ``s_cap``: the time it adds
        [s] and the stretch ``(z_s, z_e)`` [m] where it lowers the profile.

        The profile with the cap is ``min(F, B, F_c, B_c)``, ``F_c`` the forward curve from
        ``(s_cap, x_cap)`` and ``B_c`` the backward curve into it (the module docstring's
        construction with the cap added: the forward curve restarted at the cap is
        ``min(F, F_c)``, and the backward one likewise). ``F_c <= F`` and ``B_c <= B`` where they
        are defined, and a forward curve meets a backward one once, from below, so the cap lowers
        the profile from where ``B_c`` crosses ``F`` to where ``F_c`` crosses ``B``, within the
        rests on either side. Each side is integrated over a stretch that doubles until it
        holds the crossing, and the loss is the time of ``min(F, B_c)`` and ``min(F_c, B)`` on
        the stretches less the profile's."""
        track = self.track
        if x_cap >= min(self.forward.at(s_cap), self.backward.at(s_cap)):
            return 0.0, s_cap, s_cap
        j = bisect.bisect_right(self.rests, s_cap)
        first = self.rests[j - 1] if j > 0 else 0.0
        last = self.rests[j] if j < len(self.rests) else track.total
        step = max(track.v_max**2 / track.a_max, 1.0)
        while True:  # after the cap: F_c against B
            s_to = min(s_cap + step, last)
            after = _integrate(track, s_cap, x_cap, s_to, [])
            if s_to >= last or not len(after) or after.at(s_to) >= self.backward.at(s_to):
                break
            step *= 2.0
        step = max(track.v_max**2 / track.a_max, 1.0)
        total = track.total
        while True:  # before it: B_c against F, integrated forward on the mirrored track
            s_from = max(s_cap - step, first)
            before = _mirror(_integrate(self.mirrored, total - s_cap, x_cap, total - s_from, []), total)
            if s_from <= first or not len(before) or before.at(s_from) >= self.forward.at(s_from):
                break
            step *= 2.0
        t = self.profile.time(np.array([s_from, s_to]))
        loss, z_s, z_e = -float(t[1] - t[0]), s_from, s_to
        if len(before):
            cuts = _window_cuts(self.forward, before, s_from, s_cap)
            loss += _curve_time(_envelope_over(self.forward, before, cuts, lines=True))
            z_s = _switch(self.forward, before, cuts, first=False)
        if len(after):
            cuts = _window_cuts(after, self.backward, s_cap, s_to)
            loss += _curve_time(_envelope_over(after, self.backward, cuts, lines=True))
            z_e = _switch(after, self.backward, cuts, first=True)
        return loss, z_s, z_e


def _curve_time(c: _Curve) -> float:
    """``int ds / sqrt(x)`` over the pieces of ``c`` [s]."""
    return sum(piece_time(c.kind[k], c.p1[k], c.p2[k], c.p3[k], c.s1[k] - c.s0[k]) for k in range(len(c)))


SWITCH_TOL = 1e-9
"""Relative tolerance on ``x`` [-] under which one curve is not below another (:func:`_switch`):
a forward curve that reaches the speed limit at an element's end can stay a few ulps under it."""


def _switch(f: _Curve, g: _Curve, cuts: list[float], first: bool) -> float:
    """For ``f`` a forward and ``g`` a backward curve (``d = f - g`` nondecreasing) on the
    intervals between ``cuts``: with ``first`` the first point where ``f`` is not below ``g``
    (``d >= -tau``), else the last where ``g`` is not below ``f`` (``d <= tau``), ``tau =``
    :data:`SWITCH_TOL` ``max(1, min(f, g))``; where they are equal, both at the speed limit,
    neither is below. The root inside an interval is in closed form where both pieces are
    lines (``tau`` taken at its start), else by bisection to rounding."""
    sign = 1.0 if first else -1.0

    def gap(kf: int, kg: int, at: float) -> float:
        x_f, x_g = f.value(kf, at), g.value(kg, at)
        return x_f - x_g + sign * SWITCH_TOL * max(1.0, min(x_f, x_g))

    spans = list(zip(cuts[:-1], cuts[1:]))
    for lo, hi in spans if first else reversed(spans):
        if hi - lo <= _EPS:
            continue
        kf, kg = f.piece(0.5 * (lo + hi)), g.piece(0.5 * (lo + hi))
        e_lo, e_hi = gap(kf, kg, lo), gap(kf, kg, hi)
        if first and e_hi < 0.0 or not first and e_lo > 0.0:
            continue
        if first and e_lo >= 0.0:
            return lo
        if not first and e_hi <= 0.0:
            return hi
        if f.kind[kf] == LIN and g.kind[kg] == LIN and f.p2[kf] != g.p2[kg]:
            return min(max(lo - e_lo / (2.0 * (f.p2[kf] - g.p2[kg])), lo), hi)
        a, b = lo, hi
        for _ in range(200):
            mid = 0.5 * (a + b)
            if mid <= a or mid >= b:
                break
            e = gap(kf, kg, mid)
            if e < 0.0 or not first and e <= 0.0:
                a = mid
            else:
                b = mid
        return b if first else a
    return cuts[-1] if first else cuts[0]


def envelope(track: Track, rests: list[float] = ()) -> Envelope:
    """The time-optimal profile with rests at ``rests`` [m], as an :class:`Envelope`."""
    rests = tuple(sorted(float(s) for s in rests))
    caps = [(s, 0.0) for s in rests]
    f, b = _forward(track, caps), _backward(track, caps)
    base = _assemble(_lower_envelope(f, b, track.total), track.total, ())
    return Envelope(track, rests, f, b, base, track.mirrored())


def profile(
    track: Track, caps: list[tuple[float, float]] = (), hovers: list[tuple[float, float]] = ()
) -> Profile:
    """Time-optimal profile from rest at the start to rest at the goal, under caps
    ``(s, x_cap)`` (``x_cap = 0``: a stop) and with hovers ``(s, duration)`` at stops.

    Parameters
    ----------
    track
        The path's elements and the drone's limits.
    caps
        Speed caps at points: ``sdot(s)^2 <= x_cap``.
    hovers
        Rests of a given duration [s] at points that also carry a cap of 0.
    """
    caps = list(caps)
    f = _forward(track, caps)
    b = _backward(track, caps)
    env = _lower_envelope(f, b, track.total)
    for s_h, _ in hovers:
        if not any(abs(s_h - s) <= 1e-9 and x <= 0 for s, x in caps):
            raise ValueError(f"a hover at s = {s_h:g} m needs a stop there")
    return _assemble(env, track.total, hovers)


def _assemble(c: _Curve, total: float, hovers) -> Profile:
    s = np.array(c.s0 + [total])
    if len(c) == 0:
        raise ValueError("empty profile")
    s[-1] = total
    kind = np.array(c.kind, dtype=np.int8)
    p1, p2, p3 = (np.array(v, dtype=float) for v in (c.p1, c.p2, c.p3))
    dt = np.array([piece_time(int(kind[k]), p1[k], p2[k], p3[k], s[k + 1] - s[k]) for k in range(len(kind))])
    t = np.concatenate([[0.0], np.cumsum(dt)])
    hovers = tuple(sorted((float(h), float(w)) for h, w in hovers if w > 0))
    for h, w in hovers:
        t[s >= h - _EPS] += w
    return Profile(s, kind, p1, p2, p3, t, hovers)


def rest_to_rest(track: Track) -> Profile:
    """The unconstrained time-optimal flight, from rest to rest."""
    return profile(track)


__all__ = ["LIN", "SIN", "Envelope", "Profile", "Track", "envelope", "profile", "rest_to_rest"]
