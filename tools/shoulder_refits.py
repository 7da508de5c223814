#!/usr/bin/env python3
"""What limits the surface's accuracy at the shoulder: refits of the shoulder-crossing muscles (issue 20).

tremorplan shoulder-refit experiments. On the fitter's OpenSim samples (``tools/fit_moment_arm_surface.py
--samples-cache FILE``) and the reference classes (``data/surface/reference_classes.csv``), each muscle crossing
the shoulder is refitted on the 16000 training postures with one of these variants, the term set chosen among
the fitter's candidates by the validation RMS over trustworthy (continuous) entries, and scored on the held-out
trustworthy entries about the shoulder's coordinates:

- ``huber``: the fitter's own fit (moment-arm rows weight 1, length rows 0.1, Huber weights at 1 mm);
- ``tukey``: five more iterations with Tukey bisquare weights (c = 4 mm on a sample's moment-arm residual norm):
  samples on a path flipped to the other side of a wrap object get no weight at all;
- ``free``: one free polynomial per moment arm on the same terms and boxes (not the gradient of a length);
also the training residual of the chosen ``huber`` fit (bias against variance). ``--grid-sweep`` replaces the
fitter's candidates by finer grids over the shoulder's coordinates (5^3 cells of degree 4, 6^3 of degree 3 and 4,
8^3 of degree 2 and 3, 10^3 of degree 2 and 3; a grid is skipped where a box has fewer samples than its terms need)
and prints every candidate's validation RMS: what finer pieces buy
on the fitter's own samples (tools/README.md, "What more samples buy").

numpy only (OpenSim is needed for the model's structure: spans, conditional path points, ranges). Prints one
line per muscle and the totals; tools/README.md ("Whose error it is") quotes them.

Example (repository root; about 10 minutes per variant on a quiet core)::

    /tmp/osenv/bin/python tools/shoulder_refits.py --osim ../shared/models/MOBL_ARMS_41.osim \\
        --scale-factors ../shared/models/effective_scale_factors.json --samples-cache /tmp/fit/samples.npz \\
        --variant tukey
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np  # noqa: E402
import fit_moment_arm_surface as fit  # noqa: E402
import generate_moment_arms as gen  # noqa: E402

COUNTS = (16000, 4000, 3000)
TUKEY_MM = 4.0
WRAP_FAILURE_MM = 75.0   # the fitter's default --wrap-failure-mm


def read_classes(path, spans):
    """{set: {posture: class letters}} and the entry order (muscle, coordinate)."""
    order = [(m, k) for m in range(len(fit.MUSCLES)) for k in spans[m]]
    out = {"validation": {}, "heldout": {}}
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            if line.startswith("#") or line.startswith("set,"):
                continue
            s, p, c = line.strip().split(",")
            out[s][int(p)] = c
    return out, order


def trustworthy(classes, order, spans, name, n, m):
    """(n x spanned) continuous entries, and which postures were classified."""
    idx = [order.index((m, k)) for k in spans[m]]
    t = np.zeros((n, len(spans[m])), dtype=bool)
    known = np.zeros(n, dtype=bool)
    for p, c in classes[name].items():
        if p < n:
            known[p] = True
            t[p] = [c[i] == "c" for i in idx]
    return t, known


def grid_sweep(spanned):
    """Finer grids over the shoulder's coordinates (``--grid-sweep``), one polynomial of the shoulder's
    coordinates per cell."""
    sh = tuple(c for c in spanned if c in fit.SHOULDER)
    return [([(sh, d)], fit.shoulder_grid(n)) for n, ds in ((5, (4,)), (6, (3, 4)), (8, (2, 3)), (10, (2, 3)))
            for d in ds]


def fit_piece(xl, L, R, exps, dxdq, variant):
    """The fitter's Huber fit, or Tukey after it, or free polynomials per moment arm."""
    if variant == "free":
        V, _ = fit.design(xl, exps)
        return np.linalg.lstsq(V, R, rcond=None)[0]
    return fit.fit_piece(xl, L, R, exps, dxdq, 0.1, 1e-3, 5, tukey=TUKEY_MM * 1e-3 if variant == "tukey" else None)


