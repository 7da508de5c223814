"""The ``classify`` step of tools/classify_reference.py (numpy only; see that script's docstring)."""

import glob
import warnings
import hashlib
import math
import os
import sys

import numpy as np

import fit_moment_arm_surface as fit
import generate_moment_arms as gen

COORDS = gen.COORDS
MUSCLES = gen.MUSCLES
NC = len(COORDS)
NM = len(MUSCLES)
GROUPS = (("shoulder", (0, 1, 2)), ("elbow and forearm", (3, 4)), ("wrist", (5, 6)))
JUMP_MM = 1.0            # second difference of L at 1 deg above which L jumps (the characterization's rule)
KINK_MM = 1.0            # third difference of L at 1 deg over the step above which the moment arm jumps
MISMATCH_MM = 1.0        # computeMomentArm against -dL/dq
FAILURE_MM = 75.0        # the fitter's wrap-failure rule
ALONG_DEG = 2.0          # a posture is near a recorded jump within this distance along its coordinate
COVERAGE = 0.95          # share of validation entries within 2 sigma the calibration aims at
MIN_PIECE_ENTRIES = 20   # fewer validation entries in a piece: the muscle x coordinate's pooled sigma
SIGMA_FLOOR_MM = 0.005
UNRELIABLE_SIGMA_MM = 1.0  # the reliability flag: near a recorded discontinuity, or sigma above this
STEP = math.radians(1.0)
CLASSES = ("continuous", "cut", "mismatch", "jump", "failure")


def read_surface(path):
    ranges, spans, pieces = [], {}, {}
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    for line in text.splitlines():
        if not line or line.startswith("#"):
            continue
        c = line.split(",")
        if c[0] == "coordinate":
            ranges.append((float(c[2]), float(c[3])))
        elif c[0] == "muscle":
            spans[c[1]] = [COORDS.index(n) for n in c[2].split()]
            pieces[c[1]] = []
        elif c[0] == "piece":
            v = [float(x) for x in c[3:]]
            pieces[c[1]].append((np.array(v[0::2]), np.array(v[1::2]), {}))
        elif c[0] == "term":
            pieces[c[1]][int(c[2]) - 1][2][tuple(int(p) for p in c[3:3 + NC])] = float(c[3 + NC])
    return ranges, [spans[m] for m in MUSCLES], [pieces[m] for m in MUSCLES], hashlib.sha256(
        text.encode()).hexdigest()


def piece_index(pieces, q):
    """Per posture, the first listed piece containing it (closed boxes)."""
    out = np.full(q.shape[0], -1)
    for p, (lo, hi, _) in enumerate(pieces):
        inb = np.all((q >= lo) & (q <= hi), axis=1) & (out < 0)
        out[inb] = p
    out[out < 0] = len(pieces) - 1
    return out


def load_set(cache, name):
    files = sorted(f for f in glob.glob(os.path.join(cache, "%s_*.npz" % name)) if not f.endswith(".tmp.npz"))
    idx = [int(os.path.basename(f)[len(name) + 1:-4]) for f in files]
    # only the leading run of complete chunks (posture indices stay the fitter's)
    n = 0
    while n in idx:
        n += 1
    parts = [np.load(os.path.join(cache, "%s_%04d.npz" % (name, i))) for i in range(n)]
    if not parts:
        return None
    return {k: np.concatenate([p[k] for p in parts]) for k in ("q", "L", "N", "R", "lines")}


