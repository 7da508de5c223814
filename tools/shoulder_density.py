#!/usr/bin/env python3
"""What it would take to reach 0.3 mm at the shoulder: distance to OpenSim's jumps, sampling density (issue 20).

tremorplan shoulder-density study. ``tools/shoulder_refits.py`` showed that the surface's shoulder error is bias
at the fitter's 16000 training postures; this tool measures what more samples and finer pieces would buy, and how
much of the error sits near OpenSim's length jumps. Five subcommands:

1. ``scan`` (OpenSim + numpy): at the fitter's 3000 held-out postures (same seed and draws as
   ``tools/fit_moment_arm_surface.py``), every muscle's length L at 1-deg offsets -15..15 deg along each of the
   shoulder's three coordinates (NaN outside a coordinate's range). Cached as ``CACHE/heldout_NNNN.npz`` chunks of
   50 postures (a rerun resumes).
2. ``lengths`` (OpenSim + numpy): every muscle's L (no moment arms, no unwrapped path) at ``--count`` postures
   drawn uniformly over the fitted ranges with numpy's PCG64 seeded by ``--seed`` (default 20261225, not the
   fitter's), cached as ``CACHE/lengths_NNNN.npz`` chunks of 2000. A length costs no ``computeMomentArm`` calls:
   this is the cheap way to sample densely.
3. ``lattice`` (OpenSim + numpy): every muscle's L on a regular lattice over the shoulder's three coordinates at
   ``--step-deg`` spacing at most (their fitted ranges, ends included; the elbow at 90 deg, the other
   coordinates at 0: the lattice serves only the muscles that span the shoulder alone), cached as
   ``CACHE/lattice_NNNN.npz`` chunks of 2000 and ``CACHE/axes.npz``.
4. ``refine`` (OpenSim + numpy): around each held-out posture where a ``lattice`` leaves a trustworthy shoulder
   entry to the surface (no ENO stencil within ``--threshold`` mm of third difference), every muscle's L on the
   6 x 6 x 6 nodes of that lattice refined by each of ``--factors`` (its steps divided by the factor, so its
   nodes are among them), the other coordinates as in ``lattice``: the nodes a refinement of the lattice next to
   OpenSim's discontinuities would add there. Cached as ``CACHE/need.npz`` (the postures) and
   ``CACHE/xF/lengths_NNNN.npz`` chunks of 2000 per factor F.
5. ``analyse`` (numpy only), from the classifier's cache (``tools/classify_reference.py sample``: the held-out
   classes, ``computeMomentArm`` and the surface's errors), the fitter's samples cache and the two caches above:
   - per distance d, the held-out RMS over trustworthy shoulder entries whose posture has no length jump (second
     difference of L at 1 deg above 1 mm, the classifier's rule) within d deg along any shoulder coordinate;
   - a local, non-parametric reference for what the fitter's samples can resolve: per held-out trustworthy entry
     of a muscle crossing the shoulder, a weighted local linear regression of the moment arms on the k = 20
     nearest valid training + validation samples (in the muscle's coordinates, rad), at 5000, 10000 and 20000
     samples;
   - length-only fits of ``--muscles`` (shoulder-only muscles): per cell of a ``--grids`` grid over the shoulder's
     coordinates, a total-degree ``--degree`` Legendre polynomial L fitted to the cell's length-only samples (with
     a 10 % overlap; Huber weights at 0.2 mm on the length residual), moment arms -dL/dq, scored on the held-out
     trustworthy entries, at ``--counts`` samples;
   - lattice interpolation of every shoulder-only muscle (``--lattice-cache``, one or more caches): moment arms as
     -dL/dq of a cubic Lagrange interpolant of the lattice's L, the 4 x 4 x 4 stencil chosen per posture among the
     27 shifted stencils that contain its cell as the one with the smallest largest third difference (an ENO rule:
     the smoothest stencil avoids a jump if one can); a node is bad where L is missing or more than 0.15 m from the
     muscle's median (wrap failures: TMIN's length reaches 1 km). Where the chosen stencil's largest third
     difference exceeds a threshold (``--lattice-thresholds``, mm) the lattice is not used and the surface's value
     stands; the held-out trustworthy RMS is split into the entries the lattice serves and the others, the served
     ones also by distance to the nearest discontinuity of L or of its slope in the scan (``--scan-cache``; a
     third difference at 1 deg over the step above the classifier's 1 mm) against ``computeMomentArm`` and
     against -dL/dq by the classifier's differences; the three muscles that cross the elbow too (their L at the
     lattice's one elbow posture: their shoulder moment arms if L separates) and the shoulder's joint group as the
     issue scores it (every trustworthy entry about the shoulder's coordinates, lattice or surface);
   - with ``--refine-cache`` (and the one ``--lattice-cache`` it refines): the shoulder's joint group again, each
     refinement in ascending factor serving (ENO, the same threshold) the entries the coarser levels left, and
     what refining every rough cell of the whole lattice would store (per muscle, the share of rough cells, and
     the refined lengths their blocks add).
   Prints every number ``tools/README.md`` ("What more samples buy") quotes.

Example (repository root, ``../shared`` next to it; ``scan`` about 15 minutes, ``lengths`` 200000 about 7 minutes,
``lattice`` at 4 deg (155760 nodes) about 4.5 minutes on 2 quiet cores)::

    /tmp/osenv/bin/python tools/shoulder_density.py scan --osim ../shared/models/MOBL_ARMS_41.osim \\
        --scale-factors ../shared/models/effective_scale_factors.json --cache /tmp/shoulder_scan
    /tmp/osenv/bin/python tools/shoulder_density.py lengths --osim ../shared/models/MOBL_ARMS_41.osim \\
        --scale-factors ../shared/models/effective_scale_factors.json --cache /tmp/shoulder_lengths --count 200000
    /tmp/osenv/bin/python tools/shoulder_density.py lattice --osim ../shared/models/MOBL_ARMS_41.osim \\
        --scale-factors ../shared/models/effective_scale_factors.json --cache /tmp/shoulder_lattice4 --step-deg 4
    /tmp/osenv/bin/python tools/shoulder_density.py analyse --classes-cache /tmp/ma_cache \\
        --samples-cache /tmp/fit/samples.npz --scan-cache /tmp/shoulder_scan --lengths-cache /tmp/shoulder_lengths \\
        --lattice-cache /tmp/shoulder_lattice4
    # at 3 deg (338184 nodes), refined around the postures it leaves to the surface (850 postures: 183600 lengths
    # per factor, about 6.5 minutes each)
    /tmp/osenv/bin/python tools/shoulder_density.py lattice --osim ../shared/models/MOBL_ARMS_41.osim \\
        --scale-factors ../shared/models/effective_scale_factors.json --cache /tmp/shoulder_lattice3 --step-deg 3
    /tmp/osenv/bin/python tools/shoulder_density.py refine --osim ../shared/models/MOBL_ARMS_41.osim \\
        --scale-factors ../shared/models/effective_scale_factors.json --classes-cache /tmp/ma_cache \\
        --lattice-cache /tmp/shoulder_lattice3 --cache /tmp/shoulder_refine --factors 3,6
    python3 tools/shoulder_density.py analyse --classes-cache /tmp/ma_cache --lattice-cache /tmp/shoulder_lattice3 \\
        --lattice-thresholds 1 --refine-cache /tmp/shoulder_refine
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import glob  # noqa: E402
import itertools  # noqa: E402
import math  # noqa: E402
import multiprocessing  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np  # noqa: E402

import classify_reference as cr  # noqa: E402

SHOULDER = (0, 1, 2)
SCAN_OFFSETS = tuple(range(-15, 16))     # deg
SCAN_CHUNK = 50
LENGTHS_CHUNK = 2000
JUMP_M = 1e-3                            # the classifier's rule: a second difference of L at 1 deg above 1 mm
KNN = 20
WRAP_FAILURE_M = 0.075                   # the fitter's default --wrap-failure-mm
LATTICE_BAD_M = 0.15                     # a lattice node this far from the muscle's median length is a wrap failure
LATTICE_REST_DEG = (90.0, 0.0, 0.0, 0.0)  # elbow, pro_sup, flexion, deviation at the lattice's nodes
STENCIL = 4                              # cubic Lagrange interpolation
ENO_SHIFTS = (-1, 0, 1)                  # a stencil's shift from the centred one, per axis


# ----------------------------------------------------------------------------------------------
# sampling (worker processes; the classifier's initializer loads, scales and poses the model)

def _scan_eval(task):
    path, qs = task
    if os.path.isfile(path):
        return path
    model, ranges = cr._W["model"], cr._W["ranges"]
    lines = np.full((len(qs), len(SHOULDER), len(SCAN_OFFSETS), cr.NM), np.nan)
    for i, q in enumerate(qs):
        pose = dict(zip(cr.COORDS, (float(v) for v in q)))
        for a, k in enumerate(SHOULDER):
            for j, off in enumerate(SCAN_OFFSETS):
                v = float(q[k]) + math.radians(off)
                if not ranges[k][0] <= v <= ranges[k][1]:
                    continue
                p = dict(pose)
                p[cr.COORDS[k]] = v
                model.set_pose(p)
                for m, mus in enumerate(model.muscles):
                    lines[i, a, j, m] = mus.getLength(model.state)
    np.savez(path + ".tmp.npz", lines=lines, q=np.asarray(qs))
    os.replace(path + ".tmp.npz", path)
    return path


def _lengths_eval(task):
    path, qs = task
    if os.path.isfile(path):
        return path
    model = cr._W["model"]
    L = np.empty((len(qs), cr.NM))
    for i, q in enumerate(qs):
        model.set_pose(dict(zip(cr.COORDS, (float(v) for v in q))))
        for m, mus in enumerate(model.muscles):
            L[i, m] = mus.getLength(model.state)
    np.savez(path + ".tmp.npz", L=L, q=np.asarray(qs))
    os.replace(path + ".tmp.npz", path)
    return path


def lattice_axes(ranges, step_deg):
    """Nodes (rad) along each shoulder coordinate: both ends of its range and equal steps of at most step_deg.

    Never beyond the range: outside it the model describes nothing (its coupled coordinates and path points are
    fitted within the ranges)."""
    out = []
    for k in SHOULDER:
        lo, hi = ranges[k]
        out.append(np.linspace(lo, hi, int(math.ceil(math.degrees(hi - lo) / step_deg - 1e-9)) + 1))
    return out


def fitted_ranges(args):
    gen = cr.gen
    osim = gen.import_opensim()
    osim.Logger.setLevelString("error")
    scales = gen.read_scale_factors(args.scale_factors)[0] if args.scale_factors else {}
    model = gen.OsimModel(osim, args.osim, scales, 1.0)
    return [model.coordinate_range(c) for c in cr.COORDS]


def run_pool(args, worker, tasks):
    todo = [t for t in tasks if not os.path.isfile(t[0])]
    sys.stderr.write("%d chunks, %d to do\n" % (len(tasks), len(todo)))
    t0 = time.time()
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(args.workers, initializer=cr._init, initargs=(args.osim, args.scale_factors)) as pool:
        for i, p in enumerate(pool.imap(worker, todo, chunksize=1)):
            sys.stderr.write("%s (%d/%d, %.0f s)\n" % (p, i + 1, len(todo), time.time() - t0))
    return 0


def cmd_scan(args):
    qs = cr.postures(fitted_ranges(args))["heldout"]
    os.makedirs(args.cache, exist_ok=True)
    tasks = [(os.path.join(args.cache, "heldout_%04d.npz" % (i // SCAN_CHUNK)), qs[i:i + SCAN_CHUNK])
             for i in range(0, len(qs), SCAN_CHUNK)]
    return run_pool(args, _scan_eval, tasks)


def cmd_lattice(args):
    axes = lattice_axes(fitted_ranges(args), args.step_deg)
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(SHOULDER))
    qs = np.hstack([nodes, np.tile(np.radians(LATTICE_REST_DEG), (len(nodes), 1))])
    os.makedirs(args.cache, exist_ok=True)
    np.savez(os.path.join(args.cache, "axes.npz"), **{"a%d" % a: v for a, v in enumerate(axes)})
    tasks = [(os.path.join(args.cache, "lattice_%04d.npz" % (i // LENGTHS_CHUNK)), qs[i:i + LENGTHS_CHUNK])
             for i in range(0, len(qs), LENGTHS_CHUNK)]
    sys.stderr.write("%d nodes (%s)\n" % (len(nodes), " x ".join(str(len(a)) for a in axes)))
    return run_pool(args, _lengths_eval, tasks)


def cmd_lengths(args):
    ranges = fitted_ranges(args)
    lo, hi = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
    qs = lo + np.random.default_rng(args.seed).random((args.count, cr.NC)) * (hi - lo)
    os.makedirs(args.cache, exist_ok=True)
    tasks = [(os.path.join(args.cache, "lengths_%04d.npz" % (i // LENGTHS_CHUNK)), qs[i:i + LENGTHS_CHUNK])
             for i in range(0, len(qs), LENGTHS_CHUNK)]
    return run_pool(args, _lengths_eval, tasks)


# ----------------------------------------------------------------------------------------------
# analysis (numpy only)

def rms_mm(v):
    return 1e3 * math.sqrt(float(np.mean(v ** 2))) if v.size else float("nan")


def load_chunks(cache, prefix, keys):
    files = sorted(f for f in glob.glob(os.path.join(cache, prefix + "_*.npz")) if not f.endswith(".tmp.npz"))
    if not files:
        raise SystemExit("error: no %s_*.npz chunks in %s (run the %s subcommand first)" % (
            prefix, cache, {"heldout": "scan"}.get(prefix, prefix)))
    parts = [np.load(f) for f in files]
    return {k: np.concatenate([p[k] for p in parts]) for k in keys}


def jump_distance(scan, spans, cls, err):
    """Held-out RMS over trustworthy shoulder entries by distance to the nearest length jump along the shoulder's
    axes; returns the distances (``length_jump_distance``)."""
    dist = length_jump_distance(scan)
    n = dist.shape[0]
    E, D = [], []
    for m in range(cr.NM):
        for k in spans[m]:
            if k in SHOULDER:
                t = cls[:n, k, m] == 0
                E.append(err[:n][t, k, m])
                D.append(dist[t, m])
    E, D = np.concatenate(E), np.concatenate(D)
    print("jump distance (%d held-out postures scanned +-15 deg along the shoulder's coordinates): trustworthy "
          "shoulder entries %d, RMS %.3f mm" % (n, E.size, rms_mm(E)))
    for d in (3, 5, 8, 10, 15):
        s = D > d
        print("  no jump within %2d deg: %5.1f %% of the entries, RMS %.3f mm (the others %.3f mm)" % (
            d, 100 * s.mean(), rms_mm(E[s]), rms_mm(E[~s])))
    big = np.abs(E) > 2e-3
    print("  of the %d entries with error > 2 mm, %.1f %% lie within 15 deg of a jump" % (
        big.sum(), 100 * np.mean(np.isfinite(D[big]))))
    return dist


def length_jump_distance(scan):
    """Per scanned posture and muscle, the distance (deg) along the shoulder's axes to the nearest length jump (the
    classifier's rule: a second difference of L at 1 deg above 1 mm); inf where none lies within the scan."""
    lines = scan["lines"]
    second = np.abs(lines[:, :, 2:, :] - 2 * lines[:, :, 1:-1, :] + lines[:, :, :-2, :])
    jump = np.nan_to_num(second, nan=0.0) > JUMP_M
    centre = np.abs(np.array(SCAN_OFFSETS[1:-1], dtype=float))
    return np.where(jump, centre[None, None, :, None], np.inf).min(axis=2).min(axis=1)


