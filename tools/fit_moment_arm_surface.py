#!/usr/bin/env python3
"""Fit a moment-arm surface of the OpenSim MoBL-ARMS model over its whole range of motion.

tremorplan moment-arm surface fitter. It samples the (scaled) model uniformly over the ranges of its 7
independent coordinates q = (elv_angle, shoulder_elv, shoulder_rot, elbow_flexion, pro_sup, flexion,
deviation), records per posture each muscle's musculotendon length L and ``Muscle.computeMomentArm`` about
the coordinates it spans, and fits per muscle a polynomial L(q) whose negative gradient gives the moment arms,
r_k = -dL/dq_k, so lengths and moment arms are consistent by construction. tremorplan evaluates the result in
Rust (``tremorplan::surface``) in microseconds, without OpenSim.

Requires OpenSim's Python bindings (``pip install opensim==4.6``) and numpy. Reuses the moment-arm generator
(``tools/generate_moment_arms.py``: model loading and scaling, coupled-coordinate posing, scale-factor files).

Steps
-----
1. Model. Load the .osim file, scale it (``--scale-factors``, ``--uniform-scale``, exactly as the generator),
   read the ranges of the 7 independent coordinates (the fitted ranges), and find per muscle the coordinates it
   spans: those of the joints on the body-tree path between the bodies of its path points and wrap objects,
   dependent coordinates (the 13 couplers) replaced by the independent ones that drive them, plus the
   coordinates of its conditional and moving path points. Moment arms about other coordinates are 0.
2. Pieces. A ConditionalPathPoint that is active on [a, b] of a coordinate splits the muscle's domain at a and
   b (where inside the range): length and moment arms jump there (TMAJ and LAT1-3 about elv_angle and
   shoulder_rot, BRA about elbow_flexion, PT about pro_sup). Each piece (a box) gets its own polynomial;
   pieces where the point is active are listed first (OpenSim's active ranges are closed).
3. Samples. Three sets of postures drawn uniformly over the ranges with numpy's PCG64 generator seeded by
   ``--seed``: training, validation (term selection) and held-out (reported errors; never used in the fit).
   Per posture the dependent coordinates are set from their coupler functions (generator's ``set_pose``); L and
   computeMomentArm about the spanned coordinates are recorded, and L again on a copy of the model with every
   wrap object disabled. ``--workers`` processes (at most 2 here) evaluate chunks in order: deterministic.
4. Validity. A sample of a muscle is excluded (from fitting and from the held-out errors, counted separately)
   when a value is not finite or when OpenSim's wrapping fails: the wrapped path is more than
   ``--wrap-failure-mm`` (75 mm) longer than the same path with wrapping disabled (the path passes around a
   wrap object on the wrong side; lengths of such samples reach metres). The largest legitimate excess seen is
   about 61 mm (SUP around the radius).
5. Fit. Per muscle and piece, least squares in a tensor Legendre basis of the piece's locally normalized
   coordinates (well conditioned), on the moment-arm rows -dL/dq_k = r_k (weight 1) and the length rows L
   (weight ``--length-weight`` 0.1: a 10 mm length residual costs as much as a 1 mm moment-arm residual; lengths
   then fix the constant and regularize, but cannot pull the moment arms, which matter to the tremor model,
   towards -dL/dq where computeMomentArm differs from it, e.g. with moving path points). Huber weights
   (iteratively reweighted, threshold ``--huber-mm`` 1 mm on a sample's moment-arm residual norm): OpenSim's
   wrap switches make moment arms jump by tens of mm within a few degrees, and unweighted least squares would
   spread those jumps over the whole range. Coefficients are then converted exactly to monomials of the
   coordinates normalized over the fitted range, x_k = (2 q_k - (min_k + max_k)) / (max_k - min_k).
6. Terms. Candidate term sets per muscle: total degree in its spanned coordinates, or sums of polynomials of
   joint groups (shoulder; elbow and forearm; wrist), which the paths' segment structure makes additive, at
   several degrees. Each candidate is fitted on the training set and scored by its squared moment-arm error on
   the validation set (never by training error). One candidate per muscle is chosen to minimize the validation
   error of the muscles crossing the shoulder and of the others, each group's relative to its best, subject to
   an evaluation budget ``--cost-budget`` (multiply-adds of one evaluation of all moment arms; Lagrangian
   relaxation), then refitted on training + validation.
7. Outputs (no timestamps, no absolute paths; the same inputs give byte-identical files):
   ``--out-surface`` the surface (format in src/surface/mod.rs and below), ``--out-heldout`` the first
   ``--heldout-sample`` held-out postures with their computeMomentArm values and lengths (for tests), and
   ``--out-errors`` the per muscle x coordinate held-out error table.

Surface file format: ``#`` provenance lines, then records
``format,tremorplan-moment-arm-surface,1``; 7 x ``coordinate,NAME,MIN_RAD,MAX_RAD``; 50 x
``muscle,NAME,SPANNED (space-separated),PIECES``; per piece ``piece,MUSCLE,ID,LO_1,HI_1,...,LO_7,HI_7`` (rad);
per term ``term,MUSCLE,PIECE,P_1,...,P_7,COEFFICIENT``: L += COEFFICIENT * prod x_k^P_k (m).

Exit codes: 0 success, 1 error in inputs, 2 OpenSim or numpy not importable.

Example (from the repository root, ``../shared`` next to it; about 25 minutes on 2 cores)::

    python3 tools/fit_moment_arm_surface.py --osim ../shared/models/MOBL_ARMS_41.osim \\
        --scale-factors ../shared/models/effective_scale_factors.json
"""

import os

# One BLAS thread: deterministic sums (byte-identical output) and no oversubscription of a shared machine.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import itertools  # noqa: E402
import math  # noqa: E402
import multiprocessing  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import generate_moment_arms as gen  # noqa: E402

FITTER = "tremorplan tools/fit_moment_arm_surface.py v2"
FORMAT = "format,tremorplan-moment-arm-surface,1"
COORDS = gen.COORDS
MUSCLES = gen.MUSCLES
NC = len(COORDS)