def classify(d, ranges, spans, pieces, centre, inv_half):
    n = d["q"].shape[0]
    q, L, N, R, lines = d["q"], d["L"], d["N"], d["R"], d["lines"]
    cls = np.full((n, NC, NM), -1, dtype=int)       # -1: not spanned
    err = np.full((n, NC, NM), np.nan)              # surface - computeMomentArm (m)
    fd = np.full((n, NC, NM), np.nan)               # -dL/dq by central differences (m)
    jloc = np.full((n, NC, NM), np.nan)             # jump location (offset from q_k, deg)
    jsize = np.full((n, NC, NM), np.nan)            # jump size (mm)
    kloc = np.full((n, NC, NM), np.nan)             # moment-arm kink location (offset from q_k, deg)
    ksize = np.full((n, NC, NM), np.nan)            # kink size: the moment arm's jump (mm)
    piece = np.zeros((n, NM), dtype=int)
    x = (q - centre) * inv_half
    for m in range(NM):
        sp = spans[m]
        piece[:, m] = piece_index(pieces[m], q)
        rs = np.zeros((n, len(sp)))
        for p, (lo, hi, terms) in enumerate(pieces[m]):
            sel = piece[:, m] == p
            if sel.any():
                _, rs[sel] = fit.eval_global(terms, x[sel], sp, inv_half)
        fail = ~(np.isfinite(L[:, m]) & np.isfinite(N[:, m]) & np.isfinite(R[:, sp, m]).all(1))
        fail |= np.nan_to_num(L[:, m] - N[:, m], nan=np.inf) > FAILURE_MM * 1e-3
        cuts = {k: sorted({v for lo, hi, _ in pieces[m] for v in (lo[k], hi[k])
                           if ranges[k][0] + 1e-4 < v < ranges[k][1] - 1e-4}) for k in sp}
        for j, k in enumerate(sp):
            ln = lines[:, k, :, m]                       # n x 7 (offsets -3..3 deg)
            d1 = np.diff(ln, axis=1)                     # n x 6
            d2 = ln[:, :-2] - 2 * ln[:, 1:-1] + ln[:, 2:]
            jump = np.nanmax(np.where(np.isnan(d2), 0.0, np.abs(d2)), axis=1) > JUMP_MM * 1e-3
            # the jump's interval: the first difference standing out most from its neighbours'
            nb = np.full_like(d1, np.nan)
            for t in range(6):
                nbrs = [d1[:, u] for u in (t - 1, t + 1) if 0 <= u < 6]
                with np.errstate(all="ignore"), warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    nb[:, t] = np.nanmean(np.stack(nbrs, 1), axis=1) if len(nbrs) > 1 else nbrs[0]
            excess = d1 - nb
            ex = np.where(np.isnan(excess), 0.0, np.abs(excess))
            t = ex.argmax(1)
            loc = t - 2.5
            size = excess[np.arange(n), t] * 1e3
            # 5-point central difference of L, else 3-point, else none
            f5 = -(ln[:, 1] - 8 * ln[:, 2] + 8 * ln[:, 4] - ln[:, 5]) / (12 * STEP)
            f3 = -(ln[:, 4] - ln[:, 2]) / (2 * STEP)
            # within 1 deg of a range limit: one-sided second-order differences, so that the mismatch rule
            # applies there too (the classifier's former blind spot)
            fl = -(-3 * ln[:, 3] + 4 * ln[:, 4] - ln[:, 5]) / (2 * STEP)
            fu = -(3 * ln[:, 3] - 4 * ln[:, 2] + ln[:, 1]) / (2 * STEP)
            f = np.where(np.isfinite(f5), f5, np.where(np.isfinite(f3), f3, np.where(np.isfinite(fl), fl, fu)))
            # a kink: L continuous but its slope jumps (a path switching sides of a wrap object where both
            # sides are equally long); the third difference over the step estimates the moment arm's jump
            d3 = (ln[:, 3:] - 3 * ln[:, 2:-1] + 3 * ln[:, 1:-2] - ln[:, :-3]) / STEP   # n x 4, centres -1.5..1.5
            a3 = np.where(np.isnan(d3), 0.0, np.abs(d3))
            t3 = a3.argmax(1)
            kink = (a3.max(1) > KINK_MM * 1e-3) & ~jump
            cut = np.zeros(n, dtype=bool)
            for v in cuts[k]:
                a = q[:, k] + np.radians(loc - 0.5)
                cut |= (a <= v) & (v <= a + STEP)
            mism = np.abs(R[:, k, m] - f) > MISMATCH_MM * 1e-3
            c = np.zeros(n, dtype=int)
            c[mism] = 2
            c[jump & cut] = 1
            c[jump & ~cut] = 3
            c[fail] = 4
            cls[:, k, m] = c
            e = rs[:, j] - R[:, k, m]
            e[fail] = np.nan
            err[:, k, m] = e
            fd[:, k, m] = f
            jloc[:, k, m] = np.where(jump & ~cut & ~fail, loc, np.nan)
            jsize[:, k, m] = np.where(jump & ~cut & ~fail, size, np.nan)
            kloc[:, k, m] = np.where(kink & ~fail, t3 - 1.5, np.nan)
            ksize[:, k, m] = np.where(kink & ~fail, d3[np.arange(n), t3] * 1e3, np.nan)
    return dict(cls=cls, err=err, fd=fd, jloc=jloc, jsize=jsize, kloc=kloc, ksize=ksize, piece=piece, q=q, R=R)