def discontinuity_distance(scan):
    """Per scanned posture and muscle, the distance (deg) along the shoulder's axes to the nearest discontinuity of
    L or of its slope (a third difference of L at 1 deg, over the step, above the classifier's KINK_MM: a length
    jump or a kink); inf where none lies within the scan."""
    import classify_analysis as ca
    lines = scan["lines"]
    third = np.abs(lines[:, :, 3:, :] - 3 * lines[:, :, 2:-1, :] + 3 * lines[:, :, 1:-2, :] - lines[:, :, :-3, :])
    hit = np.nan_to_num(third, nan=0.0) / math.radians(1.0) > ca.KINK_MM * 1e-3
    centre = np.abs(np.array(SCAN_OFFSETS[1:-2], dtype=float) + 0.5)
    return np.where(hit, centre[None, None, :, None], np.inf).min(axis=2).min(axis=1)


def training_samples(samples_cache, ranges):
    """The fitter's training + validation postures (its seed and draws) and their samples."""
    lo, hi = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
    rng = np.random.default_rng(cr.SEED)
    sets = [lo + rng.random((n, cr.NC)) * (hi - lo) for n in cr.COUNTS]
    z = np.load(samples_cache)
    return (np.concatenate(sets[:2]), np.concatenate([z["L0"], z["L1"]]), np.concatenate([z["N0"], z["N1"]]),
            np.concatenate([z["R0"], z["R1"]]))