# Joint groups for additive candidates (indices into COORDS).
SHOULDER = (0, 1, 2)
ELBOW_FOREARM = (3, 4)
WRIST = (5, 6)
SPLIT_TOLERANCE = 1e-4   # rad: a conditional range end this close to a coordinate's range end is no split

try:
    import numpy as np
except ImportError as _exc:  # pragma: no cover - reported at run time
    np = None
    _NUMPY_ERROR = _exc


# ----------------------------------------------------------------------------------------------
# model structure

def muscle_spans(osim, model):
    """Per muscle (MUSCLES order), the sorted indices of the independent coordinates it spans."""
    js = model.model.getJointSet()
    parent = {}
    for i in range(js.getSize()):
        j = js.get(i)
        child = j.getChildFrame().findBaseFrame().getName()
        parent[child] = (j.getParentFrame().findBaseFrame().getName(),
                         [j.get_coordinates(k).getName() for k in range(j.numCoordinates())])
    drivers = {dep.getName(): [c.getName() for c in indep] for dep, indep, _, _ in model.couplers}

    def independent(name, depth=0):
        if name in COORDS:
            return {name}
        if name in drivers and depth < 10:
            out = set()
            for d in drivers[name]:
                out |= independent(d, depth + 1)
            return out
        return set()          # locked or unconstrained coordinates outside the 7 (e.g. ground-thorax)

    def chain(body):
        out = [body]
        while out[-1] in parent:
            out.append(parent[out[-1]][0])
        return out

    spans = []
    for mus in model.muscles:
        gp = mus.getGeometryPath()
        bodies = set()
        coords = set()
        pps = gp.getPathPointSet()
        for i in range(pps.getSize()):
            p = pps.get(i)
            bodies.add(p.getParentFrame().findBaseFrame().getName())
            cp = osim.ConditionalPathPoint.safeDownCast(p)
            if cp is not None:
                coords |= independent(cp.getCoordinate().getName())
            mp = osim.MovingPathPoint.safeDownCast(p)
            if mp is not None:
                for getter in ("getXCoordinate", "getYCoordinate", "getZCoordinate"):
                    try:
                        coords |= independent(getattr(mp, getter)().getName())
                    except Exception:
                        pass
        ws = gp.getWrapSet()
        for i in range(ws.getSize()):
            bodies.add(ws.get(i).getWrapObject().getFrame().findBaseFrame().getName())
        chains = [chain(b) for b in sorted(bodies)]
        common = set(chains[0]).intersection(*map(set, chains[1:]))
        for ch in chains:
            for b in ch:
                if b in common:
                    break
                for c in parent[b][1]:
                    coords |= independent(c)
        spans.append(sorted(COORDS.index(c) for c in coords))
    return spans


def conditional_splits(osim, model, ranges):
    """Per muscle, {coordinate index: [(lo, hi) of the active ranges]} of its conditional path points."""
    out = []
    for mus in model.muscles:
        pps = mus.getGeometryPath().getPathPointSet()
        act = {}
        for i in range(pps.getSize()):
            cp = osim.ConditionalPathPoint.safeDownCast(pps.get(i))
            if cp is None:
                continue
            name = cp.getCoordinate().getName()
            if name not in COORDS:
                raise gen.InputError("%s: conditional path point on coordinate %s, which is not one of the "
                                     "7 independent coordinates" % (mus.getName(), name))
            k = COORDS.index(name)
            rng = (cp.get_range(0), cp.get_range(1))
            if rng not in act.setdefault(k, []):
                act[k].append(rng)
        out.append(act)
    return out


def pieces_of(active, ranges, grid=None):
    """Boxes (lo[7], hi[7]) of a muscle's pieces, active intervals first (see the module docstring).

    ``grid`` (per coordinate, default 1) further cuts coordinate k into ``grid[k]`` equal intervals; a grid cut
    closer than a third of an interval to a conditional cut is dropped (no slivers)."""
    per_coord = []
    for k in range(NC):
        lo, hi = ranges[k]
        n_grid = grid[k] if grid else 1
        if k not in active and n_grid == 1:
            per_coord.append([(lo, hi)])
            continue
        cuts = {lo, hi}
        for a, b in active.get(k, []):
            for v in (a, b):
                # the .osim file rounds ranges (-1.65806 vs -95.00000003 deg): no slivers at the range ends
                if lo + SPLIT_TOLERANCE < v < hi - SPLIT_TOLERANCE:
                    cuts.add(v)
        step = (hi - lo) / n_grid
        conditional = sorted(cuts)
        for i in range(1, n_grid):
            v = lo + i * step
            if all(abs(v - c) > step / 3 for c in conditional):
                cuts.add(v)
        cuts = sorted(cuts)
        ivs = list(zip(cuts[:-1], cuts[1:]))
        is_active = [any(a <= 0.5 * (u + v) <= b for a, b in active.get(k, [])) for u, v in ivs]
        per_coord.append([iv for iv, f in zip(ivs, is_active) if f] + [iv for iv, f in zip(ivs, is_active) if not f])
    boxes = []
    for combo in itertools.product(*per_coord):
        boxes.append(([c[0] for c in combo], [c[1] for c in combo]))
    return boxes


def piece_frame(box_lo, box_hi, centre, half, spanned):
    """A piece's box in global normalized coordinates (glo, ghi over all 7) and its local frame over the spanned
    coordinates: x_local = (x - b) / a."""
    glo = (np.array(box_lo) - centre) / half
    ghi = (np.array(box_hi) - centre) / half
    return glo, ghi, 0.5 * (ghi - glo)[spanned], 0.5 * (ghi + glo)[spanned]


def in_box(x, glo, ghi):
    """Which rows of x (N x 7, global normalized) lie in the closed box [glo, ghi] (1e-12 slack)."""
    return np.all((x >= glo - 1e-12) & (x <= ghi + 1e-12), axis=1)


def valid_samples(data, m, spanned, wrap_failure_m):
    """Which samples of muscle ``m`` count (step 4): ``data`` = (L, L without wrapping, moment arms N x 7 x 50),
    every value finite and the wrapped path at most ``wrap_failure_m`` longer than the unwrapped one."""
    L, N, R = data
    ok = np.isfinite(L[:, m]) & np.isfinite(N[:, m]) & np.isfinite(R[:, spanned, m]).all(1)
    return ok & (np.nan_to_num(L[:, m] - N[:, m], nan=np.inf) <= wrap_failure_m)


