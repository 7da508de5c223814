#!/usr/bin/env python3
"""Characterize the wrap switches behind the moment-arm surface's shoulder errors (issue 9).

tremorplan wrap-jump characterization. Two measurements on the (scaled) MoBL-ARMS model, with the held-out
postures of ``tools/fit_moment_arm_surface.py`` (same seed, same draws):

1. ``lines``: 1-D scans of one coordinate over its whole range (step ``--step-deg``, default 0.5 deg) through
   given held-out postures, for one muscle: per step OpenSim's musculotendon length L, ``computeMomentArm``
   about the scanned coordinate, and the names of the points of the current path (wrap points included).
   Each step where the moment arm changes by more than 3 mm or the path's points change is printed with the
   change of L and the change -r dq that a continuous L would have: an L that jumps (|dL| >> |r dq|), a kink
   (r jumps, dL = -r dq), or a wrap that switches on or off smoothly (the path's points change, r does not).
2. ``probe``: for the first ``--count`` held-out postures, L of the muscles crossing the shoulder at offsets
   -3..3 deg (1 deg apart) along each shoulder coordinate. A jump of L lies within 3 deg of the posture along
   that coordinate (``--radius-deg``, default 3) when a second difference of L exceeds ``--jump-mm`` (1 mm; a
   smooth L's second difference
   at 1 deg is below 0.4 mm even where the moment arm changes by 20 mm per degree, DELT3 about
   shoulder_elv). Written to ``--out`` (npy, metres, postures x 3 x 7 x 22 muscles).
3. ``share``: with ``--probe`` (step 2's file), ``--surface`` and ``--samples-cache`` (the fitter's; or
   ``--heldout-csv``, its first 300 held-out postures), the share
   of the surface's squared held-out error about the shoulder's coordinates that comes from entries within
   3 deg of a jump, and the RMS of the entries near and away from jumps, overall and per muscle.

4. ``branches``: with ``--samples-cache``, for the given shoulder muscles, on the fitter's grid of boxes (``--grid``
   intervals per shoulder coordinate, total degree ``--degree``, the fitter's Huber settings): per box one
   polynomial (as the fitter), and two branches by k-branch regression (samples whose moment-arm and length
   residual, ``|dr|^2 + (--assign-length-weight * dL)^2``, exceeds ``--assign-mm`` start the second branch;
   then alternately each sample to the branch that fits it better and both refitted, 6 times) with a
   polynomial selector of total degree ``--selector-degree`` (logistic regression on the branch labels).
   Fitted on training, the two-branch box kept where it lowers the validation error; prints the held-out RMS of
   both, and of the two-branch fit kept everywhere.

Requires OpenSim's Python bindings and numpy (``share`` and ``branches`` need numpy only; ``branches`` imports
the fitter). Results: tools/README.md.

Example (from the repository root)::

    python3 tools/characterize_wrap_jumps.py lines --osim ../shared/models/MOBL_ARMS_41.osim \\
        --scale-factors ../shared/models/effective_scale_factors.json --muscle PECM1 --coordinate elv_angle \\
        --postures 232,79
"""

import argparse
import itertools
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import generate_moment_arms as gen  # noqa: E402

import numpy as np  # noqa: E402

COORDS = gen.COORDS
SHOULDER_MUSCLES = 22   # DELT1 .. BICshort in gen.MUSCLES: every muscle crossing the shoulder is among them
SEED = 20250615
COUNTS = (16000, 4000, 3000)


def load(args):
    osim = gen.import_opensim()
    osim.Logger.setLevelString("error")
    scales = gen.read_scale_factors(args.scale_factors)[0] if args.scale_factors else {}
    model = gen.OsimModel(osim, args.osim, scales, 1.0)
    return model


def heldout(ranges):
    lo = np.array([r[0] for r in ranges])
    hi = np.array([r[1] for r in ranges])
    rng = np.random.default_rng(SEED)
    sets = [lo + rng.random((n, len(COORDS))) * (hi - lo) for n in COUNTS]
    return sets[2], lo, hi