def local_linear(spans, cls, qh, Rh, err, train, counts):
    """The k-nearest-neighbour local linear reference at several sample counts."""
    Q, L, N, R = train
    for count in counts:
        ek, es = [], []
        for m in range(cr.NM):
            sp = spans[m]
            if not any(k in SHOULDER for k in sp):
                continue
            q, l_, n_, r = Q[:count], L[:count, m], N[:count, m], R[:count][:, sp, m]
            ok = np.isfinite(l_) & np.isfinite(n_) & np.isfinite(r).all(1) & (
                np.nan_to_num(l_ - n_, nan=np.inf) <= WRAP_FAILURE_M)
            qm, rm = q[ok][:, sp], r[ok]
            shoulder = [j for j, k in enumerate(sp) if k in SHOULDER]
            trust = np.stack([cls[:, k, m] == 0 for k in sp], axis=1)
            pred = np.full((qh.shape[0], len(sp)), np.nan)
            for i in np.where(trust[:, shoulder].any(axis=1))[0]:
                d2 = np.sum((qm - qh[i, sp]) ** 2, axis=1)
                nb = np.argpartition(d2, KNN)[:KNN]
                X = np.hstack([np.ones((KNN, 1)), qm[nb] - qh[i, sp]])
                w = np.exp(-d2[nb] / (np.max(d2[nb]) + 1e-12))
                pred[i] = np.linalg.lstsq(X * w[:, None], rm[nb] * w[:, None], rcond=None)[0][0]
            for j in shoulder:
                k = sp[j]
                t = trust[:, j]
                ek.append(pred[t, j] - Rh[t, k, m])
                es.append(err[t, k, m])
        ek, es = np.concatenate(ek), np.concatenate(es)
        print("local linear regression on the %d nearest of %d training + validation samples: held-out trustworthy "
              "shoulder RMS %.3f mm (the surface %.3f mm)" % (KNN, count, rms_mm(ek), rms_mm(es)))


