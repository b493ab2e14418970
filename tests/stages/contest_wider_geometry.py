"""Independent geometry of the 2023 Shenzhen Cup C, Q2, for plans outside the toolkit's model
(written apart from the toolkit, as the oracle of ``test_contest_answers.py``; only numpy).

Conventions
-----------
Obstacle: closed disk radius R=500 at origin (drones may touch, never enter the open disk).
A: SA=(-1000,0) -> SB=(3500,0); B: SB -> SA.  Speed v=10 m/s, min turning radius 30 m.
Hidden  <=>  distance(origin, segment[PA,PB]) <= R  (+ tiny tolerance), while both airborne.

A path is a list of pieces, each piece a dict:
  line : p0, p1
  arc  : c (centre), r, a0 (start polar angle about c), da (signed sweep, ccw>0)
  hold : p (point), dur (seconds)   -- idealised point hold (not flyable, lower bound only)
Durations of moving pieces are length / v.
"""
import numpy as np

R = 500.0
V = 10.0
RMIN = 30.0
SA = np.array([-1000.0, 0.0])
SB = np.array([3500.0, 0.0])
TOL = 1e-6          # metres, tolerance on "touching"
ALPHA_B = np.arccos(R / 3500.0)   # polar angle of tangent points seen from SB  (81.787 deg)
ALPHA_A = np.arccos(R / 1000.0)   # 60 deg : tangent points from SA at polar 120 / 240 deg


def line(p0, p1):
    return dict(kind='line', p0=np.asarray(p0, float), p1=np.asarray(p1, float))


def arc(c, r, a0, da):
    return dict(kind='arc', c=np.asarray(c, float), r=float(r), a0=float(a0), da=float(da))


def hold(p, dur):
    return dict(kind='hold', p=np.asarray(p, float), dur=float(dur))


def piece_len(pc):
    if pc['kind'] == 'line':
        return float(np.hypot(*(pc['p1'] - pc['p0'])))
    if pc['kind'] == 'arc':
        return abs(pc['da']) * pc['r']
    return 0.0


def piece_dur(pc):
    if pc['kind'] == 'hold':
        return pc['dur']
    return piece_len(pc) / V


def circ(a, r=R):
    return np.array([r * np.cos(a), r * np.sin(a)])