def reference_error(c):
    """Surface error against computeMomentArm (m): the fit's own reference (where computeMomentArm and -dL/dq
    differ the surface follows computeMomentArm, measured below), so its residual statistics are against it."""
    return c["err"]


def records(c, spans, kinks=False):
    """Recorded discontinuities: (kind, muscle, coordinate along, q with q_k at the jump (rad), size mm); the
    kinks only if asked (the error bars do not use them: measured in ``run``)."""
    out = []
    n = c["q"].shape[0]
    for i in range(n):
        for m in range(NM):
            if (c["cls"][i, spans[m], m] == 4).any():
                out.append(("failure", m, -1, c["q"][i].copy(), float("nan"), i))
                continue
            for k in spans[m]:
                if c["cls"][i, k, m] == 3:
                    q = c["q"][i].copy()
                    q[k] += math.radians(c["jloc"][i, k, m])
                    out.append(("jump", m, k, q, float(c["jsize"][i, k, m]), i))
                elif kinks and np.isfinite(c["kloc"][i, k, m]):
                    q = c["q"][i].copy()
                    q[k] += math.radians(c["kloc"][i, k, m])
                    out.append(("kink", m, k, q, float(c["ksize"][i, k, m]), i))
    return out


def near_flags(c, recs, spans, radius_deg, exclude_self):
    """flag[i, m]: a recorded discontinuity of muscle m near posture i: a jump of m along k within ALONG_DEG of
    q_k and within radius_deg in its other spanned coordinates; a failure within radius_deg in all of them.
    ``exclude_self``: records of posture i itself are ignored (leave-one-out on the set the records came
    from). Returns (flag, kind/coordinate of the nearest)."""
    q = c["q"]
    n = q.shape[0]
    flag = np.zeros((n, NM), dtype=bool)
    by_m = {}
    for r in recs:
        by_m.setdefault(r[1], []).append(r)
    rad = math.radians(radius_deg)
    along = math.radians(ALONG_DEG)
    for m, rs in by_m.items():
        sp = spans[m]
        P = np.array([r[3] for r in rs])          # R x 7
        K = np.array([r[2] for r in rs])
        src = np.array([r[5] for r in rs])
        for i in range(n):
            dq = np.abs(P[:, sp] - q[i, sp])      # R x s
            tol = np.full(dq.shape, rad)
            for j, k in enumerate(sp):
                tol[K == k, j] = along
            hit = np.all(dq <= tol, axis=1)
            if exclude_self:
                hit &= src != i
            flag[i, m] = hit.any()
    return flag


def group_selections(spanned):
    """(name, mask) per joint group and for all: the spanned entries (coordinate x muscle) about its coordinates."""
    for gname, ks in GROUPS + (("all", tuple(range(NC))),):
        sel = np.zeros_like(spanned)
        sel[list(ks)] = True
        yield gname, sel & spanned