def length_fit(fit, m, spans, ranges, lengths, count, grid, degree, cls, qh, Rh):
    """Cell-wise length-only polynomial fit of a shoulder-only muscle; held-out trustworthy moment-arm errors."""
    sp = spans[m]
    lo, hi = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    x = (lengths["q"][:count] - centre) / half
    L = lengths["L"][:count, m]
    xh = (qh - centre) / half
    exps = fit.term_set(sp, [(tuple(sp), degree)])
    pred = np.full((qh.shape[0], len(sp)), np.nan)
    edges = np.linspace(-1.0, 1.0, grid + 1)
    for cell in np.ndindex(*(grid,) * len(sp)):
        glo = np.array([edges[c] for c in cell])
        ghi = np.array([edges[c + 1] for c in cell])
        a, b = 0.5 * (ghi - glo), 0.5 * (ghi + glo)
        pad = 0.1 * a
        sel = np.all((x[:, sp] >= glo - pad) & (x[:, sp] <= ghi + pad), axis=1) & np.isfinite(L)
        if sel.sum() < 3 * len(exps):
            return None          # too few samples for the cell's terms: the fit would be underdetermined
        V, _ = fit.design((x[sel][:, sp] - b) / a, exps)
        w = np.ones(sel.sum())
        for _ in range(4):
            c = np.linalg.lstsq(V * w[:, None], L[sel] * w, rcond=None)[0]
            res = np.abs(V @ c - L[sel])
            w = np.sqrt(np.where(res <= 2e-4, 1.0, 2e-4 / np.maximum(res, 1e-300)))
        inside = np.all((xh[:, sp] >= glo) & (xh[:, sp] <= ghi), axis=1) & np.isnan(pred[:, 0])
        pred[inside] = fit.predict_local((xh[inside][:, sp] - b) / a, exps, c, (1.0 / half[sp]) / a)[1]
    e = np.concatenate([pred[cls[:, k, m] == 0, j] - Rh[cls[:, k, m] == 0, k, m] for j, k in enumerate(sp)])
    return rms_mm(e), 1e3 * float(np.median(np.abs(e))), 1e3 * float(np.percentile(np.abs(e), 95)), e.size


def lagrange(t, nodes):
    """Cubic Lagrange weights and their derivatives (per step) at t (N,) on integer nodes (N x STENCIL)."""
    n = len(t)
    w, dw = np.ones((n, STENCIL)), np.zeros((n, STENCIL))
    for j in range(STENCIL):
        others = [k for k in range(STENCIL) if k != j]
        for k in others:
            w[:, j] *= (t - nodes[:, k]) / (j - k)
            term = np.full(n, 1.0 / (j - k))
            for l_ in others:
                if l_ != k:
                    term *= (t - nodes[:, l_]) / (j - l_)
            dw[:, j] += term
    return w, dw


def load_lattice(cache):
    """The lattice's axes (rad) and L (m, nodes x muscles), wrap-failure nodes NaN."""
    z = np.load(os.path.join(cache, "axes.npz"))
    axes = [z["a%d" % a] for a in range(len(SHOULDER))]
    shape = tuple(len(a) for a in axes)
    L = load_chunks(cache, "lattice", ("L",))["L"]
    if L.shape[0] != int(np.prod(shape)):
        raise SystemExit("error: %s holds %d of the lattice's %d nodes (rerun the lattice subcommand)" % (
            cache, L.shape[0], int(np.prod(shape))))
    L = L.reshape(shape + (cr.NM,))
    return axes, np.where(np.abs(L - np.nanmedian(L, axis=(0, 1, 2))) > LATTICE_BAD_M, np.nan, L)


def eno_axes(t, shape, steps):
    """Per shoulder axis and stencil shift (-1, 0, 1): the stencil's nodes, Lagrange weights and derivative weights
    (per rad) at lattice coordinates t (one (N,) array per axis)."""
    per_axis = {}
    for a in range(len(SHOULDER)):
        for s in ENO_SHIFTS:
            first = np.clip(np.floor(t[a]).astype(int) - 1 + s, 0, shape[a] - STENCIL)
            nodes = first[:, None] + np.arange(STENCIL)[None, :]
            w, dw = lagrange(t[a], nodes.astype(float))
            per_axis[a, s] = (nodes, w, dw / steps[a])
    return per_axis