def cmd_lines(args):
    model = load(args)
    ranges = [model.coordinate_range(c) for c in COORDS]
    postures, lo, hi = heldout(ranges)
    m = gen.MUSCLES.index(args.muscle)
    k = COORDS.index(args.coordinate)
    mus = model.muscles[m]
    for i in (int(v) for v in args.postures.split(",")):
        values = np.arange(lo[k], hi[k] + 1e-9, math.radians(args.step_deg))
        rows = []
        for v in values:
            q = postures[i].copy()
            q[k] = v
            model.set_pose(dict(zip(COORDS, q)))
            path = mus.getGeometryPath().getCurrentPath(model.state)
            rows.append((v, mus.getLength(model.state), mus.computeMomentArm(model.state, model.coords[COORDS[k]]),
                         tuple(path.get(j).getName() for j in range(path.getSize()))))
        print("%s about %s through held-out posture %d:" % (args.muscle, args.coordinate, i))
        for (v0, l0, r0, s0), (v1, l1, r1, s1) in zip(rows, rows[1:]):
            if abs(r1 - r0) > 3e-3 or s0 != s1:
                dl, pred = 1e3 * (l1 - l0), -1e3 * 0.5 * (r0 + r1) * (v1 - v0)
                kind = ("L jumps" if abs(dl - pred) > 0.5 else
                        "kink" if abs(r1 - r0) > 3e-3 else "wrap on/off, smooth")
                print("  %8.2f -> %8.2f deg: r %7.1f -> %7.1f mm, dL %+9.2f mm (continuous: %+6.2f), %d -> %d path "
                      "points: %s" % (math.degrees(v0), math.degrees(v1), 1e3 * r0, 1e3 * r1, dl, pred, len(s0),
                                      len(s1), kind))
    return 0


def cmd_probe(args):
    model = load(args)
    ranges = [model.coordinate_range(c) for c in COORDS]
    postures, lo, hi = heldout(ranges)
    offsets = np.radians(np.arange(-args.radius_deg, args.radius_deg + 0.01, 1.0))
    out = np.full((args.count, 3, len(offsets), SHOULDER_MUSCLES), np.nan)
    for i in range(args.count):
        for k in range(3):
            for j, o in enumerate(offsets):
                q = postures[i].copy()
                q[k] += o
                if lo[k] <= q[k] <= hi[k]:
                    model.set_pose(dict(zip(COORDS, q)))
                    for m, mus in enumerate(model.muscles[:SHOULDER_MUSCLES]):
                        out[i, k, j, m] = mus.getLength(model.state)
    np.save(args.out, out)
    return 0


def surface_moment_arms(path, name, q):
    """Moment arms (N x 7, m) of muscle ``name`` of a surface file (format 1) at postures q (N x 7, rad)."""
    ranges, pieces, spanned = [], [], None
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            f = line.strip().split(",")
            if f[0] == "coordinate":
                ranges.append((float(f[2]), float(f[3])))
            elif f[0] == "muscle" and f[1] == name:
                spanned = [COORDS.index(c) for c in f[2].split()]
            elif f[0] == "piece" and f[1] == name:
                pieces.append((np.array([float(v) for v in f[3::2]]), np.array([float(v) for v in f[4::2]]), [], []))
            elif f[0] == "term" and f[1] == name:
                pieces[int(f[2]) - 1][2].append([int(v) for v in f[3:10]])
                pieces[int(f[2]) - 1][3].append(float(f[10]))
    r = np.array(ranges)
    centre, half = r.mean(1), 0.5 * (r[:, 1] - r[:, 0])
    x = (q - centre) / half
    out = np.zeros((len(q), len(COORDS)))
    done = np.zeros(len(q), bool)
    for lo, hi, exps, coef in pieces:
        inside = np.all((q >= lo) & (q <= hi), 1) & ~done
        done |= inside
        e, c, xi = np.array(exps), np.array(coef), x[inside]
        for k in spanned:
            sel = e[:, k] > 0
            if sel.any():
                lower = e[sel].copy()
                lower[:, k] -= 1
                out[inside, k] = -(np.prod(xi[:, None, :] ** lower[None], axis=2) @ (c[sel] * e[sel, k])) / half[k]
    return out, spanned