# ----------------------------------------------------------------------------------------------
# sampling (worker processes)

_W = {}


def _worker_init(osim_path, scale_path, uniform):
    osim = gen.import_opensim()
    try:
        osim.Logger.setLevelString("error")
    except Exception:
        pass
    body_scales = gen.read_scale_factors(scale_path)[0] if scale_path else {}
    model = gen.OsimModel(osim, osim_path, body_scales, uniform)
    nowrap = gen.OsimModel(osim, osim_path, body_scales, uniform)
    bodies = nowrap.model.getBodySet()
    for i in range(bodies.getSize()):
        ws = bodies.get(i).getWrapObjectSet()
        for j in range(ws.getSize()):
            ws.get(j).set_active(False)
    nowrap.state = nowrap.model.initSystem()
    _W.update(model=model, nowrap=nowrap, spans=muscle_spans(osim, model))


def _worker_eval(task):
    qs, full = task
    model, nowrap, spans = _W["model"], _W["nowrap"], _W["spans"]
    n = len(qs)
    lengths = np.empty((n, len(MUSCLES)))
    lengths_nowrap = np.empty((n, len(MUSCLES)))
    arms = np.zeros((n, NC, len(MUSCLES)))
    for i, q in enumerate(qs):
        pose = dict(zip(COORDS, (float(v) for v in q)))
        model.set_pose(pose)
        st = model.state
        for m, mus in enumerate(model.muscles):
            lengths[i, m] = mus.getLength(st)
            cs = range(NC) if full else spans[m]
            for k in cs:
                arms[i, k, m] = mus.computeMomentArm(st, model.coords[COORDS[k]])
        nowrap.set_pose(pose)
        for m, mus in enumerate(nowrap.muscles):
            lengths_nowrap[i, m] = mus.getLength(nowrap.state)
    return lengths, lengths_nowrap, arms


def sample(args, postures, full_first, label):
    """(L, L without wrapping, moment arms N x 7 x 50) at the postures, in order."""
    chunk = 50
    tasks = [(postures[i:i + chunk], i < full_first) for i in range(0, len(postures), chunk)]
    t0 = time.time()
    if args.workers <= 1:
        _worker_init(args.osim, args.scale_factors, args.uniform_scale)
        results = [_worker_eval(t) for t in tasks]
    else:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(args.workers, initializer=_worker_init,
                      initargs=(args.osim, args.scale_factors, args.uniform_scale)) as pool:
            results = pool.map(_worker_eval, tasks, chunksize=1)
    sys.stderr.write("sampled %d %s postures in %.0f s\n" % (len(postures), label, time.time() - t0))
    return (np.concatenate([r[0] for r in results]), np.concatenate([r[1] for r in results]),
            np.concatenate([r[2] for r in results]))


# ----------------------------------------------------------------------------------------------
# polynomial machinery

def legendre_tables(nmax):
    """Coefficients of P_n in powers of x: table[n][j]."""
    t = [[1.0], [0.0, 1.0]]
    for n in range(1, nmax):
        a = [0.0] + [(2 * n + 1) / (n + 1) * c for c in t[n]]
        b = [n / (n + 1) * c for c in t[n - 1]] + [0.0, 0.0]
        t.append([u - v for u, v in zip(a, b)])
    return t[:nmax + 1]


def legendre(x, nmax):
    """P_0..P_nmax and their derivatives at x (arrays (nmax+1) x N)."""
    p = np.zeros((nmax + 1, x.size))
    d = np.zeros((nmax + 1, x.size))
    p[0] = 1.0
    if nmax >= 1:
        p[1] = x
        d[1] = 1.0
    for n in range(1, nmax):
        p[n + 1] = ((2 * n + 1) * x * p[n] - n * p[n - 1]) / (n + 1)
        d[n + 1] = d[n - 1] + (2 * n + 1) * p[n]
    return p, d


def term_set(spanned, blocks):
    """Exponent tuples (over the spanned coordinates) of a sum of total-degree polynomials per block."""
    out = set()
    for coords, degree in blocks:
        idx = [spanned.index(c) for c in coords]
        for total in range(degree + 1):
            for combo in itertools.combinations_with_replacement(idx, total):
                p = [0] * len(spanned)
                for c in combo:
                    p[c] += 1
                out.add(tuple(p))
    return sorted(out, key=lambda p: (sum(p), tuple(-v for v in p)))


def design(xl, exps):
    """Legendre tensor design at local coordinates xl (N x n): values V (N x T), derivatives D[j] (N x T)."""
    n = xl.shape[1]
    nmax = max(max(e) for e in exps)
    tabs = [legendre(xl[:, j], nmax) for j in range(n)]
    e = np.array(exps)
    V = np.ones((xl.shape[0], len(exps)))
    for j in range(n):
        V *= tabs[j][0][e[:, j]].T
    D = []
    for j in range(n):
        Dj = np.ones_like(V)
        for k in range(n):
            Dj *= (tabs[k][1] if k == j else tabs[k][0])[e[:, k]].T
        D.append(Dj)
    return V, D


def fit_piece(xl, L, R, exps, dxdq, length_weight, huber, iterations, tukey=None):
    """Huber-weighted least squares; xl local coordinates (N x n), R moment arms (N x n), dxdq (n,).

    Normal equations in the (well-conditioned) Legendre basis, columns scaled to unit diagonal. ``tukey`` (m,
    default none; tools/shoulder_refits.py): ``iterations`` more reweightings with Tukey bisquare weights of that
    scale after the Huber ones."""
    V, D = design(xl, exps)
    n = xl.shape[1]
    for j in range(n):
        D[j] *= -dxdq[j]          # rows of r_j = -dL/dq_j
    w = np.ones(xl.shape[0])
    lw2 = length_weight ** 2
    c = None
    total = iterations + 1 + (iterations if tukey else 0)
    for it in range(total):
        G = lw2 * (V.T @ (V * w[:, None]))
        rhs = lw2 * (V.T @ (w * L))
        for j in range(n):
            G += D[j].T @ (D[j] * w[:, None])
            rhs += D[j].T @ (w * R[:, j])
        scale = np.sqrt(np.diag(G))
        scale[scale == 0] = 1.0
        c = np.linalg.solve(G / np.outer(scale, scale), rhs / scale) / scale
        norm = np.sqrt(sum((D[j] @ c - R[:, j]) ** 2 for j in range(n)))
        if tukey and it >= iterations:
            w = (1.0 - np.minimum(norm / tukey, 1.0) ** 2) ** 2
        else:
            w = np.where(norm <= huber, 1.0, huber / np.maximum(norm, 1e-300))
    return c