def eno_arms(values, per_axis):
    """ENO cubic interpolation of one muscle's L: ``values(n0, n1, n2)`` gives the stencil's L (N x 4 x 4 x 4);
    returns the moment arms -dL/dq (N x 3, m) of the smoothest of the 27 stencils and its roughness (its largest
    third difference, m; inf where a node is missing)."""
    best, best_rough = None, None
    for combo in itertools.product(ENO_SHIFTS, repeat=len(SHOULDER)):
        (n0, w0, d0), (n1, w1, d1), (n2, w2, d2) = (per_axis[a, s] for a, s in enumerate(combo))
        V = values(n0[:, :, None, None], n1[:, None, :, None], n2[:, None, None, :])
        third = [np.abs(np.diff(V, 3, axis=a + 1)).max(axis=(1, 2, 3)) for a in range(len(SHOULDER))]
        r = np.nan_to_num(np.max(third, axis=0), nan=np.inf)
        r = r + 1e-15 * sum(abs(s) for s in combo)      # ties go to the centred stencil
        arms = np.stack([-np.einsum("nabc,na,nb,nc->n", V, d0, w1, w2),
                         -np.einsum("nabc,na,nb,nc->n", V, w0, d1, w2),
                         -np.einsum("nabc,na,nb,nc->n", V, w0, w1, d2)], axis=1)
        if best is None:
            best, best_rough = arms, r
        else:
            better = r < best_rough
            best[better], best_rough = arms[better], np.minimum(r, best_rough)
    return best, best_rough


def lattice_muscles(spans):
    """The shoulder-only muscles and the muscles that cross the elbow too (the lattice holds their L at one elbow
    posture only, which serves their shoulder moment arms if L separates into a shoulder and an elbow part)."""
    return ([m for m in range(cr.NM) if list(spans[m]) == list(SHOULDER)],
            [m for m in range(cr.NM) if set(SHOULDER) < set(spans[m])])


def lattice_predict(axes, L, qh, muscles):
    """Per muscle, the lattice's ENO moment arms and roughness at the postures qh."""
    shape, steps = L.shape[:3], [a[1] - a[0] for a in axes]
    per_axis = eno_axes([(qh[:, k] - axes[a][0]) / steps[a] for a, k in enumerate(SHOULDER)], shape, steps)
    out = {}
    for m in muscles:
        out[m] = eno_arms(lambda n0, n1, n2: L[n0, n1, n2, m], per_axis)
    return out


def lattice_fit(cache, spans, cls, err, qh, Rh, thresholds, fd=None, disc=None):
    """ENO lattice interpolation of the shoulder-only muscles, the surface where no stencil is smooth enough.
    With ``fd`` (-dL/dq by the classifier's differences) and ``disc`` (``discontinuity_distance``), the entries the
    lattice serves split by distance to OpenSim's nearest discontinuity, against both references. Returns the
    lattice's axes, L and fit (``lattice_predict``)."""
    axes, L = load_lattice(cache)
    shape, steps = L.shape[:3], [a[1] - a[0] for a in axes]
    muscles, crossing = lattice_muscles(spans)
    print("lattice at %s deg (%s nodes): %d shoulder-only muscles" % (
        "/".join("%.2f" % math.degrees(s) for s in steps), " x ".join(str(n) for n in shape), len(muscles)))
    fitted = lattice_predict(axes, L, qh, muscles + crossing)
    pred, rough = {m: v[0] for m, v in fitted.items()}, {m: v[1] for m, v in fitted.items()}
    for threshold in thresholds:
        used_e, used_s, other_s, rows = [], [], [], []
        for m in muscles:
            use = rough[m] <= threshold * 1e-3
            e_m, s_m = [], []
            for a, k in enumerate(SHOULDER):
                t = cls[:, k, m] == 0
                e = np.where(use[t], pred[m][t, a] - Rh[t, k, m], err[t, k, m])
                used_e.append(e[use[t]]), used_s.append(err[t, k, m][use[t]]), other_s.append(e[~use[t]])
                e_m.append(e), s_m.append(err[t, k, m])
            rows.append("%s %.2f (%.2f)" % (cr.MUSCLES[m], rms_mm(np.concatenate(e_m)), rms_mm(np.concatenate(s_m))))
        ue, us, os_ = np.concatenate(used_e), np.concatenate(used_s), np.concatenate(other_s)
        print("  stencils up to %g mm third difference: the lattice serves %.1f %% of %d trustworthy entries at RMS "
              "%.3f mm (the surface there %.3f), the surface the rest at %.3f; together %.3f mm (the surface alone "
              "%.3f)" % (threshold, 100 * ue.size / (ue.size + os_.size), ue.size + os_.size, rms_mm(ue), rms_mm(us),
                         rms_mm(os_), rms_mm(np.concatenate([ue, os_])), rms_mm(np.concatenate([us, os_]))))
        print("    per muscle, mm (surface alone): " + ", ".join(rows), flush=True)
        rows = []
        for m in crossing:
            use = rough[m] <= threshold * 1e-3
            e, e_s = [], []
            for a, k in enumerate(SHOULDER):
                t = (cls[:, k, m] == 0) & use
                e.append(pred[m][t, a] - Rh[t, k, m]), e_s.append(err[t, k, m])
            rows.append("%s %.3f (%.3f) on %.1f %%" % (
                cr.MUSCLES[m], rms_mm(np.concatenate(e)), rms_mm(np.concatenate(e_s)),
                100.0 * np.mean([use[cls[:, k, m] == 0].mean() for k in SHOULDER])))
        print("    muscles crossing the elbow too, their shoulder moment arms where the lattice serves them, mm "
              "(the surface there): " + ", ".join(rows))
        # the shoulder's joint group as the issue scores it: every trustworthy entry about the shoulder's
        # coordinates, the lattice where it serves, the surface elsewhere
        served, rest = [], []
        for m in muscles + crossing:
            use = rough[m] <= threshold * 1e-3
            for a, k in enumerate(SHOULDER):
                t = cls[:, k, m] == 0
                served.append(pred[m][t & use, a] - Rh[t & use, k, m]), rest.append(err[t & ~use, k, m])
        served, rest = np.concatenate(served), np.concatenate(rest)
        total = np.concatenate([served, rest])
        print("    the shoulder's joint group (%d trustworthy entries): the lattice serves %.1f %% at %.3f mm, the "
              "surface the other %.1f %% at %.3f mm, which carry %.0f %% of the squared error; together %.3f mm" % (
                  total.size, 100.0 * served.size / total.size, rms_mm(served), 100.0 * rest.size / total.size,
                  rms_mm(rest), 100.0 * float((rest ** 2).sum() / (total ** 2).sum()), rms_mm(total)))
        if fd is None or disc is None:
            continue
        n = disc.shape[0]
        for d in (0, 3, 5, 10, 15):
            lr, lf, sr, cnt, tot = [], [], [], 0, 0
            for m in muscles:
                use = rough[m][:n] <= threshold * 1e-3
                for a, k in enumerate(SHOULDER):
                    t = cls[:n, k, m] == 0
                    tot += int(t.sum())
                    sel = t & use & (disc[:, m] > d)
                    cnt += int(sel.sum())
                    lr.append(pred[m][:n][sel, a] - Rh[:n][sel, k, m])
                    lf.append(pred[m][:n][sel, a] - fd[:n][sel, k, m])
                    sr.append(err[:n][sel, k, m])
            lr, lf, sr = np.concatenate(lr), np.concatenate(lf), np.concatenate(sr)
            print("    served, %s: %.1f %% of the trustworthy entries, lattice - computeMomentArm RMS %.3f mm, "
                  "lattice - (-dL/dq) %.3f mm (the surface - computeMomentArm %.3f)" % (
                      "every entry" if d == 0 else "no discontinuity of L or its slope within %d deg" % d,
                      100.0 * cnt / tot, rms_mm(lr), rms_mm(lf[np.isfinite(lf)]), rms_mm(sr)), flush=True)
    return axes, L, fitted