def cmd_share(args):
    probe = np.load(args.probe)
    n = probe.shape[0]
    radius = (probe.shape[2] - 1) // 2
    second = np.abs(np.diff(probe, 2, axis=2)) * 1e3             # centred at offsets -(R-1)..(R-1) deg
    flagged = np.where(np.isnan(second), 0.0, second) > args.jump_mm
    centres = np.abs(np.arange(-(radius - 1), radius))
    # distance (deg) to the nearest jump along each shoulder coordinate (a second difference centred on the
    # step's ends flags it); radius + 1 where none is found within the probe
    dist = np.where(flagged, centres[None, None, :, None], radius + 1).min(axis=2)            # (n, 3, 22)
    jump = dist <= args.near_deg
    if args.samples_cache:
        z = np.load(args.samples_cache)
        L, N, R = z["L2"][:n], z["N2"][:n], z["R2"][:n]
    else:
        # the fitter's --out-heldout file: its first postures, empty cells where a sample is excluded
        with open(args.heldout_csv, encoding="utf-8") as fh:
            rows = [line.rstrip("\n").split(",") for line in fh if not line.startswith("#")]
        header, rows = rows[0], rows[1:]
        n = min(n, len(rows))
        second, jump, dist = second[:n], jump[:n], dist[:n]
        L = np.full((n, len(gen.MUSCLES)), np.nan)
        R = np.full((n, len(COORDS), len(gen.MUSCLES)), np.nan)
        for i, row in enumerate(rows[:n]):
            for col, cell in zip(header, row):
                if "/" in col and cell:
                    a, b = col.split("/")
                    if a == "L":
                        L[i, gen.MUSCLES.index(b)] = float(cell)
                    else:
                        R[i, COORDS.index(b), gen.MUSCLES.index(a)] = float(cell)
        # excluded samples have empty cells: valid wherever a moment arm is given
        L = np.where(np.isfinite(R[:, :3, :]).any(1), 0.0, np.nan)
        N = np.zeros_like(L)
    r = np.array([(-1.65806279, 2.26892803), (0.0, 3.14159265), (-1.57079633, 2.0943951), (0.0, 2.26892803),
                  (-1.57079633, 1.57079633), (-1.22173048, 1.22173048), (-0.17453293, 0.43633231)])
    rng = np.random.default_rng(SEED)
    q = [r[:, 0] + rng.random((c, 7)) * (r[:, 1] - r[:, 0]) for c in COUNTS][2][:n]
    all_e, near_e, all_d = [], [], []
    print("muscle    entries near a jump   share of squared error   RMS near / away (mm)")
    for m, name in enumerate(gen.MUSCLES[:SHOULDER_MUSCLES]):
        arms, spanned = surface_moment_arms(args.surface, name, q)
        ok = np.isfinite(L[:, m]) & (L[:, m] - N[:, m] <= 0.075)
        es, fs = [], []
        for k in (0, 1, 2):
            if k in spanned:
                es.append(1e3 * (arms[ok, k] - R[ok, k, m]))
                fs.append(jump[ok, :, m].any(1))
                all_d.append(dist[ok, :, m].min(1))
        if not es:
            continue
        e, f = np.concatenate(es), np.concatenate(fs)
        all_e.append(e)
        near_e.append(e[f])
        print("%-9s %6.1f %%              %6.1f %%                 %6.2f / %5.2f"
              % (name, 100 * f.mean(), 100 * np.sum(e[f] ** 2) / np.sum(e ** 2),
                 np.sqrt(np.mean(e[f] ** 2)) if f.any() else 0.0, np.sqrt(np.mean(e[~f] ** 2))))
    a, b = np.concatenate(all_e), np.concatenate(near_e)
    # every entry (all 50 muscles, all spanned coordinates), for the overall RMS
    total_sq, total_n = 0.0, 0
    for m, name in enumerate(gen.MUSCLES):
        arms, spanned = surface_moment_arms(args.surface, name, q)
        for k in spanned:
            e = 1e3 * (arms[:, k] - R[:, k, m])
            e = e[np.isfinite(e) & (np.isfinite(L[:, m]) & (L[:, m] - N[:, m] <= 0.075) if args.samples_cache
                                   else np.isfinite(e))]
            total_sq += float(np.sum(e ** 2))
            total_n += e.size
    print("all: %d of %d entries (%.1f %%) within %g deg of a jump carry %.1f %% of the squared error; RMS %.3f mm "
          "(near %.2f mm, away %.3f mm)"
          % (b.size, a.size, 100 * b.size / a.size, args.near_deg, 100 * np.sum(b ** 2) / np.sum(a ** 2),
             np.sqrt(np.mean(a ** 2)), np.sqrt(np.mean(b ** 2)),
             np.sqrt((np.sum(a ** 2) - np.sum(b ** 2)) / (a.size - b.size))))
    d = np.concatenate(all_d)
    edges = [e for e in (0, 1, 2, 4, 7) if e < radius] + [radius]
    parts = []
    for lo_, hi_ in list(zip(edges[:-1], edges[1:])) + [(radius + 1, None)]:
        s = (d >= lo_) & (d < hi_) if hi_ is not None else d > radius
        if s.any():
            label = ("none within %d deg" % radius) if hi_ is None else "%d-%d deg" % (lo_, hi_)
            parts.append("%s: %.1f %% of entries, RMS %.2f mm, %.1f %% of the squared error"
                         % (label, 100 * s.mean(), np.sqrt(np.mean(a[s] ** 2)), 100 * np.sum(a[s] ** 2) / np.sum(a ** 2)))
    print("by distance to the nearest jump along a shoulder coordinate: " + "; ".join(parts))
    print("every muscle-coordinate entry: RMS %.3f mm over %d; with the errors within %g deg of a jump set to 0: "
          "%.3f mm" % (math.sqrt(total_sq / total_n), total_n, args.near_deg, math.sqrt((total_sq - np.sum(b ** 2)) / total_n)))
    return 0