def predict(xl, exps, c, dxdq, variant):
    if variant == "free":
        V, _ = fit.design(xl, exps)
        return V @ c
    return fit.predict_local(xl, exps, c, dxdq)[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--osim", required=True)
    ap.add_argument("--scale-factors")
    ap.add_argument("--samples-cache", required=True, help="the fitter's --samples-cache file")
    ap.add_argument("--classes", default="data/surface/reference_classes.csv")
    ap.add_argument("--variant", choices=("huber", "tukey", "free"), default="huber")
    ap.add_argument("--muscles", help="comma-separated subset (default: every muscle crossing the shoulder)")
    ap.add_argument("--grid-sweep", action="store_true", help="finer grids instead of the fitter's candidates")
    a = ap.parse_args()
    osim = gen.import_opensim()
    osim.Logger.setLevelString("error")
    scales = gen.read_scale_factors(a.scale_factors)[0] if a.scale_factors else {}
    model = gen.OsimModel(osim, a.osim, scales, 1.0)
    ranges = [model.coordinate_range(c) for c in fit.COORDS]
    spans = fit.muscle_spans(osim, model)
    active = fit.conditional_splits(osim, model, ranges)
    lo, hi = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    inv_half = 1.0 / half
    rng = np.random.default_rng(20250615)
    sets = [lo + rng.random((n, fit.NC)) * (hi - lo) for n in COUNTS]
    xs = [(s - centre) / half for s in sets]
    z = np.load(a.samples_cache)
    data = [(z["L%d" % i], z["N%d" % i], z["R%d" % i]) for i in range(3)]
    classes, order = read_classes(a.classes, spans)
    only = a.muscles.split(",") if a.muscles else None

    def valid(d, m):
        return fit.valid_samples(d, m, spans[m], WRAP_FAILURE_MM * 1e-3)

    total = np.zeros(4)
    for m, name in enumerate(fit.MUSCLES):
        sp = spans[m]
        if not any(k in fit.SHOULDER for k in sp) or (only and name not in only):
            continue
        n = len(sp)
        shoulder = [j for j, k in enumerate(sp) if k in fit.SHOULDER]
        tv, kv = trustworthy(classes, order, spans, "validation", COUNTS[1], m)
        th, kh = trustworthy(classes, order, spans, "heldout", COUNTS[2], m)
        best = None
        for cand, grid in (grid_sweep(sp) if a.grid_sweep else fit.candidates(sp)):
            exps = fit.term_set(sp, cand)
            pieces = fit.pieces_of(active[m], ranges, grid)
            err = {s: np.full((COUNTS[s], n), np.nan) for s in (0, 1, 2)}
            ok = True
            for blo, bhi in pieces:
                glo, ghi, sa, sb = fit.piece_frame(blo, bhi, centre, half, sp)
                tr = valid(data[0], m) & fit.in_box(xs[0], glo, ghi)
                if tr.sum() * (n + 1) < 3 * len(exps):
                    ok = False
                    break
                c = fit_piece((xs[0][tr][:, sp] - sb) / sa, data[0][0][tr, m], data[0][2][tr][:, sp, m], exps,
                              inv_half[sp] / sa, a.variant)
                for s in (0, 1, 2):
                    sel = valid(data[s], m) & fit.in_box(xs[s], glo, ghi) & np.isnan(err[s][:, 0])
                    err[s][sel] = predict((xs[s][sel][:, sp] - sb) / sa, exps, c, inv_half[sp] / sa,
                                          a.variant) - data[s][2][sel][:, sp, m]
            if not ok:
                continue
            v = err[1][kv][tv[kv]]
            score = float(np.mean(v[np.isfinite(v)] ** 2))
            if a.grid_sweep:
                print("  %-8s %-62s validation trustworthy %.3f mm" % (name, fit.describe(cand, grid),
                                                                        1e3 * math.sqrt(score)), flush=True)
            if best is None or score < best[0]:
                best = (score, fit.describe(cand, grid), err)
        _, desc, err = best

        def sums(e, t=None, k=None):
            e = e[:, shoulder]
            if t is not None:
                e = e[k][t[k][:, shoulder]]
            e = e[np.isfinite(e)]
            return float(np.sum(e ** 2)), e.size

        ht, nht = sums(err[2], th, kh)
        ha, nha = sums(err[2])
        tra, ntra = sums(err[0])
        total += (ht, nht, ha, nha)
        print("%-8s %-62s held-out trustworthy %.3f mm (%d), all %.3f mm; training all %.3f mm" % (
            name, desc, 1e3 * math.sqrt(ht / max(nht, 1)), nht, 1e3 * math.sqrt(ha / max(nha, 1)),
            1e3 * math.sqrt(tra / max(ntra, 1))), flush=True)
    print("total (%s): held-out RMS about the shoulder's coordinates, trustworthy %.3f mm (%d entries), all %.3f mm"
          % (a.variant, 1e3 * math.sqrt(total[0] / total[1]), total[1], 1e3 * math.sqrt(total[2] / total[3])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