REFINE_BLOCK = 6                         # refined nodes per axis around a posture: its cell's 27 ENO stencils


def unserved_postures(fitted, cls, threshold_m):
    """The postures where the lattice's fit (``lattice_predict``) leaves a trustworthy shoulder entry of a muscle
    it holds to the surface (no stencil's third difference within ``threshold_m``)."""
    need = np.zeros(cls.shape[0], dtype=bool)
    for m, (_, rough) in fitted.items():
        for k in SHOULDER:
            need |= (cls[:, k, m] == 0) & (rough > threshold_m)
    return need


def refined_blocks(axes, qh, factor):
    """Per posture, the 6 x 6 x 6 nodes of the lattice refined ``factor`` times (each step divided by it, so the
    lattice's nodes are among them) around it: the nodes (rad, N x 6 x 6 x 6 x 3), the posture's coordinates in
    its block (one (N,) array per axis) and the refined steps (rad)."""
    per_axis, t, steps = [], [], []
    for a, k in enumerate(SHOULDER):
        h = (axes[a][1] - axes[a][0]) / factor
        n = (len(axes[a]) - 1) * factor + 1
        u = (qh[:, k] - axes[a][0]) / h
        first = np.clip(np.floor(u) - 2, 0, n - REFINE_BLOCK)
        per_axis.append(axes[a][0] + h * (first[:, None] + np.arange(REFINE_BLOCK)[None, :]))
        t.append(u - first)
        steps.append(h)
    B = REFINE_BLOCK
    nodes = np.stack([np.broadcast_to(per_axis[0][:, :, None, None], (len(qh), B, B, B)),
                      np.broadcast_to(per_axis[1][:, None, :, None], (len(qh), B, B, B)),
                      np.broadcast_to(per_axis[2][:, None, None, :], (len(qh), B, B, B))], axis=-1)
    return nodes, t, steps


def held_out_classes(args):
    """The classifier's held-out classes and errors against the committed surface (numpy only)."""
    import classify_analysis as ca
    ranges, spans, pieces, _ = ca.read_surface(args.surface)
    lo, hi = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
    held = ca.load_set(args.classes_cache, "heldout")
    if held is None:
        raise SystemExit("error: no held-out chunks in %s (run tools/classify_reference.py sample)" % args.classes_cache)
    return ranges, spans, ca.classify(held, ranges, spans, pieces, 0.5 * (lo + hi), 2.0 / (hi - lo))