def any_along(flag, spans):
    """``flag`` (posture x coordinate x muscle) where it holds along any of the muscle's spanned coordinates."""
    out = np.zeros(flag.shape, dtype=bool)
    for m in range(NM):
        out[:, spans[m], m] = flag[:, spans[m], m].any(1)[:, None]
    return out


def rms(v):
    v = v[np.isfinite(v)]
    return 1e3 * math.sqrt(float(np.mean(v ** 2))) if v.size else float("nan")


def run(args):
    ranges, spans, pieces, surface_sha = read_surface(args.surface)
    lo = np.array([r[0] for r in ranges])
    hi = np.array([r[1] for r in ranges])
    centre, inv_half = 0.5 * (lo + hi), 2.0 / (hi - lo)
    data = {s: load_set(args.cache, s) for s in ("validation", "heldout")}
    for s, d in data.items():
        if d is None:
            sys.stderr.write("error: no %s chunks in %s\n" % (s, args.cache))
            return 1
        sys.stderr.write("%s: %d postures\n" % (s, d["q"].shape[0]))
    # the postures must be the fitter's draws
    rng = np.random.default_rng(fit_seed())
    sets = [lo + rng.random((n, NC)) * (hi - lo) for n in (16000, 4000, 3000)]
    for s, ref in (("validation", sets[1]), ("heldout", sets[2])):
        if not np.allclose(data[s]["q"], ref[:data[s]["q"].shape[0]], atol=1e-9):
            sys.stderr.write("error: cached %s postures are not the fitter's draws\n" % s)
            return 1
    C = {s: classify(d, ranges, spans, pieces, centre, inv_half) for s, d in data.items()}
    out = []                                    # report lines (printed, and in the companion header)

    def say(line):
        out.append(line)
        sys.stderr.write(line + "\n")

    spanned = np.zeros((NC, NM), dtype=bool)
    for m in range(NM):
        spanned[spans[m], m] = True
    for s in ("heldout", "validation"):
        c = C[s]
        cl = c["cls"][:, spanned]
        counts = [(cl == v).sum() for v in range(5)]
        say("%s (%d postures, %d entries): %s" % (s, c["q"].shape[0], cl.size, ", ".join(
            "%s %d (%.1f %%)" % (CLASSES[v], counts[v], 100.0 * counts[v] / cl.size) for v in range(5))))
    # accuracy both ways on held-out
    c = C["heldout"]
    e = c["err"]
    acc = []
    for gname, sel in group_selections(spanned):
        ce = e[:, sel]
        cc = c["cls"][:, sel]
        acc.append((gname, rms(ce[cc == 0]), rms(ce[(cc == 0) | (cc == 1)]), rms(ce[cc != 4]),
                    int((cc == 0).sum()), int((cc != 4).sum())))
    say("held-out RMS (surface - computeMomentArm), mm, over trustworthy (continuous) entries / continuous and "
        "conditional-point cuts / all non-failure entries: " + "; ".join(
            "%s %.3f / %.3f / %.3f (%d / %d entries)" % a for a in acc))
    eref = reference_error(c)
    mm = c["cls"] == 2
    anyj = any_along(c["cls"] == 3, spans)
    strict = []
    for gname, sel in group_selections(spanned):
        cc, aj = c["cls"][:, sel], anyj[:, sel]
        strict.append((gname, rms(e[:, sel][(cc == 0) & ~aj]), int(((cc == 0) & ~aj).sum())))
    say("held-out RMS over continuous entries of muscles with no jump within +-3 deg along any of their "
        "coordinates, mm: " + "; ".join("%s %.3f (%d entries)" % a for a in strict))
    # kinks: where L is continuous but its slope jumps, which the jump rule (a second difference above 1 mm
    # needs a moment-arm jump of about 57 mm at 1 deg) does not see
    anyk = any_along(np.isfinite(c["kloc"]), spans)
    kinked = np.isfinite(c["kloc"]) & spanned[None]
    say("held-out kinks (L continuous, a third difference of L at 1 deg within +-3 deg over the step above %g mm: "
        "the moment arm jumps): %d entries (%.1f %%), %d of them continuous" % (
            KINK_MM, int(kinked.sum()), 100.0 * kinked.sum() / (c["cls"] >= 0).sum(),
            int((kinked & (c["cls"] == 0)).sum())))
    nokink = []
    for gname, sel in group_selections(spanned):
        cc, ak = c["cls"][:, sel], anyk[:, sel]
        nokink.append((gname, rms(e[:, sel][(cc == 0) & ~ak]), int(((cc == 0) & ~ak).sum()),
                       rms(e[:, sel][(cc == 0) & ak]), int(((cc == 0) & ak).sum())))
    say("held-out RMS over continuous entries with no kink within +-3 deg along any of the muscle's coordinates / "
        "over continuous entries with one, mm: " + "; ".join("%s %.3f (%d entries) / %.3f (%d)" % a for a in nokink))
    say("held-out mismatch entries (computeMomentArm and -dL/dq more than 1 mm apart): surface - computeMomentArm "
        "RMS %.3f mm, surface - (-dL/dq) RMS %.3f mm (%d entries)" % (rms(e[mm]), rms(eref[mm]), int(mm.sum())))
    # excluded share per muscle
    shares = []
    for m in range(NM):
        cm = c["cls"][:, spans[m], m]
        shares.append((MUSCLES[m], 100.0 * float((cm != 0).mean()),
                       [100.0 * float((cm == v).mean()) for v in range(1, 5)]))
    say("held-out share not trustworthy per muscle, % (cut / mismatch / jump / failure): " + ", ".join(
        "%s %.1f (%.1f/%.1f/%.1f/%.1f)" % ((n, t) + tuple(v)) for n, t, v in shares))

    # recorded discontinuities from validation; flags (leave-one-out on validation, plain on held-out)
    cv = C["validation"]
    recs_src = records(cv, spans)
    say("recorded discontinuities (validation): %s" % ", ".join(
        "%d %ss" % (sum(1 for r in recs_src if r[0] == kind), kind) for kind in ("jump", "failure")))
    ev = reference_error(cv)
    big_v = np.abs(ev) > 2e-3
    choice = None
    for radius in (5.0, 10.0, 15.0, 20.0, 30.0):
        fl = near_flags(cv, recs_src, spans, radius, exclude_self=True)
        flx = np.broadcast_to(fl[:, None, :], ev.shape) & spanned[None]
        ok = np.isfinite(ev) & spanned[None]
        caught = float((flx & big_v & ok).sum()) / max(1, int((big_v & ok).sum()))
        share = float((flx & ok).sum()) / ok.sum()
        say("validation (leave-one-out): radius %g deg flags %.1f %% of entries and %.1f %% of those with error "
            "> 2 mm" % (radius, 100 * share, 100 * caught))
        score = caught - share
        if choice is None or score > choice[0]:
            choice = (score, radius, fl)
    radius, flv = choice[1], choice[2]
    say("chosen neighbourhood: within %g deg along the jump's coordinate and %g deg in the others (largest share "
        "of > 2 mm validation errors flagged minus share of entries flagged)" % (ALONG_DEG, radius))

    # sigma per muscle x coordinate x piece from unflagged validation entries; near from flagged ones
    sig = {}
    near = {}
    ok_v = np.isfinite(ev)
    for m in range(NM):
        for k in spans[m]:
            v = ev[:, k, m]
            base = ok_v[:, k, m] & ~flv[:, m]
            pooled = rms(v[base])
            if not math.isfinite(pooled):
                pooled = rms(v[ok_v[:, k, m]])
            for p in range(len(pieces[m])):
                sel = base & (cv["piece"][:, m] == p)
                s = rms(v[sel]) if sel.sum() >= MIN_PIECE_ENTRIES else pooled
                sig[(m, k, p)] = max(s, SIGMA_FLOOR_MM)
            fsel = ok_v[:, k, m] & flv[:, m]
            near[(m, k)] = rms(v[fsel]) if fsel.sum() >= 5 else float("nan")
    # muscles with too few flagged entries: the RMS of all flagged entries about that coordinate's joint group
    for m in range(NM):
        for k in spans[m]:
            if not math.isfinite(near[(m, k)]):
                g = [ks for _, ks in GROUPS if k in ks][0]
                vals = np.concatenate([ev[:, kk, mm][ok_v[:, kk, mm] & flv[:, mm]] for mm in range(NM)
                                       for kk in spans[mm] if kk in g])
                near[(m, k)] = rms(vals)
            near[(m, k)] = max(near[(m, k)], max(sig[(m, k, p)] for p in range(len(pieces[m]))))

    def sigma_of(cs, flags):
        s = np.zeros(cs["err"].shape)
        for m in range(NM):
            for k in spans[m]:
                base = np.array([sig[(m, k, p)] for p in range(len(pieces[m]))])[cs["piece"][:, m]]
                s[:, k, m] = np.where(flags[:, m], near[(m, k)], base)
        return s * 1e-3

    sv = sigma_of(cv, flv)
    okv = np.isfinite(ev) & spanned[None]
    ratio = np.abs(ev[okv]) / sv[okv]
    factor = float(np.quantile(ratio, COVERAGE)) / 2.0
    factor = max(factor, 1.0)
    say("calibration (validation, leave-one-out flags): factor %.3f on every sigma so that %.0f %% of the "
        "validation entries lie within 2 sigma" % (factor, 100 * COVERAGE))
    for key in sig:
        sig[key] *= factor
    for key in near:
        near[key] *= factor

    # measured on held-out: flags from the validation records
    ch = C["heldout"]
    flh = near_flags(ch, recs_src, spans, radius, exclude_self=False)
    eh = reference_error(ch)
    sh = sigma_of(ch, flh)
    okh = np.isfinite(eh) & spanned[None]
    within = float((np.abs(eh[okh]) <= 2 * sh[okh]).mean())
    big = okh & (np.abs(eh) > 2e-3)
    flx = np.broadcast_to(flh[:, None, :], eh.shape) & spanned[None]
    unrel = flx | (sh > UNRELIABLE_SIGMA_MM * 1e-3)
    say("held-out calibration: %.1f %% of %d entries within 2 sigma of computeMomentArm; of the %d entries with "
        "error > 2 mm, %d (%.1f %%) are near a recorded discontinuity and %d (%.1f %%) carry the reliability flag "
        "(near one, or sigma > %g mm); flagged: %.1f %% of all entries" % (
            100 * within, int(okh.sum()), int(big.sum()), int((big & flx).sum()),
            100.0 * (big & flx).sum() / max(1, big.sum()), int((big & unrel).sum()),
            100.0 * (big & unrel).sum() / max(1, big.sum()), UNRELIABLE_SIGMA_MM,
            100.0 * (unrel & okh).sum() / okh.sum()))
    # the kinks as recorded discontinuities too (validation's, same neighbourhood): measured, not used
    recs_k = records(cv, spans, kinks=True)
    flk = near_flags(ch, recs_k, spans, radius, exclude_self=False)
    unrel_k = (np.broadcast_to(flk[:, None, :], eh.shape) & spanned[None]) | (sh > UNRELIABLE_SIGMA_MM * 1e-3)
    say("held-out, with the validation's %d kinks among the recorded discontinuities (not used): %.1f %% of the "
        "entries with error > 2 mm flagged, %.1f %% of all entries flagged" % (
            sum(1 for r in recs_k if r[0] == "kink"),
            100.0 * (big & unrel_k).sum() / max(1, big.sum()), 100.0 * (unrel_k & okh).sum() / okh.sum()))
    for gname, ks in GROUPS:
        sel = okh.copy()
        sel[:, [k for k in range(NC) if k not in ks]] = False
        say("held-out calibration, %s: %.1f %% within 2 sigma (%d entries)" % (
            gname, 100 * float((np.abs(eh[sel]) <= 2 * sh[sel]).mean()), int(sel.sum())))
    # where the tool calls an entry reliable (no flag), and how far OpenSim's two moment arms are apart on the
    # trustworthy entries: which of the surface's error is its own and which the reference's
    for gname, ks in GROUPS + (("all", tuple(range(NC))),):
        sel = okh.copy()
        sel[:, [k for k in range(NC) if k not in ks]] = False
        tr = sel & (ch["cls"] == 0)
        say("held-out, %s: RMS over entries not flagged unreliable %.3f mm (%d, %.1f %% of non-failure entries), "
            "over trustworthy entries not flagged %.3f mm (%d); on trustworthy entries computeMomentArm - (-dL/dq) "
            "RMS %.3f mm, surface - (-dL/dq) RMS %.3f mm" % (
                gname, rms(eh[sel & ~unrel]), int((sel & ~unrel).sum()), 100.0 * (sel & ~unrel).sum() / sel.sum(),
                rms(eh[tr & ~unrel]), int((tr & ~unrel).sum()), rms((ch["R"] - ch["fd"])[tr]),
                rms((eh + ch["R"] - ch["fd"])[tr])))
    trust = okh & (ch["cls"] == 0)
    say("held-out, validation residuals vs held-out: RMS over continuous entries validation %.3f mm, held-out "
        "%.3f mm (validation postures were in the final refit)" % (
            rms(ev[okv & (cv["cls"] == 0)]), rms(eh[trust])))

    write_outputs(args, C, spans, pieces, sig, near, recs_src, radius, factor, out, surface_sha)
    return 0


