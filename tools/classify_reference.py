#!/usr/bin/env python3
"""Classify OpenSim's moment-arm reference at the fitter's validation and held-out postures (issue 20).

tremorplan reference-quality classifier. Two subcommands:

1. ``sample`` (OpenSim + numpy): for the validation (4000) and held-out (3000) postures of
   ``tools/fit_moment_arm_surface.py`` (same seed, same draws, same model loading, scaling and posing), per
   posture: every muscle's musculotendon length L, L with every wrap object disabled, ``computeMomentArm``
   about the coordinates the muscle spans, and L at offsets -3..3 deg (1 deg apart) along each of the 7
   coordinates (NaN where an offset leaves the coordinate's range). Chunks of ``--chunk`` postures are cached
   as ``CACHE/SET_NNNN.npz`` (a crash or a stop costs at most one chunk; a rerun resumes). ``--workers``
   processes (1 or 2 here), run under ``nice``.
2. ``classify`` (numpy only): from the cache and the surface (``data/models/baker2025/moment_arm_surface.csv``,
   evaluated here in numpy from its monomials), per posture, muscle and spanned coordinate k one class:
   - ``failure``: OpenSim's wrapping fails (the fitter's rule: wrapped path more than 75 mm longer than with
     wrapping disabled) or a value is not finite;
   - ``jump``: a second difference of L at 1 deg steps along k, centred within +-2 deg (so the jump lies within
     +-3 deg), exceeds 1 mm (the characterization's rule; a smooth L's is below 0.4 mm); recorded with the
     jump's location (the 1-deg interval with the largest |first difference - its neighbours' mean|) and size
     (that excess first difference, mm). A jump whose interval contains a cut between the surface's pieces
     along k (a conditional path point's range end, which the pieces reproduce exactly) is ``cut``, not
     ``jump``;
   - ``mismatch``: ``computeMomentArm`` differs from -dL/dq (5-point central differences of L at 1 deg; 3-point
     within 2 deg of a range limit, one-sided second-order within 1 deg, so that no entry escapes the check) by
     more than 1 mm;
   - ``continuous``: none of these (a trustworthy entry).
   and the surface's error against ``computeMomentArm``. In addition, not a class: a **kink** where L is
   continuous but its slope jumps (a path switching sides of a wrap object where both sides are equally long),
   found as a third difference of L at 1 deg within +-3 deg whose quotient by the step (the moment arm's jump)
   exceeds 1 mm; the jump rule sees only kinks above about 57 mm (a second difference of 1 mm at 1 deg). The
   held-out RMS is printed without the entries near a kink as well, and what the kinks would do as recorded
   discontinuities of the error bars (measured, not used: they flag more entries than they catch errors). Writes
   - ``--out-classes`` (``data/surface/reference_classes.csv``): per posture one letter per muscle x spanned
     coordinate (c continuous, k cut, m mismatch, j jump, f failure);
   - ``--out-jumps`` (``data/surface/reference_jumps.csv``): the jumps (kind ``length``) and the kinks (kind
     ``slope``) with their location and size;
   - ``--out-uncertainty`` (``data/models/baker2025/moment_arm_surface_uncertainty.csv``, the surface's
     companion file): per muscle, coordinate and surface
     piece the standard uncertainty of the surface's moment arm, from the validation residuals of that piece's
     continuous entries (RMS, times a calibration factor chosen on validation so that 95 % of the validation
     entries of all classes lie within 2 sigma), and the inflation near a recorded jump;
     the companion file also lists the validation jumps and failures (the recorded discontinuities tremorplan
     looks up at any posture; the held-out ones are left out so that the held-out calibration is measured on
     data the error bars never saw);
   and prints the held-out accuracy both ways and the calibration (tools/README.md).

Example (repository root, ``../shared`` next to it)::

    nice -n 10 /tmp/osenv/bin/python tools/classify_reference.py sample --osim ../shared/models/MOBL_ARMS_41.osim \\
        --scale-factors ../shared/models/effective_scale_factors.json --cache /tmp/ma_cache --workers 2
    python3 tools/classify_reference.py classify --cache /tmp/ma_cache
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import multiprocessing  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import generate_moment_arms as gen  # noqa: E402

import numpy as np  # noqa: E402

TOOL = "tremorplan tools/classify_reference.py v1"
COORDS = gen.COORDS
MUSCLES = gen.MUSCLES
NC = len(COORDS)
NM = len(MUSCLES)
SEED = 20250615
COUNTS = (16000, 4000, 3000)
SETS = ("validation", "heldout")
OFFSETS = (-3, -2, -1, 0, 1, 2, 3)     # deg
STEP = math.radians(1.0)

_W = {}


def _init(osim_path, scale_path):
    import fit_moment_arm_surface as fit
    fit._worker_init(osim_path, scale_path, 1.0)
    _W.update(fit._W)
    _W["ranges"] = [_W["model"].coordinate_range(c) for c in COORDS]


def _eval(task):
    path, qs = task
    if os.path.isfile(path):
        return path
    model, nowrap, spans, ranges = _W["model"], _W["nowrap"], _W["spans"], _W["ranges"]
    n = len(qs)
    L = np.empty((n, NM))
    N = np.empty((n, NM))
    R = np.zeros((n, NC, NM))
    lines = np.full((n, NC, len(OFFSETS), NM), np.nan)
    for i, q in enumerate(qs):
        pose = dict(zip(COORDS, (float(v) for v in q)))
        model.set_pose(pose)
        st = model.state
        for m, mus in enumerate(model.muscles):
            L[i, m] = mus.getLength(st)
            for k in spans[m]:
                R[i, k, m] = mus.computeMomentArm(st, model.coords[COORDS[k]])
        nowrap.set_pose(pose)
        for m, mus in enumerate(nowrap.muscles):
            N[i, m] = mus.getLength(nowrap.state)
        for k in range(NC):
            for j, off in enumerate(OFFSETS):
                if off == 0:
                    lines[i, k, j] = L[i]
                    continue
                v = float(q[k]) + off * STEP
                if not ranges[k][0] <= v <= ranges[k][1]:
                    continue
                p = dict(pose)
                p[COORDS[k]] = v
                model.set_pose(p)
                for m, mus in enumerate(model.muscles):
                    lines[i, k, j, m] = mus.getLength(model.state)
    tmp = path + ".tmp.npz"
    np.savez(tmp, L=L, N=N, R=R, lines=lines, q=np.asarray(qs))
    os.replace(tmp, path)
    return path


def postures(ranges):
    lo = np.array([r[0] for r in ranges])
    hi = np.array([r[1] for r in ranges])
    rng = np.random.default_rng(SEED)
    sets = [lo + rng.random((n, NC)) * (hi - lo) for n in COUNTS]
    return {"validation": sets[1], "heldout": sets[2]}


def cmd_sample(args):
    osim = gen.import_opensim()
    osim.Logger.setLevelString("error")
    scales = gen.read_scale_factors(args.scale_factors)[0] if args.scale_factors else {}
    model = gen.OsimModel(osim, args.osim, scales, 1.0)
    ranges = [model.coordinate_range(c) for c in COORDS]
    sets = postures(ranges)
    os.makedirs(args.cache, exist_ok=True)
    tasks = []
    # held-out first (the measurement), then validation, interleaved so a partial run has both
    order = []
    for name in ("heldout", "validation"):
        qs = sets[name][:args.limit] if args.limit else sets[name]
        order.append([(os.path.join(args.cache, "%s_%04d.npz" % (name, i // args.chunk)), qs[i:i + args.chunk])
                      for i in range(0, len(qs), args.chunk)])
    for a in range(max(len(o) for o in order)):
        for o in order:
            if a < len(o):
                tasks.append(o[a])
    todo = [t for t in tasks if not os.path.isfile(t[0])]
    sys.stderr.write("%d chunks, %d to do\n" % (len(tasks), len(todo)))
    t0 = time.time()
    if args.workers <= 1:
        _init(args.osim, args.scale_factors)
        for i, t in enumerate(todo):
            _eval(t)
            sys.stderr.write("%s done (%d/%d, %.0f s)\n" % (t[0], i + 1, len(todo), time.time() - t0))
    else:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(args.workers, initializer=_init, initargs=(args.osim, args.scale_factors)) as pool:
            for i, p in enumerate(pool.imap(_eval, todo, chunksize=1)):
                sys.stderr.write("%s done (%d/%d, %.0f s)\n" % (p, i + 1, len(todo), time.time() - t0))
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("sample")
    s.add_argument("--osim", required=True)
    s.add_argument("--scale-factors")
    s.add_argument("--cache", required=True)
    s.add_argument("--workers", type=int, default=1)
    s.add_argument("--chunk", type=int, default=25)
    s.add_argument("--limit", type=int, default=0, help="only the first N postures of each set (timing)")
    c = sub.add_parser("classify")
    c.add_argument("--cache", required=True)
    c.add_argument("--surface", default="data/models/baker2025/moment_arm_surface.csv")
    c.add_argument("--out-classes", default="data/surface/reference_classes.csv")
    c.add_argument("--out-jumps", default="data/surface/reference_jumps.csv")
    c.add_argument("--out-uncertainty", default="data/models/baker2025/moment_arm_surface_uncertainty.csv")
    a = ap.parse_args()
    if a.cmd == "sample":
        sys.exit(cmd_sample(a))
    import classify_analysis
    sys.exit(classify_analysis.run(a))