def cmd_refine(args):
    _, spans, c = held_out_classes(args)
    axes, L = load_lattice(args.lattice_cache)
    muscles, crossing = lattice_muscles(spans)
    need = unserved_postures(lattice_predict(axes, L, c["q"], muscles + crossing), c["cls"], args.threshold * 1e-3)
    os.makedirs(args.cache, exist_ok=True)
    np.savez(os.path.join(args.cache, "need.npz"), need=need, threshold_mm=args.threshold)
    sys.stderr.write("%d held-out postures where the lattice leaves a trustworthy entry to the surface\n" % need.sum())
    for factor in (int(v) for v in args.factors.split(",")):
        nodes = refined_blocks(axes, c["q"][need], factor)[0].reshape(-1, len(SHOULDER))
        qs = np.hstack([nodes, np.tile(np.radians(LATTICE_REST_DEG), (len(nodes), 1))])
        out = os.path.join(args.cache, "x%d" % factor)
        os.makedirs(out, exist_ok=True)
        tasks = [(os.path.join(out, "lengths_%04d.npz" % (i // LENGTHS_CHUNK)), qs[i:i + LENGTHS_CHUNK])
                 for i in range(0, len(qs), LENGTHS_CHUNK)]
        run_pool(args, _lengths_eval, tasks)
    return 0


def refinement_storage(L, muscles, threshold_m, factors):
    """What refining every rough cell of the whole lattice would store: per muscle, the cells where no ENO stencil
    is smooth (its cell's 27 stencils all above ``threshold_m``, every node present), the cells with a missing node,
    and the refined nodes the rough cells' blocks add (each rough cell's refined nodes and 2 refined nodes around
    it, the lattice's own nodes not counted): (rough, missing, cells, [added per factor])."""
    from numpy.lib.stride_tricks import sliding_window_view as windows
    shape = L.shape[:3]
    cells = [n - 1 for n in shape]
    out = {}
    for m in muscles:
        stencil_rough = None
        for a in range(len(SHOULDER)):
            third = np.nan_to_num(np.abs(np.diff(L[..., m], 3, axis=a)), nan=np.inf)
            win = [STENCIL] * len(SHOULDER)
            win[a] = 1
            w = windows(third, win).max(axis=(-3, -2, -1))[tuple(slice(0, n - STENCIL + 1) for n in shape)]
            stencil_rough = w if stencil_rough is None else np.maximum(stencil_rough, w)
        best = np.full(cells, np.inf)
        for combo in itertools.product(ENO_SHIFTS, repeat=len(SHOULDER)):
            first = [np.clip(np.arange(cells[a]) - 1 + combo[a], 0, shape[a] - STENCIL) for a in range(len(SHOULDER))]
            best = np.minimum(best, stencil_rough[np.ix_(*first)])
        # a cell with a missing node (a wrap failure) serves no trustworthy entry of the lattice at any level:
        # counted apart, not refined
        rough = np.isfinite(best) & (best > threshold_m)
        missing = int(np.isinf(best).sum())
        added = []
        for factor in factors:
            # a refined node belongs to the rough cells' blocks if a rough cell lies within its reach on every axis
            reach = np.zeros([n * factor + 1 for n in cells], dtype=bool)
            for idx in np.argwhere(rough):
                reach[tuple(slice(max(i * factor - 2, 0), (i + 1) * factor + 3) for i in idx)] = True
            reach[::factor, ::factor, ::factor] = False
            added.append(int(reach.sum()))
        out[m] = (int(rough.sum()), missing, int(np.prod(cells)), added)
    return out


def refine_fit(refine_cache, lattice, spans, cls, err, qh, Rh, threshold_m, jump=None, disc=None):
    """The shoulder's joint group with the lattice refined around the postures it leaves to the surface: each
    refinement (in ascending factor) serves the entries that the coarser ones left, where its smoothest stencil is
    within the threshold; what refining the whole lattice's rough cells would store. ``lattice``: what
    ``lattice_fit`` returns for the lattice refined; ``jump`` and ``disc``: the scan's distances
    (``length_jump_distance``, ``discontinuity_distance``), for what lies next to the entries it leaves."""
    axes, L, fitted = lattice
    z = np.load(os.path.join(refine_cache, "need.npz"))
    need = unserved_postures(fitted, cls, threshold_m)
    if not np.array_equal(need, z["need"]) or abs(float(z["threshold_mm"]) - threshold_m * 1e3) > 1e-12:
        raise SystemExit("error: %s was refined for another lattice, classes or threshold (rerun refine)" % refine_cache)
    muscles, crossing = lattice_muscles(spans)
    held = muscles + crossing
    idx = np.flatnonzero(need)
    factors = sorted(int(os.path.basename(d)[1:]) for d in glob.glob(os.path.join(refine_cache, "x*")))
    # per muscle and entry: the moment arm served (NaN: the surface's stands) and by which level
    arms = {m: np.where((fitted[m][1] <= threshold_m)[:, None], fitted[m][0], np.nan) for m in held}
    level = {m: np.where(fitted[m][1] <= threshold_m, 1, 0) for m in held}

    def group(tag):
        parts = {}
        for m in held:
            for a, k in enumerate(SHOULDER):
                t = cls[:, k, m] == 0
                e = np.where(np.isnan(arms[m][:, a]), err[:, k, m], arms[m][:, a] - Rh[:, k, m])[t]
                for lv in np.unique(level[m][t]):
                    parts.setdefault(int(lv), []).append(e[level[m][t] == lv])
        parts = {lv: np.concatenate(v) for lv, v in parts.items()}
        total = np.concatenate(list(parts.values()))
        names = {0: "the surface", 1: "the lattice"}
        names.update({i + 2: "refined x%d" % f for i, f in enumerate(factors)})
        print("  %s: the shoulder's joint group (%d trustworthy entries) %.3f mm; " % (tag, total.size, rms_mm(total))
              + ", ".join("%s %.2f %% at %.3f mm" % (names[lv], 100.0 * v.size / total.size, rms_mm(v))
                          for lv, v in sorted(parts.items(), key=lambda kv: -kv[0])), flush=True)

    print("refining the lattice around the %d held-out postures it leaves a trustworthy shoulder entry to the "
          "surface (third difference above %g mm):" % (idx.size, threshold_m * 1e3))
    if jump is not None and disc is not None:
        # what lies next to the entries the lattice leaves: a length jump (along any shoulder axis; the classes
        # exclude one only along the entry's own coordinate) or a kink, nearer than any jump (a jump's own third
        # differences reach half a degree nearer than its second ones: a kink is nearer by a degree or more)
        n = jump.shape[0]
        dj, dd = [], []
        for m in held:
            for k in SHOULDER:
                t = (cls[:n, k, m] == 0) & (fitted[m][1][:n] > threshold_m)
                dj.append(jump[t, m]), dd.append(disc[t, m])
        dj, dd = np.concatenate(dj), np.concatenate(dd)
        print("  of the %d entries it leaves (scanned postures), %d have a length jump within 3 deg and %d within 6 "
              "deg along a shoulder axis, %d a kink nearer than any jump, %d no discontinuity within 15 deg" % (
                  dj.size, int((dj <= 3).sum()), int((dj <= 6).sum()), int((dd <= dj - 1.0).sum()),
                  int(np.isinf(dd).sum())))
    group("the lattice alone")
    for i, factor in enumerate(factors):
        Lr = load_chunks(os.path.join(refine_cache, "x%d" % factor), "lengths", ("L",))["L"]
        B = REFINE_BLOCK
        if Lr.shape[0] != idx.size * B ** 3:
            raise SystemExit("error: %s holds %d of its %d lengths (rerun refine)" % (
                os.path.join(refine_cache, "x%d" % factor), Lr.shape[0], idx.size * B ** 3))
        Lr = Lr.reshape((idx.size, B, B, B, cr.NM))
        Lr = np.where(np.abs(Lr - np.nanmedian(L, axis=(0, 1, 2))) > LATTICE_BAD_M, np.nan, Lr)
        _, t, steps = refined_blocks(axes, qh[idx], factor)
        per_axis = eno_axes(t, (B, B, B), steps)
        rows = np.arange(idx.size)[:, None, None, None]
        for m in held:
            a2, r2 = eno_arms(lambda n0, n1, n2: Lr[rows, n0, n1, n2, m], per_axis)
            take = (level[m][idx] == 0) & (r2 <= threshold_m)
            arms[m][idx[take]] = a2[take]
            level[m][idx[take]] = i + 2
        group("refined x%s (%s deg)" % (factor, "/".join("%.2f" % math.degrees(s) for s in steps)))
    store = refinement_storage(L, held, threshold_m, factors)
    total = [sum(v[3][j] for v in store.values()) for j in range(len(factors))]
    print("  refining the whole lattice's rough cells: %d lattice nodes x %d muscles = %d lengths; per muscle, %% of "
          "the cells rough (with a missing node): %s; refined lengths added, all muscles: %s" % (
              int(np.prod(L.shape[:3])), len(held), int(np.prod(L.shape[:3])) * len(held),
              ", ".join("%s %.2f (%.2f)" % (cr.MUSCLES[m], 100.0 * v[0] / v[2], 100.0 * v[1] / v[2])
                        for m, v in store.items()),
              ", ".join("x%d %d (every rough cell refined that far)" % (f, n) for f, n in zip(factors, total))))


def cmd_analyse(args):
    import fit_moment_arm_surface as fit
    ranges, spans, c = held_out_classes(args)
    cls, err, qh, Rh = c["cls"], c["err"], c["q"], c["R"]
    jump, disc = None, None
    if args.scan_cache:
        scan = load_chunks(args.scan_cache, "heldout", ("lines", "q"))
        jump = jump_distance(scan, spans, cls, err)
        disc = discontinuity_distance(scan)
    if args.samples_cache:
        local_linear(spans, cls, qh, Rh, err, training_samples(args.samples_cache, ranges),
                     [int(v) for v in args.knn_counts.split(",")])
    if args.refine_cache and (not args.lattice_cache or "," in args.lattice_cache):
        raise SystemExit("error: --refine-cache needs the one --lattice-cache it refines")
    lattice = None
    for cache in filter(None, (args.lattice_cache or "").split(",")):
        lattice = lattice_fit(cache, spans, cls, err, qh, Rh, [float(v) for v in args.lattice_thresholds.split(",")],
                              fd=c["fd"], disc=disc)
    if args.refine_cache:
        refine_fit(args.refine_cache, lattice, spans, cls, err, qh, Rh, args.refine_threshold * 1e-3, jump=jump,
                   disc=disc)
    if args.lengths_cache:
        lengths = load_chunks(args.lengths_cache, "lengths", ("L", "q"))
        for name in args.muscles.split(","):
            m = cr.MUSCLES.index(name)
            if not all(k in SHOULDER for k in spans[m]):
                raise SystemExit("error: %s spans more than the shoulder's coordinates" % name)
            for count in (int(v) for v in args.counts.split(",")):
                for grid in (int(v) for v in args.grids.split(",")):
                    out = length_fit(fit, m, spans, ranges, lengths, count, grid, args.degree, cls, qh, Rh)
                    if out is None:
                        print("length-only fit of %s on %d samples, %d^3 cells of degree %d: a cell has fewer than "
                              "3 samples per term" % (name, count, grid, args.degree))
                        continue
                    r, med, p95, n = out
                    print("length-only fit of %s on %d samples, %d^3 cells of degree %d: held-out trustworthy RMS "
                          "%.3f mm, median %.3f, 95th percentile %.3f (%d entries)" % (
                              name, count, grid, args.degree, r, med, p95, n), flush=True)
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("scan", "lengths", "lattice"):
        s = sub.add_parser(name)
        s.add_argument("--osim", required=True)
        s.add_argument("--scale-factors")
        s.add_argument("--cache", required=True)
        s.add_argument("--workers", type=int, default=2)
        if name == "lengths":
            s.add_argument("--count", type=int, default=200000)
            s.add_argument("--seed", type=int, default=20261225)
        if name == "lattice":
            s.add_argument("--step-deg", type=float, default=4.0)
    r = sub.add_parser("refine")
    r.add_argument("--osim", required=True)
    r.add_argument("--scale-factors")
    r.add_argument("--cache", required=True)
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--classes-cache", required=True, help="tools/classify_reference.py sample --cache")
    r.add_argument("--surface", default="data/models/baker2025/moment_arm_surface.csv")
    r.add_argument("--lattice-cache", required=True, help="this tool's lattice --cache")
    r.add_argument("--threshold", type=float, default=1.0, help="mm of third difference")
    r.add_argument("--factors", default="3,6", help="refinement factors (each divides the lattice's steps)")
    a = sub.add_parser("analyse")
    a.add_argument("--classes-cache", required=True, help="tools/classify_reference.py sample --cache")
    a.add_argument("--surface", default="data/models/baker2025/moment_arm_surface.csv")
    a.add_argument("--samples-cache", help="tools/fit_moment_arm_surface.py --samples-cache (local linear reference)")
    a.add_argument("--knn-counts", default="5000,10000,20000")
    a.add_argument("--scan-cache", help="this tool's scan --cache (jump distances)")
    a.add_argument("--lengths-cache", help="this tool's lengths --cache (length-only fits)")
    a.add_argument("--lattice-cache", help="this tool's lattice --cache (one or more, comma-separated)")
    a.add_argument("--lattice-thresholds", default="0.3,1,3,1000", help="mm of third difference")
    a.add_argument("--refine-cache", help="this tool's refine --cache (with the --lattice-cache it refines)")
    a.add_argument("--refine-threshold", type=float, default=1.0, help="mm, as given to refine")
    a.add_argument("--muscles", default="SUPSP")
    a.add_argument("--counts", default="16000,64000,200000")
    a.add_argument("--grids", default="6,10")
    a.add_argument("--degree", type=int, default=4)
    args = ap.parse_args()
    sys.exit({"scan": cmd_scan, "lengths": cmd_lengths, "lattice": cmd_lattice, "refine": cmd_refine,
              "analyse": cmd_analyse}[args.cmd](args))