def fit_seed():
    return 20250615


def write_outputs(args, C, spans, pieces, sig, near, recs, radius, factor, report, surface_sha):
    prov = ["generator: %s (classify); surface %s sha256=%s" % (
        "tremorplan tools/classify_reference.py v1", os.path.basename(args.surface), surface_sha),
        "postures: the validation and held-out draws of tools/fit_moment_arm_surface.py (seed 20250615)",
        "classes per posture, muscle and spanned coordinate: failure (wrapped path more than 75 mm longer than "
        "unwrapped, or not finite), jump (a second difference of L at 1 deg steps within +-3 deg above 1 mm; "
        "cut when the jump's 1-deg interval holds a cut between the surface's pieces), mismatch "
        "(computeMomentArm and -dL/dq by 5-point central differences of L at 1 deg more than 1 mm apart; "
        "3-point within 2 deg of a range limit, one-sided second-order within 1 deg), "
        "continuous (the rest: trustworthy); in addition kinks, where L is continuous but its slope jumps (a "
        "third difference of L at 1 deg within +-3 deg, over the step, above %g mm)" % KINK_MM]
    # classes: one code string per posture (compact), jumps with their location and size
    codes = "ckmjf"
    order = [(m, k) for m in range(NM) for k in spans[m]]
    lines = ["# Reference quality of OpenSim's moment arms at the fitter's validation and held-out postures "
             "(tools/classify_reference.py; data/SOURCES.md)"] + ["# " + p for p in prov] + [
        "# columns: set; posture index in its set (the fitter's draws); classes = one letter per muscle x spanned "
        "coordinate, in the order of the MUSCLE/COORDINATE columns of tests/data/moment_arm_surface_heldout.csv "
        "(muscles in model order, each muscle's spanned coordinates in coordinate order): c continuous, k cut, "
        "m mismatch, j jump, f failure",
        "# entries per posture: %d (%s)" % (len(order), " ".join("%s/%s" % (MUSCLES[m], COORDS[k])
                                                                  for m, k in order[:3]) + " ..."),
        "set,posture,classes"]
    jl = ["# Jumps of OpenSim's musculotendon length within +-3 deg of the fitter's validation and held-out "
          "postures (tools/classify_reference.py; data/SOURCES.md): class j of reference_classes.csv with the "
          "jump's location (offset from the posture along the coordinate, deg, the middle of its 1-deg "
          "interval) and size (excess change of L over that interval, mm); and the kinks (kind slope: L "
          "continuous, its slope jumps; location the middle of the 3-deg window of the largest third difference, "
          "size the moment arm's jump estimated as that difference over the step, mm)",
          "set,posture,muscle,coordinate,kind,offset_deg,size_mm"]
    for s in ("validation", "heldout"):
        c = C[s]
        for i in range(c["q"].shape[0]):
            lines.append("%s,%d,%s" % (s, i, "".join(codes[c["cls"][i, k, m]] for m, k in order)))
            for m, k in order:
                if c["cls"][i, k, m] == 3:
                    jl.append("%s,%d,%s,%s,length,%.1f,%.2f" % (s, i, MUSCLES[m], COORDS[k], c["jloc"][i, k, m],
                                                                c["jsize"][i, k, m]))
                elif c["cls"][i, k, m] != 4 and np.isfinite(c["kloc"][i, k, m]):
                    jl.append("%s,%d,%s,%s,slope,%.1f,%.2f" % (s, i, MUSCLES[m], COORDS[k], c["kloc"][i, k, m],
                                                               c["ksize"][i, k, m]))
    fit.write_text(args.out_classes, "\n".join(lines) + "\n")
    fit.write_text(args.out_jumps, "\n".join(jl) + "\n")

    # the companion file of the surface
    u = ["# Moment-arm uncertainty of %s: per muscle, coordinate and piece the standard uncertainty of the "
         "surface's moment arm (mm), the uncertainty near a recorded OpenSim discontinuity, and the recorded "
         "discontinuities (tools/classify_reference.py; data/SOURCES.md)" % os.path.basename(args.surface)]
    u += ["# " + p for p in prov]
    u += ["# sigma: RMS of the surface's validation residuals in the piece (entries not near a recorded "
          "discontinuity; against -dL/dq where computeMomentArm mismatches it, else computeMomentArm; pooled over "
          "the muscle x coordinate where a piece has fewer than %d), floor %g mm, times the calibration factor "
          "%.4f (95 %% of validation entries within 2 sigma)" % (MIN_PIECE_ENTRIES, SIGMA_FLOOR_MM, factor),
          "# near: the RMS of the validation residuals near a recorded discontinuity (leave-one-out), at least "
          "the largest piece sigma, times the same factor; an entry is unreliable (the flag) near a recorded "
          "discontinuity or where its sigma exceeds %g mm" % UNRELIABLE_SIGMA_MM,
          "# discontinuities: the validation postures' jumps (q with the jump's coordinate at the jump, deg; "
          "size mm) and wrap failures; a posture is near a jump within %g deg along its coordinate and %g deg "
          "in the muscle's other coordinates, near a failure within %g deg in all" % (ALONG_DEG, radius, radius)]
    u += ["# " + r for r in report]
    u += ["format,tremorplan-moment-arm-uncertainty,1",
          "neighbourhood,%g,%g,%g" % (ALONG_DEG, radius, UNRELIABLE_SIGMA_MM)]
    for m in range(NM):
        for k in spans[m]:
            u.append("near,%s,%s,%.4f" % (MUSCLES[m], COORDS[k], near[(m, k)]))
            u.append("sigma,%s,%s,%s" % (MUSCLES[m], COORDS[k], " ".join(
                "%.4f" % sig[(m, k, p)] for p in range(len(pieces[m])))))
    for kind, m, k, q, size, _ in sorted(recs, key=lambda r: (r[1], r[0], r[2], tuple(r[3]))):
        qd = " ".join("%.2f" % math.degrees(v) for v in q)
        if kind == "jump":
            u.append("jump,%s,%s,%s,%.2f" % (MUSCLES[m], COORDS[k], qd, size))
        else:
            u.append("failure,%s,,%s," % (MUSCLES[m], qd))
    fit.write_text(args.out_uncertainty, "\n".join(u) + "\n")
    sys.stderr.write("wrote %s, %s (%d discontinuities)\n" % (args.out_classes, args.out_uncertainty, len(recs)))