def fit_selector(design, xl, labels, exps, ridge=1e-6, iterations=15):
    """Logistic regression of the branch labels (0/1) on a Legendre basis: coefficients (positive: branch 1)."""
    v, _ = design(xl, exps)
    w = np.zeros(v.shape[1])
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-np.clip(v @ w, -30, 30)))
        g = v.T @ (v * (p * (1 - p) + 1e-6)[:, None]) + ridge * len(labels) * np.eye(v.shape[1])
        w = w + np.linalg.solve(g, v.T @ (labels - p) - ridge * len(labels) * w)
    return w


def two_branches(fit, predict, xl, L, R, exps, dxdq, threshold, length_weight):
    """k-branch regression with 2 branches: (coefficients per branch, labels), or one branch when too few
    samples leave the first."""
    one = fit(xl, L, R, exps, dxdq)
    coefs, labels = [one], np.zeros(len(L), int)
    for it in range(6):
        cost = []
        for c in coefs:
            lp, rp = predict(xl, exps, c, dxdq)
            cost.append(((rp - R) ** 2).sum(1) + (length_weight * (lp - L)) ** 2)
        cost = np.array(cost)
        labels = (cost[0] > threshold ** 2).astype(int) if it == 0 else cost.argmin(0)
        fitted = []
        for k in range(2):
            s = labels == k
            if s.sum() * (xl.shape[1] + 1) < 2 * len(exps):
                return [one], np.zeros(len(L), int)
            fitted.append(fit(xl[s], L[s], R[s], exps, dxdq))
        coefs = fitted
    return coefs, labels