class Path:
    def __init__(self, pieces):
        self.pieces = [p for p in pieces if piece_dur(p) > 1e-12]
        d = np.array([piece_dur(p) for p in self.pieces])
        self.t0 = np.concatenate([[0.0], np.cumsum(d)])
        self.T = float(self.t0[-1])
        self.length = sum(piece_len(p) for p in self.pieces)

    def pos(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        out = np.empty((t.size, 2))
        idx = np.clip(np.searchsorted(self.t0, t, side='right') - 1, 0, len(self.pieces) - 1)
        for k, pc in enumerate(self.pieces):
            m = idx == k
            if not m.any():
                continue
            tau = np.clip(t[m] - self.t0[k], 0.0, piece_dur(pc))
            if pc['kind'] == 'line':
                L = piece_len(pc)
                f = (tau * V / L)[:, None]
                out[m] = pc['p0'] + f * (pc['p1'] - pc['p0'])
            elif pc['kind'] == 'arc':
                a = pc['a0'] + np.sign(pc['da']) * tau * V / pc['r']
                out[m, 0] = pc['c'][0] + pc['r'] * np.cos(a)
                out[m, 1] = pc['c'][1] + pc['r'] * np.sin(a)
            else:
                out[m] = pc['p']
        # after landing: stay at last point
        return out

    def end(self):
        return self.pos([self.T])[0]

    def min_turn_radius(self):
        rs = [pc['r'] for pc in self.pieces if pc['kind'] == 'arc']
        return min(rs) if rs else np.inf

    def has_point_hold(self):
        return any(pc['kind'] == 'hold' for pc in self.pieces)

    def heading_continuity(self):
        """max heading jump (rad) between consecutive moving pieces (holds are skipped)."""
        mv = [pc for pc in self.pieces if pc['kind'] != 'hold']
        def hd(pc, at_end):
            if pc['kind'] == 'line':
                d = pc['p1'] - pc['p0']
                return np.arctan2(d[1], d[0])
            a = pc['a0'] + (pc['da'] if at_end else 0.0)
            s = np.sign(pc['da'])
            return np.arctan2(s * np.cos(a), -s * np.sin(a))
        worst = 0.0
        for p, q in zip(mv[:-1], mv[1:]):
            j = abs((hd(q, False) - hd(p, True) + np.pi) % (2 * np.pi) - np.pi)
            worst = max(worst, j)
        return worst

    def min_radius_from_origin(self, n=200000):
        t = np.linspace(0, self.T, n)
        return float(np.min(np.hypot(*self.pos(t).T)))


def seg_dist(P, Q):
    """distance from origin to segments P[i]Q[i] (closed form)."""
    d = Q - P
    dd = np.einsum('ij,ij->i', d, d)
    with np.errstate(invalid='ignore', divide='ignore'):
        u = np.where(dd > 0, -np.einsum('ij,ij->i', P, d) / dd, 0.0)
    u = np.clip(u, 0.0, 1.0)
    X = P + u[:, None] * d
    return np.hypot(X[:, 0], X[:, 1])


def margin(pa, pb, dt=0.01, t=None, return_all=False):
    """max over common airborne time of (dist - R).  <= TOL  means always hidden."""
    Tc = min(pa.T, pb.T)
    if t is None:
        t = np.arange(0.0, Tc, dt)
    else:
        t = t[t < Tc]
    d = seg_dist(pa.pos(t), pb.pos(t)) - R
    k = int(np.argmax(d))
    if return_all:
        return d, t
    return float(d[k]), float(t[k])


def refine_margin(pa, pb, dt_coarse=0.01, dt_fine=0.001, width=1.0, ntop=20):
    """coarse scan, then 0.001 s sampling in windows around the ntop tightest moments."""
    d, t = margin(pa, pb, dt=dt_coarse, return_all=True)
    order = np.argsort(-d)[:ntop]
    best = (float(d.max()), float(t[np.argmax(d)]))
    Tc = min(pa.T, pb.T)
    for k in order:
        tt = np.arange(max(0.0, t[k] - width), min(Tc, t[k] + width), dt_fine)
        if tt.size == 0:
            continue
        m, tm = margin(pa, pb, t=tt)
        if m > best[0]:
            best = (m, tm)
    return best


# ---------------------------------------------------------------- route builders
def tangent_pts_from(P, r=R):
    """polar angles of the two tangent points from external point P."""
    d = np.hypot(*P)
    ph = np.arctan2(P[1], P[0])
    a = np.arccos(r / d)
    return ph + a, ph - a


def fillet_exit(beta, goal, ccw_big=False):
    """Drone rides the big circle (cw if not ccw_big) and leaves it at polar angle beta via a
    fillet of radius RMIN (externally tangent), then flies straight to goal.
    Returns (fillet arc piece, line piece)."""
    c = circ(beta, R + RMIN)
    turn = +1.0 if not ccw_big else -1.0       # fillet turn direction (opposite curvature)
    g0 = beta + np.pi
    D = np.hypot(*(goal - c))
    dl = np.arctan2(goal[1] - c[1], goal[0] - c[0])
    ac = np.arccos(RMIN / D)
    ge = dl - turn * ac
    sweep = ((ge - g0) * turn) % (2 * np.pi)
    if sweep > 2 * np.pi - 1e-9:
        sweep = 0.0
    pe = c + RMIN * np.array([np.cos(g0 + turn * sweep), np.sin(g0 + turn * sweep)])
    return arc(c, RMIN, g0, turn * sweep), line(pe, goal)


def fillet_entry(beta, start, ccw_big=False):
    """Drone flies straight from start, then a fillet of radius RMIN, joining the big circle at
    polar angle beta tangentially, riding it cw (default) afterwards.
    Returns (line piece, fillet arc piece)."""
    c = circ(beta, R + RMIN)
    turn = +1.0 if not ccw_big else -1.0
    gend = beta + np.pi
    D = np.hypot(*(start - c))
    dl = np.arctan2(start[1] - c[1], start[0] - c[0])
    ac = np.arccos(RMIN / D)
    gs = dl + turn * ac
    sweep = ((gend - gs) * turn) % (2 * np.pi)
    if sweep > 2 * np.pi - 1e-9:
        sweep = 0.0
    ps = c + RMIN * np.array([np.cos(gs), np.sin(gs)])
    return line(start, ps), arc(c, RMIN, gs, turn * sweep)


def route_A(beta=ALPHA_B, wait=0.0, hold_at=None, hold_dur=0.0, fillet=True, extra=None):
    """A: SA -> tangent to 120 deg -> ride cw to polar angle beta -> (fillet) -> SB.
    wait: point hold at start; hold_at: arc-length position of a point hold (idealised)."""
    p120 = circ(np.pi - ALPHA_A)
    pcs = []
    if wait > 0:
        pcs.append(hold(SA, wait))
    if extra:
        pcs += extra
    pcs.append(line(SA, p120))
    a_start = np.pi - ALPHA_A
    if fillet and abs(beta - ALPHA_B) > 1e-12:
        # small correction: fillet centre angle chosen = beta
        fa, fl = fillet_exit(beta, SB)
        pcs.append(arc([0, 0], R, a_start, beta - a_start))
        pcs += [fa, fl]
    else:
        pcs.append(arc([0, 0], R, a_start, beta - a_start))
        pcs.append(line(circ(beta), SB))
    if hold_at is not None and hold_dur > 0:
        pcs = insert_point_hold(pcs, hold_at, hold_dur)
    return Path(pcs)


def route_B(beta=-ALPHA_B, wait=0.0, hold_at=None, hold_dur=0.0, fillet=True, ride_extra=0.0):
    """B: SB -> straight to circle at polar angle beta (fillet) -> ride cw to 240 deg -> SA."""
    p240 = circ(-(np.pi - ALPHA_A))
    pcs = []
    if wait > 0:
        pcs.append(hold(SB, wait))
    if fillet and abs(beta + ALPHA_B) > 1e-12:
        fl, fa = fillet_entry(beta, SB)
        pcs += [fl, fa]
    else:
        pcs.append(line(SB, circ(beta)))
    a_end = -(np.pi - ALPHA_A)
    pcs.append(arc([0, 0], R, beta, a_end - beta - ride_extra))
    pcs.append(line(p240, SA))
    if hold_at is not None and hold_dur > 0:
        pcs = insert_point_hold(pcs, hold_at, hold_dur)
    return Path(pcs)


def insert_point_hold(pcs, s_hold, dur):
    """split the piece list at arc length s_hold and insert a point hold there."""
    out, s = [], 0.0
    done = False
    for pc in pcs:
        L = piece_len(pc)
        if not done and pc['kind'] != 'hold' and s + L >= s_hold:
            f = (s_hold - s) / L if L > 0 else 0.0
            if pc['kind'] == 'line':
                pm = pc['p0'] + f * (pc['p1'] - pc['p0'])
                a, b = line(pc['p0'], pm), line(pm, pc['p1'])
            else:
                am = pc['a0'] + f * pc['da']
                pm = pc['c'] + pc['r'] * np.array([np.cos(am), np.sin(am)])
                a, b = arc(pc['c'], pc['r'], pc['a0'], f * pc['da']), arc(pc['c'], pc['r'], am, (1 - f) * pc['da'])
            out += [a, hold(pm, dur), b]
            done = True
        else:
            out.append(pc)
        s += L
    return out


def loiter_at_start(start, heading, total_time, left=True):
    """replace a point hold at `start` by k full loops of one circle of radius r>=RMIN tangent to
    the heading at start (k as large as possible).  Returns list of arc pieces."""
    Ltot = total_time * V
    if Ltot <= 0:
        return []
    k = int(np.floor(Ltot / (2 * np.pi * RMIN)))
    if k < 1:
        raise ValueError('hold shorter than one minimum loop (18.85 s)')
    r = Ltot / (2 * np.pi * k)
    h = np.array([np.cos(heading), np.sin(heading)])
    nrm = np.array([-h[1], h[0]]) * (1 if left else -1)
    c = start + r * nrm
    a0 = np.arctan2(start[1] - c[1], start[0] - c[0])
    return [arc(c, r, a0, (1 if left else -1) * 2 * np.pi * k)]