def predict_local(xl, exps, c, dxdq):
    V, D = design(xl, exps)
    return V @ c, np.stack([-dxdq[j] * (D[j] @ c) for j in range(xl.shape[1])], axis=1)


def to_global_monomials(exps, coef, spanned, box_lo, box_hi):
    """Legendre coefficients in piece-local coordinates -> {7-tuple exponents: coefficient} in global x."""
    nmax = max(max(e) for e in exps)
    leg = legendre_tables(nmax)
    n = len(spanned)
    # per coordinate: local power j -> global powers (binomial expansion of ((x - b) / a)^j)
    local = {}
    for e, c in zip(exps, coef):
        parts = [[(j, leg[p][j]) for j in range(p + 1) if leg[p][j] != 0.0] for p in e]
        for combo in itertools.product(*parts):
            key = tuple(j for j, _ in combo)
            v = c
            for _, a in combo:
                v *= a
            local[key] = local.get(key, 0.0) + v
    out = {}
    for key, c in local.items():
        parts = []
        for j, p in enumerate(key):
            a, b = 0.5 * (box_hi[j] - box_lo[j]), 0.5 * (box_hi[j] + box_lo[j])
            parts.append([(i, math.comb(p, i) * (-b) ** (p - i) / a ** p) for i in range(p + 1)])
        for combo in itertools.product(*parts):
            g = [0] * NC
            v = c
            for j, (i, f) in enumerate(combo):
                g[spanned[j]] = i
                v *= f
            g = tuple(g)
            out[g] = out.get(g, 0.0) + v
    return out


def eval_global(terms, x, spanned, inv_half):
    """Lengths and moment arms (about the spanned coordinates) of {exps7: coef} at global x (N x 7)."""
    N = x.shape[0]
    L = np.zeros(N)
    R = np.zeros((N, len(spanned)))
    maxp = max(max(e) for e in terms) + 1
    pw = np.ones((NC, maxp + 1, N))
    for k in range(NC):
        for p in range(1, maxp + 1):
            pw[k, p] = pw[k, p - 1] * x[:, k]
    for e, c in terms.items():
        v = np.ones(N)
        for k in spanned:
            v = v * pw[k, e[k]]
        L += c * v
        for j, k in enumerate(spanned):
            if e[k] > 0:
                d = e[k] * np.ones(N)
                for kk in spanned:
                    d = d * pw[kk, e[kk] - 1 if kk == k else e[kk]]
                R[:, j] -= c * inv_half[k] * d
    return L, R


# ----------------------------------------------------------------------------------------------
# candidates and selection

def shoulder_grid(n):
    """The grid of ``n`` equal intervals in each of the shoulder's coordinates (7-tuple of counts)."""
    return tuple(n if k in SHOULDER else 1 for k in range(NC))


NO_GRID = shoulder_grid(1)


def candidates(spanned):
    """Candidate (term structure, grid): structures are lists of (block coordinates, degree); a grid cuts each
    shoulder coordinate into equal intervals, one polynomial per box (``pieces_of``)."""
    out = [(c, NO_GRID) for c in structures(spanned)]
    s = tuple(spanned)
    sh = tuple(c for c in s if c in SHOULDER)
    ef = tuple(c for c in s if c in ELBOW_FOREARM)
    if sh:
        # the shoulder's moment arms vary steeply (tens of mm over some tens of degrees) and its wrap objects
        # make kinks and jumps: boxes with lower degrees beat one polynomial of any degree
        for n, degrees in ((2, (6, 8)), (3, (5, 6)), (4, (4, 5, 6)), (5, (4, 5))):
            for d in degrees:
                out.append(([(sh, d)] + ([(ef, 6)] if ef else []), shoulder_grid(n)))
    return out


def structures(spanned):
    """Candidate term structures: lists of (block coordinates, degree)."""
    s = tuple(spanned)
    sh = tuple(c for c in s if c in SHOULDER)
    ef = tuple(c for c in s if c in ELBOW_FOREARM)
    wr = tuple(c for c in s if c in WRIST)
    out = []
    if s == sh:                                   # shoulder muscles
        out += [[(s, d)] for d in (4, 6, 8, 10, 12)]
    elif sh:                                      # TRIlong, BIClong, BICshort: shoulder + elbow/forearm
        out += [[(sh, ds), (ef, df)] for ds in (8, 10, 12) for df in (6, 8)]
        out += [[(s, 6)]]
    elif len(s) <= 2 and not (ef and wr):         # one joint group
        out += [[(s, d)] for d in (4, 6, 8, 10, 12)]
    elif ef and wr:                               # forearm and wrist
        out += [[(s, d)] for d in ((4, 6) if len(s) == 4 else (4, 6, 8))]
        for d1 in (4, 6, 8):
            for d2 in (4, 6, 8, 10):
                out.append([(ef, d1), (wr, d2)])
                if 4 in ef and len(ef) > 1:
                    out.append([(ef, d1), ((4,) + wr, d2)])
    else:
        out += [[(s, d)] for d in (4, 6, 8)]
    unique = []
    for c in out:
        if c not in unique:
            unique.append(c)
    return unique


def structure_cost(exps, n):
    """Multiply-adds of one evaluation of the moment arms: one per (term, spanned coordinate it contains)."""
    return sum(1 for e in exps for j in range(n) if e[j] > 0)


def describe(structure, grid=NO_GRID):
    text = " + ".join("deg %d in (%s)" % (d, " ".join(COORDS[c] for c in cs)) for cs, d in structure)
    if tuple(grid) != NO_GRID:
        text += " on a %s grid" % " x ".join("%d" % grid[k] for k in SHOULDER)
    return text