def cmd_branches(args):
    import fit_moment_arm_surface as fitter
    z = np.load(args.samples_cache)
    r = np.array([(-1.65806279, 2.26892803), (0.0, 3.14159265), (-1.57079633, 2.0943951)])
    rng = np.random.default_rng(SEED)
    full = np.array([(-1.65806279, 2.26892803), (0.0, 3.14159265), (-1.57079633, 2.0943951), (0.0, 2.26892803),
                     (-1.57079633, 1.57079633), (-1.22173048, 1.22173048), (-0.17453293, 0.43633231)])
    sets = [full[:, 0] + rng.random((c, 7)) * (full[:, 1] - full[:, 0]) for c in COUNTS]
    centre, half = r.mean(1), 0.5 * (r[:, 1] - r[:, 0])
    xs = [(s[:, :3] - centre) / half for s in sets]
    sp = [0, 1, 2]
    exps = fitter.term_set(sp, [(tuple(sp), args.degree)])
    sel = fitter.term_set(sp, [(tuple(sp), args.selector_degree)])
    edges = np.linspace(-1, 1, args.grid + 1)

    def fit(xl, L, R, e, d):
        return fitter.fit_piece(xl, L, R, e, d, 0.1, 1e-3, 5)

    def arms(coefs, w, xl, d):
        if len(coefs) == 1:
            return fitter.predict_local(xl, exps, coefs[0], d)[1]
        v, _ = fitter.design(xl, sel)
        pick = v @ w > 0
        out = fitter.predict_local(xl, exps, coefs[0], d)[1]
        out[pick] = fitter.predict_local(xl[pick], exps, coefs[1], d)[1]
        return out

    for name in args.muscles.split(","):
        m = gen.MUSCLES.index(name)
        data = []
        for i in range(3):
            L, N, R = z["L%d" % i][:, m], z["N%d" % i][:, m], z["R%d" % i][:, :3, m]
            ok = np.isfinite(L) & np.isfinite(N) & np.isfinite(R).all(1) & (np.nan_to_num(L - N, nan=np.inf) <= 0.075)
            data.append((xs[i][ok], L[ok], R[ok]))
        err = {"one": [], "kept": [], "everywhere": []}
        kept = 0
        taken = [np.zeros(len(d[0]), bool) for d in data]
        for i, j, k in itertools.product(range(args.grid), repeat=3):
            lo, hi = edges[[i, j, k]], edges[[i + 1, j + 1, k + 1]]
            a, b = 0.5 * (hi - lo), 0.5 * (hi + lo)
            d = (1.0 / half) / a
            inside = []
            for s, (x, _, _) in enumerate(data):
                t = np.all((x >= lo - 1e-12) & (x <= hi + 1e-12), 1) & ~taken[s]
                taken[s] |= t
                inside.append(t)
            (xt, lt, rt), (xv, _, rv), (xh, _, rh) = [(x[t], L[t], R[t]) for (x, L, R), t in zip(data, inside)]
            xt, xv, xh = (xt - b) / a, (xv - b) / a, (xh - b) / a
            one = [fit(xt, lt, rt, exps, d)]
            two, labels = two_branches(fit, fitter.predict_local, xt, lt, rt, exps, d, args.assign_mm * 1e-3,
                                       args.assign_length_weight)
            w = fit_selector(fitter.design, xt, labels, sel) if len(two) == 2 else None
            e1 = arms(one, None, xh, d) - rh
            e2 = arms(two, w, xh, d) - rh
            better = len(two) == 2 and ((arms(two, w, xv, d) - rv) ** 2).sum() < ((arms(one, None, xv, d) - rv) ** 2).sum()
            kept += better
            err["one"].append(e1)
            err["everywhere"].append(e2)
            err["kept"].append(e2 if better else e1)
        rms = {key: 1e3 * np.sqrt(np.mean(np.concatenate(v) ** 2, axis=0)) for key, v in err.items()}
        print("%s, %d^3 boxes of degree %d, selector degree %d: held-out RMS (elv_angle, shoulder_elv, shoulder_rot; "
              "all) one polynomial %s %.3f mm; two branches where validation prefers them (%d of %d boxes) %s %.3f "
              "mm; two branches everywhere %s %.3f mm"
              % (name, args.grid, args.degree, args.selector_degree,
                 np.round(rms["one"], 2), np.sqrt(np.mean(rms["one"] ** 2)), kept, args.grid ** 3,
                 np.round(rms["kept"], 2), np.sqrt(np.mean(rms["kept"] ** 2)),
                 np.round(rms["everywhere"], 2), np.sqrt(np.mean(rms["everywhere"] ** 2))), flush=True)
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("lines", "probe"):
        p = sub.add_parser(name)
        p.add_argument("--osim", required=True)
        p.add_argument("--scale-factors")
        if name == "lines":
            p.add_argument("--muscle", required=True)
            p.add_argument("--coordinate", required=True, choices=COORDS)
            p.add_argument("--postures", required=True, help="held-out posture indices, comma-separated")
            p.add_argument("--step-deg", type=float, default=0.5)
        else:
            p.add_argument("--count", type=int, default=1500)
            p.add_argument("--radius-deg", type=int, default=3, help="offsets -R..R deg, 1 deg apart (default 3)")
            p.add_argument("--out", required=True)
    p = sub.add_parser("share")
    p.add_argument("--probe", required=True)
    p.add_argument("--surface", default="data/models/baker2025/moment_arm_surface.csv")
    ref = p.add_mutually_exclusive_group(required=True)
    ref.add_argument("--samples-cache", help="the fitter's samples cache (npz): held-out reference values")
    ref.add_argument("--heldout-csv", help="or the fitter's held-out sample (tests/data/moment_arm_surface_heldout.csv)")
    p.add_argument("--jump-mm", type=float, default=1.0)
    p.add_argument("--near-deg", type=float, default=3.0, help="near a jump: within this many deg (default 3)")
    p = sub.add_parser("branches")
    p.add_argument("--samples-cache", required=True)
    p.add_argument("--muscles", default="DELT1,PECM1")
    p.add_argument("--grid", type=int, default=3)
    p.add_argument("--degree", type=int, default=6)
    p.add_argument("--selector-degree", type=int, default=2)
    p.add_argument("--assign-mm", type=float, default=3.0)
    p.add_argument("--assign-length-weight", type=float, default=3.0)
    args = ap.parse_args(argv)
    return {"lines": cmd_lines, "probe": cmd_probe, "share": cmd_share, "branches": cmd_branches}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())