def select(scores, budget, groups):
    """scores[m] = [(cost, sse)]: per muscle the candidate minimizing sum over the muscle groups (``groups[m]``)
    of the group's total validation error relative to the group's best, subject to sum cost <= budget
    (Lagrangian relaxation, bisection on the multiplier).

    Two groups, the muscles crossing the shoulder and the others: their errors differ 10-50 fold, and one
    absolute total would buy small shoulder gains with large relative losses at the elbow, forearm and wrist (at
    10000 multiply-adds it made their held-out RMS 2.6 times larger for a 5 % lower total); within a group the
    absolute error decides."""
    best = {}
    for m, s in enumerate(scores):
        best[groups[m]] = best.get(groups[m], 0.0) + min(sse for _, sse in s)

    def choose(mu):
        return [min(range(len(s)), key=lambda j: (s[j][1] / (best[groups[m]] or 1e-30) + mu * s[j][0], s[j][0]))
                for m, s in enumerate(scores)]

    def cost(ch):
        return sum(scores[m][j][0] for m, j in enumerate(ch))

    if cost(choose(0.0)) <= budget:
        return choose(0.0), 0.0
    lo, hi = 0.0, 1.0
    while cost(choose(hi)) > budget and hi < 1e12:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if cost(choose(mid)) > budget:
            lo = mid
        else:
            hi = mid
    return choose(hi), hi


# ----------------------------------------------------------------------------------------------
# output

def fmt_deg(rad):
    return "%.10g" % math.degrees(rad)


def write_text(path, text):
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(text.encode("utf-8"))


def main(argv=None):
    ap = argparse.ArgumentParser(description="Fit a moment-arm surface L(q) of an OpenSim model over its range "
                                             "of motion (tremorplan moment_arm_surface.csv).")
    ap.add_argument("--osim", required=True, help="OpenSim model file (MOBL_ARMS_41.osim)")
    ap.add_argument("--scale-factors", help="JSON of per-body-group scale factors (as the generator's)")
    ap.add_argument("--uniform-scale", type=float, default=1.0, help="extra uniform scale factor (default 1)")
    ap.add_argument("--seed", type=int, default=20250615, help="seed of the posture draws (default 20250615)")
    ap.add_argument("--train", type=int, default=16000, help="training postures (default 16000)")
    ap.add_argument("--validation", type=int, default=4000, help="validation postures (default 4000)")
    ap.add_argument("--heldout", type=int, default=3000, help="held-out postures (default 3000)")
    ap.add_argument("--heldout-sample", type=int, default=300,
                    help="held-out postures written to --out-heldout (default 300)")
    ap.add_argument("--workers", type=int, default=2, help="OpenSim processes (default 2)")
    ap.add_argument("--length-weight", type=float, default=0.1, help="weight of length rows (default 0.1)")
    ap.add_argument("--huber-mm", type=float, default=1.0, help="Huber threshold, mm (default 1)")
    ap.add_argument("--irls", type=int, default=5, help="reweighting iterations (default 5)")
    ap.add_argument("--wrap-failure-mm", type=float, default=75.0,
                    help="wrapping failure if the wrapped path is this much longer than unwrapped (default 75)")
    ap.add_argument("--cost-budget", type=int, default=10000,
                    help="multiply-adds of one evaluation of all moment arms (default 10000)")
    ap.add_argument("--max-muscle-terms", type=int, default=6000,
                    help="coefficients per muscle, pieces x terms (default 6000: keeps the file near 4 MB)")
    ap.add_argument("--out-surface", default="data/models/baker2025/moment_arm_surface.csv")
    ap.add_argument("--out-heldout", default="tests/data/moment_arm_surface_heldout.csv")
    ap.add_argument("--out-errors", default="data/surface/heldout_errors.csv")
    ap.add_argument("--scores-cache", help="JSON file: reuse the candidates' validation scores if it exists for "
                                           "the same samples and settings, else write them there (development)")
    ap.add_argument("--samples-cache", help="npz file: reuse the OpenSim samples if it exists for the same "
                                            "inputs, else write them there (development)")
    args = ap.parse_args(argv)
    t_start = time.time()

    if np is None:
        sys.stderr.write("error: numpy is not importable (%s)\n" % _NUMPY_ERROR)
        return 2
    try:
        if not (math.isfinite(args.uniform_scale) and args.uniform_scale > 0):
            raise gen.InputError("--uniform-scale must be positive")
        if min(args.train, args.validation, args.heldout) < 1 or args.heldout_sample > args.heldout:
            raise gen.InputError("sample counts must be positive and --heldout-sample <= --heldout")
        if not os.path.isfile(args.osim):
            raise gen.InputError("model file %s not found" % args.osim)
        body_scales, scale_table = ({}, [])
        if args.scale_factors:
            body_scales, scale_table = gen.read_scale_factors(args.scale_factors)
    except (gen.InputError, OSError, ValueError) as exc:
        sys.stderr.write("error: %s\n" % exc)
        return 1
    osim = gen.import_opensim()
    try:
        osim.Logger.setLevelString("error")
    except Exception:
        pass
    try:
        model = gen.OsimModel(osim, args.osim, body_scales, args.uniform_scale)
        ranges = [model.coordinate_range(c) for c in COORDS]
        spans = muscle_spans(osim, model)
        active = conditional_splits(osim, model, ranges)
    except gen.InputError as exc:
        sys.stderr.write("error: %s\n" % exc)
        return 1

    lo = np.array([r[0] for r in ranges])
    hi = np.array([r[1] for r in ranges])
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    inv_half = 1.0 / half

    # 3. samples
    gen_rng = np.random.default_rng(args.seed)
    counts = (args.train, args.validation, args.heldout)
    sets = [lo + gen_rng.random((n, NC)) * (hi - lo) for n in counts]
    model_sha = gen.sha256_of(args.osim)
    scale_sha = gen.sha256_of(args.scale_factors) if args.scale_factors else "none"
    key = hashlib.sha256(repr((model_sha, scale_sha, args.uniform_scale, args.seed, counts,
                               osim.GetVersion())).encode()).hexdigest()
    data = None
    if args.samples_cache and os.path.isfile(args.samples_cache):
        z = np.load(args.samples_cache)
        if str(z["key"]) == key:
            data = [(z["L%d" % i], z["N%d" % i], z["R%d" % i]) for i in range(3)]
            sys.stderr.write("reusing samples from %s\n" % args.samples_cache)
    t_sample = time.time()
    if data is None:
        n_full = min(100, args.heldout)   # held-out postures with all 350 moment arms (spanning check)
        data = [sample(args, sets[0], 0, "training"), sample(args, sets[1], 0, "validation"),
                sample(args, sets[2], n_full, "held-out")]
        if args.samples_cache:
            np.savez(args.samples_cache, key=key,
                     **{"%s%d" % (k, i): d[j] for i, d in enumerate(data) for j, k in enumerate("LNR")})
    t_sample = time.time() - t_sample

    # 4. validity
    thr = args.wrap_failure_mm * 1e-3

    def valid(d, m):
        return valid_samples(d, m, spans[m], thr)

    # spanning check on the held-out postures with all moment arms
    n_full = min(100, args.heldout)
    span_violations = []
    for m in range(len(MUSCLES)):
        ok = valid(data[2], m)[:n_full]
        others = [k for k in range(NC) if k not in spans[m]]
        if others:
            mx = np.abs(data[2][2][:n_full][ok][:, others, m]).max(initial=0.0)
            if mx > 1e-6:
                span_violations.append("%s %.3g mm" % (MUSCLES[m], mx * 1e3))

    xs = [(s - centre) / half for s in sets]

    # 5-6. candidates on training, scored on validation
    t_fit = time.time()
    scores = []
    score_key = hashlib.sha256(repr((key, args.length_weight, args.huber_mm, args.irls, args.wrap_failure_mm,
                                     FITTER)).encode()).hexdigest()
    cached = None
    if args.scores_cache and os.path.isfile(args.scores_cache):
        with open(args.scores_cache, "r", encoding="utf-8") as fh:
            z = json.load(fh)
        if z.get("key") == score_key:
            cached = [[(c, e, [(tuple(b), d) for b, d in cand], n, g) for c, e, cand, n, g in sc]
                      for sc in z["scores"]]
            sys.stderr.write("reusing candidate scores from %s\n" % args.scores_cache)
    for m, name in enumerate(MUSCLES):
        if cached is not None:
            scores.append(cached[m])
            continue
        sp = spans[m]
        n = len(sp)
        cands = candidates(sp)
        sc = []
        for cand, grid in cands:
            exps = term_set(sp, cand)
            sse, nval, okfit = 0.0, 0, True
            pieces = pieces_of(active[m], ranges, grid)
            for blo, bhi in pieces:
                glo, ghi, a, b = piece_frame(blo, bhi, centre, half, sp)
                tr = valid(data[0], m) & in_box(xs[0], glo, ghi)
                if tr.sum() * (n + 1) < 3 * len(exps):
                    okfit = False
                    break
                c = fit_piece((xs[0][tr][:, sp] - b) / a, data[0][0][tr, m], data[0][2][tr][:, sp, m], exps,
                              inv_half[sp] / a, args.length_weight, args.huber_mm * 1e-3, args.irls)
                va = valid(data[1], m) & in_box(xs[1], glo, ghi)
                _, rp = predict_local((xs[1][va][:, sp] - b) / a, exps, c, inv_half[sp] / a)
                sse += float(((rp - data[1][2][va][:, sp, m]) ** 2).sum())
                nval += int(va.sum()) * n
            if okfit:
                sc.append((structure_cost(exps, n) + len(pieces), sse, cand, nval, list(grid)))
        if not sc:
            sys.stderr.write("error: %s: too few valid training samples in a piece for any candidate; "
                             "increase --train\n" % name)
            return 1
        scores.append(sc)
        best = min(sc, key=lambda s: s[1])
        sys.stderr.write("%-8s %d candidates; best validation RMS %.3f mm (%s)\n"
                         % (name, len(sc), 1e3 * math.sqrt(best[1] / max(best[3], 1)), describe(best[2], best[4])))
    if args.scores_cache and cached is None:
        with open(args.scores_cache, "w", encoding="utf-8") as fh:
            json.dump({"key": score_key, "scores": [[[c, e, [[list(b), d] for b, d in cand], n, g]
                                                      for c, e, cand, n, g in sc] for sc in scores]}, fh)
    groups = [int(any(k in SHOULDER for k in spans[m])) for m in range(len(MUSCLES))]
    # the size of the file: at most --max-muscle-terms coefficients per muscle (pieces x terms)
    for m in range(len(MUSCLES)):
        kept = [s for s in scores[m] if len(pieces_of(active[m], ranges, s[4])) * len(term_set(spans[m], s[2]))
                <= args.max_muscle_terms]
        if not kept:
            sys.stderr.write("error: %s: no candidate within --max-muscle-terms %d\n" % (MUSCLES[m],
                                                                                         args.max_muscle_terms))
            return 1
        scores[m] = kept
    choice, mu = select([[(s[0], s[1]) for s in sc] for sc in scores], args.cost_budget, groups)
    # the trade-off the budget makes: total validation RMS against the evaluation cost
    tradeoff = []
    for budget in (5000, 7500, 10000, 15000, 20000, 30000, 10 ** 9):
        ch, _ = select([[(s[0], s[1]) for s in sc] for sc in scores], budget, groups)
        sse = sum(scores[m][j][1] for m, j in enumerate(ch))
        nval = sum(scores[m][j][3] for m, j in enumerate(ch))
        tradeoff.append("%s %.3f mm" % ("unlimited" if budget == 10 ** 9 else "%d" % budget,
                                        1e3 * math.sqrt(sse / nval)))
    sys.stderr.write("validation RMS by budget (multiply-adds): %s\n" % ", ".join(tradeoff))

    # refit the chosen structures on training + validation
    surface = []        # per muscle: list of (box lo, box hi, {exps7: coef})
    chosen = []
    for m, name in enumerate(MUSCLES):
        sp = spans[m]
        cand, grid = scores[m][choice[m]][2], tuple(scores[m][choice[m]][4])
        exps = term_set(sp, cand)
        chosen.append((cand, len(exps), scores[m][choice[m]], grid))
        pieces = []
        for blo, bhi in pieces_of(active[m], ranges, grid):
            glo, ghi, a, b = piece_frame(blo, bhi, centre, half, sp)
            x = np.concatenate([xs[0], xs[1]])
            L = np.concatenate([data[0][0], data[1][0]])
            R = np.concatenate([data[0][2], data[1][2]])
            ok = np.concatenate([valid(data[0], m), valid(data[1], m)])
            ok &= in_box(x, glo, ghi)
            c = fit_piece((x[ok][:, sp] - b) / a, L[ok, m], R[ok][:, sp, m], exps, inv_half[sp] / a,
                          args.length_weight, args.huber_mm * 1e-3, args.irls)
            terms = to_global_monomials(exps, c, sp, glo[sp], ghi[sp])
            terms = {e: float(v) + 0.0 for e, v in sorted(terms.items()) if v != 0.0}
            pieces.append((blo, bhi, terms))
        surface.append(pieces)
    t_fit = time.time() - t_fit

    # 7. held-out errors, from the coefficients as written
    xh = xs[2]
    L_h, N_h, R_h = data[2]
    err = np.full((args.heldout, NC, len(MUSCLES)), np.nan)
    len_err = np.full((args.heldout, len(MUSCLES)), np.nan)
    excluded = np.zeros(len(MUSCLES), dtype=int)
    for m in range(len(MUSCLES)):
        sp = spans[m]
        ok = valid(data[2], m)
        excluded[m] = int((~ok).sum())
        done = np.zeros(args.heldout, dtype=bool)
        for blo, bhi, terms in surface[m]:
            inb = np.all((sets[2] >= np.array(blo)) & (sets[2] <= np.array(bhi)), axis=1) & ~done
            done |= inb
            idx = np.where(inb & ok)[0]
            if idx.size:
                lp, rp = eval_global(terms, xh[idx], sp, inv_half)
                e = np.full((idx.size, NC), np.nan)
                e[:, sp] = rp - R_h[idx][:, sp, m]
                err[idx, :, m] = e
                len_err[idx, m] = lp - L_h[idx, m]
    entries = np.concatenate([err[:, spans[m], m][~np.isnan(err[:, spans[m], m]).any(1)].ravel()
                              for m in range(len(MUSCLES))])
    overall_rms = 1e3 * math.sqrt(float(np.mean(entries ** 2)))
    overall_max = 1e3 * float(np.max(np.abs(entries)))
    n_entries = entries.size
    n_excluded_entries = int(sum(excluded[m] * len(spans[m]) for m in range(len(MUSCLES))))
    per_coord = []
    for k in range(NC):
        v = np.concatenate([err[:, k, m][~np.isnan(err[:, k, m])] for m in range(len(MUSCLES)) if k in spans[m]])
        per_coord.append((1e3 * math.sqrt(float(np.mean(v ** 2))), 1e3 * float(np.abs(v).max()), v.size))
    rows = []
    for m in range(len(MUSCLES)):
        for k in spans[m]:
            v = err[:, k, m]
            good = ~np.isnan(v)
            ref = R_h[good, k, m]
            i = int(np.nanargmax(np.abs(v)))
            rows.append((MUSCLES[m], COORDS[k], int(good.sum()), int(excluded[m]),
                         1e3 * math.sqrt(float(np.mean(v[good] ** 2))),
                         1e3 * float(np.percentile(np.abs(v[good]), 95)), 1e3 * float(np.abs(v[good]).max()),
                         1e3 * math.sqrt(float(np.mean(ref ** 2))), sets[2][i]))
    worst = sorted(rows, key=lambda r: -r[4])[:5]
    median_abs = 1e3 * float(np.median(np.abs(entries)))
    p95_abs = 1e3 * float(np.percentile(np.abs(entries), 95))
    len_rms = [1e3 * math.sqrt(float(np.nanmean(len_err[:, m] ** 2))) for m in range(len(MUSCLES))]
    total_cost = sum(c[2][0] for c in chosen)
    n_terms = sum(len(t) for pieces in surface for _, _, t in pieces)

    # provenance
    model_line = "model: %s sha256=%s" % (os.path.basename(args.osim), model_sha)
    if args.scale_factors:
        scale_line = "scale factors: %s sha256=%s; uniform scale %r" % (
            os.path.basename(args.scale_factors), scale_sha, args.uniform_scale)
    else:
        scale_line = "scale factors: none; uniform scale %r" % args.uniform_scale
    header = [
        "tremorplan moment-arm surface of the OpenSim MoBL-ARMS model: per muscle and piece a polynomial L(q) (m) "
        "of the normalized coordinates x_k = (2 q_k - (min_k + max_k)) / (max_k - min_k); moment arms "
        "r_k = -dL/dq_k (m) about the 7 independent coordinates",
        "generator: %s (model loading, scaling and posing from %s)" % (FITTER, gen.GENERATOR),
        model_line,
        scale_line,
    ] + ["scale group %s (%s): %s" % (g, " ".join(b), " ".join(repr(v * args.uniform_scale) for v in f))
         for g, b, f in scale_table] + [
        "opensim: %s; numpy: %s" % (osim.GetVersion(), np.__version__),
        "seed: %d (numpy PCG64); postures uniform over the fitted ranges: training %d, validation %d, "
        "held-out %d (held-out never used in the fit)" % (args.seed, args.train, args.validation, args.heldout),
        "fitted ranges (deg): " + ", ".join("%s [%s, %s]" % (c, fmt_deg(a), fmt_deg(b))
                                            for c, (a, b) in zip(COORDS, ranges)),
        "samples per muscle: L and computeMomentArm about the spanned coordinates (dependent coordinates set "
        "from their couplers); excluded where not finite or where wrapping fails (wrapped path more than %g mm "
        "longer than with every wrap object disabled)" % args.wrap_failure_mm,
        "excluded held-out postures per muscle: " + ", ".join(
            "%s %d" % (MUSCLES[m], excluded[m]) for m in range(len(MUSCLES)) if excluded[m]),
        "fit: per piece, least squares on moment-arm rows -dL/dq_k = r_k (weight 1) and length rows (weight %g), "
        "Huber weights (threshold %g mm on a sample's moment-arm residual norm, %d reweightings), tensor "
        "Legendre basis, converted exactly to monomials" % (args.length_weight, args.huber_mm, args.irls),
        "terms: per muscle the candidate (total degree, or sums of joint-group polynomials) minimizing the validation "
        "moment-arm error of the muscles crossing the shoulder and of the others, each relative to its best, "
        "subject to %d multiply-adds per evaluation (Lagrange multiplier %.4g); "
        "chosen: %d multiply-adds, %d terms; refitted on training + validation" % (
            args.cost_budget, mu, total_cost, n_terms),
        "validation RMS by evaluation budget (multiply-adds): " + ", ".join(tradeoff),
        "held-out errors (%d postures, %d muscle-coordinate entries, %d excluded): RMS %.3f mm, median |e| "
        "%.3f mm, 95th percentile %.3f mm, max %.2f mm" % (args.heldout, n_entries, n_excluded_entries,
                                                           overall_rms, median_abs, p95_abs, overall_max),
        "held-out RMS (max) per coordinate, mm: " + ", ".join(
            "%s %.3f (%.2f)" % (COORDS[k], per_coord[k][0], per_coord[k][1]) for k in range(NC)),
        "worst muscle-coordinate held-out RMS, mm: " + ", ".join("%s/%s %.3f" % (r[0], r[1], r[4]) for r in worst),
        "per muscle x coordinate held-out errors: data/surface/heldout_errors.csv",
        "format: format,tremorplan-moment-arm-surface,1; coordinate,NAME,MIN_RAD,MAX_RAD (7, in order); "
        "muscle,NAME,SPANNED,PIECES (50); piece,MUSCLE,ID,LO_1,HI_1,...,LO_7,HI_7 (rad; a q on a shared "
        "boundary belongs to the first listed piece); term,MUSCLE,PIECE,P_1,...,P_7,COEFFICIENT "
        "(L += COEFFICIENT * prod x_k^P_k, m)",
    ]
    lines = ["# " + h for h in header]
    lines.append(FORMAT)
    for c, (a, b) in zip(COORDS, ranges):
        lines.append("coordinate,%s,%r,%r" % (c, float(a), float(b)))
    for m, name in enumerate(MUSCLES):
        lines.append("muscle,%s,%s,%d" % (name, " ".join(COORDS[k] for k in spans[m]), len(surface[m])))
    for m, name in enumerate(MUSCLES):
        for i, (blo, bhi, terms) in enumerate(surface[m]):
            lines.append("piece,%s,%d,%s" % (name, i + 1, ",".join("%r,%r" % (float(a), float(b))
                                                                    for a, b in zip(blo, bhi))))
            for e, v in sorted(terms.items(), key=lambda t: (sum(t[0]), tuple(-p for p in t[0]))):
                lines.append("term,%s,%d,%s,%r" % (name, i + 1, ",".join(str(p) for p in e), v))
    write_text(args.out_surface, "\n".join(lines) + "\n")

    # held-out sample for tests
    cols = ["posture"] + COORDS + ["%s/%s" % (MUSCLES[m], COORDS[k]) for m in range(len(MUSCLES))
                                   for k in spans[m]] + ["L/%s" % n for n in MUSCLES]
    out = ["# Held-out postures of %s (not used in its fit): the first %d of %d, drawn uniformly over the "
           "fitted ranges with seed %d" % (os.path.basename(args.out_surface), args.heldout_sample, args.heldout,
                                           args.seed),
           "# generator: %s; %s; %s; opensim %s" % (FITTER, model_line, scale_line, osim.GetVersion()),
           "# columns: posture index; the 7 coordinates (rad); MUSCLE/COORDINATE = computeMomentArm (m) about "
           "each coordinate the muscle spans; L/MUSCLE = musculotendon length (m). A muscle's cells are empty "
           "where its sample is excluded (wrapping failure or not finite)",
           ",".join(cols)]
    for i in range(args.heldout_sample):
        cells = [str(i)] + [repr(float(v)) for v in sets[2][i]]
        oks = [bool(valid(data[2], m)[i]) for m in range(len(MUSCLES))]
        for m in range(len(MUSCLES)):
            for k in spans[m]:
                cells.append("%.10g" % R_h[i, k, m] if oks[m] else "")
        cells += ["%.10g" % L_h[i, m] if oks[m] else "" for m in range(len(MUSCLES))]
        out.append(",".join(cells))
    write_text(args.out_heldout, "\n".join(out) + "\n")

    # error table
    et = ["# Held-out errors of %s (surface - OpenSim computeMomentArm) on %d postures drawn uniformly over the "
          "fitted ranges (seed %d), not used in the fit; generator %s" % (
              os.path.basename(args.out_surface), args.heldout, args.seed, FITTER),
          "# valid = postures compared; excluded = postures where OpenSim's value is not finite or its wrapping "
          "fails; reference_rms_mm = RMS of OpenSim's moment arm; worst_* = coordinates (deg) of the largest error",
          "# overall: RMS %.3f mm, max %.2f mm over %d entries" % (overall_rms, overall_max, n_entries),
          "muscle,coordinate,valid,excluded,rms_mm,p95_mm,max_mm,reference_rms_mm,length_rms_mm,"
          + ",".join("worst_%s_deg" % c for c in COORDS)]
    for r in rows:
        m = MUSCLES.index(r[0])
        et.append("%s,%s,%d,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%s" % (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7],
                                                              len_rms[m], ",".join("%.2f" % math.degrees(v)
                                                                                   for v in r[8])))
    write_text(args.out_errors, "\n".join(et) + "\n")

    sys.stderr.write("\n".join(header[-6:-2]) + "\n")
    if span_violations:
        sys.stderr.write("note: computeMomentArm about coordinates a muscle does not span (valid samples): %s\n"
                         % ", ".join(span_violations))
    for m, name in enumerate(MUSCLES):
        cand, t, s, grid = chosen[m]
        sys.stderr.write("%-8s %s; %d terms x %d pieces; cost %d; length RMS %.2f mm\n"
                         % (name, describe(cand, grid), t, len(surface[m]), s[0], len_rms[m]))
    sys.stderr.write("sampling %.0f s, fitting %.0f s, total %.0f s\n" % (t_sample, t_fit, time.time() - t_start))
    return 0


if __name__ == "__main__":
    sys.exit(main())
