#!/usr/bin/env python3
"""Times Peregrine against OpenCV (cv2) on the same pixels, in the same run, and prints a table.

    for round in 1..R:
      for size in sizes:                    # the image is resized ONCE per size with cv2.INTER_AREA -> temp PNG
        for threads in threads:
          cv2.setNumThreads(threads); time every kernel with cv2 (median of --runs after --warmup)
          run `peregrine bench --image THAT_PNG --sizes WxH --threads T ...` and read its JSON lines
    report, per kernel x size x threads, the median over rounds of each side's median, and the ratio; with
    more than one round also the median and quartiles of the per-round ratios (each round's Peregrine median over
    its OpenCV median) and how many rounds were at most 1.0 and 0.5: the spread a single ratio hides

Interleaving the two sides round by round spreads any drift of a shared machine over both.
Both sides read the same temp PNG, so they time identical pixels. The kernel names and parameters are those of
`peregrine bench --list` (src/cli/kernels.rs); OpenCV defaults elsewhere.

Usage:
    python3 benches/compare_opencv.py [--sizes 640x480,1920x1080] [--threads 1,2] [--rounds 3]
        [--runs 30] [--warmup 3] [--kernels all] [--image FILE] [--stereo LEFT,RIGHT] [--markdown FILE]
        [--no-build] [--bin PATH]

It installs opencv-python-headless==5.1.0.95 and numpy==2.4.6 with pip if they are missing, and runs
`cargo build --release -p peregrine` (a no-op when up to date) unless --no-build.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CV2_PIN = "opencv-python-headless==5.1.0.95"
NUMPY_PIN = "numpy==2.4.6"


def ensure_deps():
    """Imports cv2 and numpy, installing the pinned versions with pip if either is missing."""
    try:
        import cv2  # noqa: F401
        import numpy  # noqa: F401
    except ImportError:
        print(f"installing {CV2_PIN} {NUMPY_PIN} ...", file=sys.stderr)
        subprocess.check_call([sys.executable, "-m", "pip", "install", "--quiet", CV2_PIN, NUMPY_PIN])
    import cv2
    import numpy

    if cv2.__version__ != "5.1.0":
        print(f"warning: cv2 {cv2.__version__} is not the pinned 5.1.0 ({CV2_PIN})", file=sys.stderr)
    return cv2, numpy


def build_peregrine(no_build: bool, bin_path: str | None) -> Path:
    """Builds the release binary (unless told not to) and returns its path."""
    if bin_path:
        return Path(bin_path)
    if not no_build:
        subprocess.check_call(["cargo", "build", "--release", "-p", "peregrine", "--bin", "peregrine"], cwd=REPO)
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    exe = target / "release" / ("peregrine.exe" if os.name == "nt" else "peregrine")
    if not exe.is_file():
        sys.exit(f"error: {exe} not found (build with `cargo build --release -p peregrine`)")
    return exe


def cv2_kernels(cv2, np):
    """name -> setup(img) -> run() returning seconds; mirrors src/cli/kernels.rs."""
    perf = time.perf_counter

    def timed(f):
        t = perf()
        r = f()
        d = perf() - t
        del r
        return d

    def subpix(img):
        start = cv2.goodFeaturesToTrack(img, 500, 0.01, 7)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)

        def run():
            pts = start.copy()  # untimed reset: cornerSubPix refines in place
            return timed(lambda: cv2.cornerSubPix(img, pts, (5, 5), (-1, -1), crit))

        return run

    def f32(img):
        imgf = img.astype(np.float32)
        return lambda: timed(lambda: cv2.GaussianBlur(imgf, (5, 5), 0))

    def lk(img):
        nxt = cv2.warpAffine(img, np.float32([[1, 0, 2.5], [0, 1, 1.5]]), (img.shape[1], img.shape[0]),
                             flags=cv2.INTER_LINEAR)
        pts = cv2.goodFeaturesToTrack(img, 500, 0.01, 7)
        return lambda: timed(lambda: cv2.calcOpticalFlowPyrLK(img, nxt, pts, None, winSize=(21, 21), maxLevel=3))

    def pnp_problem(n, w, h, outliers):
        # Mirrors pnp_bench_problem in src/cli/kernels.rs: the same LCG uniforms, in the same order.
        state = [5]
        mask = (1 << 64) - 1

        def uni():
            state[0] = (state[0] * 6364136223846793005 + 1442695040888963407) & mask
            return (state[0] >> 11) / float(1 << 53)

        K = np.array([[0.9 * w, 0, w / 2.0], [0, 0.9 * w, h / 2.0], [0, 0, 1.0]])
        obj = np.array([[2 * uni() - 1, 2 * uni() - 1, 2 * uni() - 1] for _ in range(n)])
        img = cv2.projectPoints(obj, np.array([0.2, -0.3, 0.1]), np.array([0.1, -0.1, 6.0]), K, None)[0].reshape(-1, 2)
        for i in range(n):
            u1, u2 = uni(), uni()
            r = np.sqrt(-2.0 * np.log(1.0 - u1))
            img[i] += [r * np.cos(2 * np.pi * u2), r * np.sin(2 * np.pi * u2)]
            if outliers and i % 10 < 3:
                img[i] = [uni() * w, uni() * h]
        return obj, img, K

    def pnp(n, ransac):
        def setup(img):
            obj, pts, K = pnp_problem(n, img.shape[1], img.shape[0], ransac)
            if ransac:
                return lambda: timed(lambda: cv2.solvePnPRansac(obj, pts, K, None))
            return lambda: timed(lambda: cv2.solvePnP(obj, pts, K, None, flags=cv2.SOLVEPNP_ITERATIVE))

        return setup

    def shifted8(img):
        # The bench image shifted 8 px left (last column repeated), as src/cli/kernels.rs stereo_shifted_pair.
        return np.concatenate([img[:, 8:], np.repeat(img[:, -1:], 8, axis=1)], axis=1)

    def stereo_bm(img):
        # `img` is the bench image (paired with its copy shifted 8 px left) or, with --stereo, a (left, right) pair.
        left, right = img if isinstance(img, tuple) else (img, shifted8(img))
        bm = cv2.StereoBM_create(64, 15)
        return lambda: timed(lambda: bm.compute(left, right))

    def sgbm(mode):
        def setup(img):
            left, right = img if isinstance(img, tuple) else (img, shifted8(img))
            m = cv2.StereoSGBM.create(0, 64, 5, mode=mode)
            return lambda: timed(lambda: m.compute(left, right))

        return setup

    def bench_descriptors(n, seed):
        # Same generator as bench_descriptors in src/cli/kernels.rs: top byte of a 64-bit LCG.
        out = np.empty(n * 128, np.float32)
        s = seed
        m = (1 << 64) - 1
        for i in range(n * 128):
            s = (s * 6364136223846793005 + 1442695040888963407) & m
            out[i] = s >> 56
        return out.reshape(n, 128)

    def bf_knn(img):
        q, t = bench_descriptors(2000, 1), bench_descriptors(5000, 2)
        bf = cv2.BFMatcher(cv2.NORM_L2)
        return lambda: timed(lambda: bf.knnMatch(q, t, k=2))

    def bf_knn_sift(img):
        # The 1.5x image comes from cv2.resize(INTER_AREA) here and from Peregrine's resize_area there (bilinear
        # when enlarging on both sides, not bit-identical): descriptor counts agree to a few percent.
        h, w = img.shape
        big = cv2.resize(img, (w * 3 // 2, h * 3 // 2), interpolation=cv2.INTER_AREA)
        sift = cv2.SIFT_create()
        _, q = sift.detectAndCompute(img, None)
        _, t = sift.detectAndCompute(big, None)
        bf = cv2.BFMatcher(cv2.NORM_L2)
        return lambda: timed(lambda: bf.knnMatch(q, t, k=2))

    def sift(img):
        s = cv2.SIFT_create()
        return lambda: timed(lambda: s.detectAndCompute(img, None))

    return {
        "bf_knn_match": bf_knn_sift,
        "bf_knn_match_2000x5000": bf_knn,
        "sift_detect_and_compute": sift,
        "equalize_hist": lambda img: lambda: timed(lambda: cv2.equalizeHist(img)),
        "gaussian_blur_u8_5x5": lambda img: lambda: timed(lambda: cv2.GaussianBlur(img, (5, 5), 0)),
        "gaussian_blur_u8_sigma1.6": lambda img: lambda: timed(lambda: cv2.GaussianBlur(img, (0, 0), 1.6)),
        "gaussian_blur_f32_5x5": f32,
        "sobel_dx_i16": lambda img: lambda: timed(lambda: cv2.Sobel(img, cv2.CV_16S, 1, 0, ksize=3)),
        "scharr_dx_i16": lambda img: lambda: timed(lambda: cv2.Scharr(img, cv2.CV_16S, 1, 0)),
        "corner_harris": lambda img: lambda: timed(lambda: cv2.cornerHarris(img, 3, 3, 0.04)),
        "corner_min_eigen_val": lambda img: lambda: timed(lambda: cv2.cornerMinEigenVal(img, 3, ksize=3)),
        "good_features_to_track": lambda img: lambda: timed(lambda: cv2.goodFeaturesToTrack(img, 500, 0.01, 7)),
        "corner_sub_pix": subpix,
        "pyr_down_u8": lambda img: lambda: timed(lambda: cv2.pyrDown(img)),
        "build_optical_flow_pyramid": lambda img: lambda: timed(lambda: cv2.buildOpticalFlowPyramid(img, (21, 21), 3)),
        "calc_optical_flow_pyr_lk": lk,
        "solve_pnp_100": pnp(100, False),
        "solve_pnp_1000": pnp(1000, False),
        "solve_pnp_ransac_100": pnp(100, True),
        "solve_pnp_ransac_1000": pnp(1000, True),
        "stereo_bm": stereo_bm,
        "stereo_sgbm": sgbm(cv2.STEREO_SGBM_MODE_SGBM),
        "stereo_sgbm_3way": sgbm(cv2.STEREO_SGBM_MODE_SGBM_3WAY),
    }


def time_cv2(setup, img, warmup: int, runs: int) -> float:
    run = setup(img)
    for _ in range(warmup):
        run()
    return statistics.median(run() for _ in range(runs)) * 1e3


def run_peregrine(exe: Path, png: Path, w: int, h: int, t: int, kernels: list[str], runs: int, warmup: int,
                  stereo: str | None = None):
    """Returns {kernel: median_ms or error string}. Falls back to one call per kernel if a call fails.
    With `stereo` ("LEFT,RIGHT"), the stereo kernels run on that pair, whose size is (w, h)."""

    def call(names):
        cmd = [str(exe), "bench", "--image", str(png), "--sizes", f"{w}x{h}", "--threads", str(t),
               "--kernels", ",".join(names), "--runs", str(runs), "--warmup", str(warmup)]
        if stereo:
            cmd += ["--stereo", stereo]
        p = subprocess.run(cmd, capture_output=True, text=True)
        out = {}
        for line in p.stdout.splitlines():
            rec = json.loads(line)
            if (rec["width"], rec["height"], rec["threads"]) == (w, h, t):
                out[rec["kernel"]] = rec["median_ms"]
        err = p.stderr.strip().splitlines()[0] if p.returncode != 0 and p.stderr.strip() else None
        if p.returncode != 0 and err is None:
            err = f"exit {p.returncode}"
        return out, err

    out, err = call(kernels)
    if err is None:
        return out
    for k in kernels:
        if k not in out:
            one, e = call([k])
            out[k] = one.get(k, e or "no output")
    return out


def record(results: dict, w: int, h: int, t: int, pg: dict):
    """Adds one Peregrine call's medians (or its error) to `results[(kernel, w, h, t)]`."""
    for k, v in pg.items():
        rec = results.setdefault((k, w, h, t), {"cv": [], "pg": [], "err": None})
        if isinstance(v, str):
            rec["err"] = v
        else:
            rec["pg"].append(v)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def build_flags() -> str:
    cfg = REPO / ".cargo" / "config.toml"
    try:
        lines = [ln.strip() for ln in cfg.read_text().splitlines() if "rustflags" in ln and not ln.strip().startswith("#")]
        return "; ".join(lines) or "(no rustflags in .cargo/config.toml)"
    except OSError:
        return "(no .cargo/config.toml)"


def parse_sizes(s: str):
    out = []
    for part in s.split(","):
        w, h = part.lower().split("x")
        out.append((int(w), int(h)))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="640x480,1920x1080")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--kernels", default="all")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--image", default=str(REPO / "fixtures" / "inputs" / "bench.png"))
    ap.add_argument("--stereo", metavar="LEFT,RIGHT",
                    help="time the stereo kernels on this rectified pair at its own size (default: the bench image "
                         "and its copy shifted 8 px left, at each --sizes)")
    ap.add_argument("--markdown", help="also write the table as markdown to this file")
    ap.add_argument("--no-build", action="store_true", help="do not run cargo build --release")
    ap.add_argument("--bin", help="peregrine binary to use (implies --no-build)")
    args = ap.parse_args()

    cv2, np = ensure_deps()
    exe = build_peregrine(args.no_build, args.bin)
    table = cv2_kernels(cv2, np)
    kernels = list(table) if args.kernels == "all" else [k.strip() for k in args.kernels.split(",") if k.strip()]
    unknown = [k for k in kernels if k not in table]
    if unknown:
        sys.exit(f"error: unknown kernels {unknown} (known: {', '.join(table)})")
    sizes = parse_sizes(args.sizes)
    threads = [int(t) for t in args.threads.split(",")]

    base = cv2.imread(args.image, cv2.IMREAD_UNCHANGED)
    if base is None:
        sys.exit(f"error: cannot read {args.image}")
    if base.ndim == 3:
        base = cv2.cvtColor(base, cv2.COLOR_BGRA2GRAY if base.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if base.dtype != np.uint8:
        sys.exit(f"error: {args.image} is {base.dtype}, the bench needs an 8-bit image")

    pair = None
    on_pair = []
    if args.stereo:
        paths = args.stereo.split(",")
        if len(paths) != 2:
            sys.exit(f"error: --stereo expects LEFT,RIGHT, got {args.stereo!r}")
        pair = tuple(cv2.imread(p, cv2.IMREAD_GRAYSCALE) for p in paths)
        if any(im is None for im in pair) or pair[0].shape != pair[1].shape:
            sys.exit(f"error: --stereo {args.stereo}: unreadable images or different sizes")
        on_pair = [k for k in kernels if k.startswith("stereo_")]
        kernels = [k for k in kernels if k not in on_pair]
    ph, pw = pair[0].shape if pair else (0, 0)

    info = subprocess.run([str(exe), "bench", "--info"], capture_output=True, text=True).stdout.strip()
    results: dict[tuple, dict[str, list]] = {}
    with tempfile.TemporaryDirectory(prefix="peregrine-cmp-") as tmp:
        imgs = {}
        for w, h in sizes:
            resized = base if base.shape == (h, w) else cv2.resize(base, (w, h), interpolation=cv2.INTER_AREA)
            png = Path(tmp) / f"bench_{w}x{h}.png"
            cv2.imwrite(str(png), resized)
            imgs[(w, h)] = (png, cv2.imread(str(png), cv2.IMREAD_UNCHANGED))
        for r in range(args.rounds):
            for (w, h), (png, img) in imgs.items():
                for t in threads:
                    print(f"round {r + 1}/{args.rounds}: {w}x{h}, {t} thread(s)", file=sys.stderr)
                    cv2.setNumThreads(t)
                    for k in kernels:
                        rec = results.setdefault((k, w, h, t), {"cv": [], "pg": [], "err": None})
                        rec["cv"].append(time_cv2(table[k], img, args.warmup, args.runs))
                    record(results, w, h, t, run_peregrine(exe, png, w, h, t, kernels, args.runs, args.warmup))
            for t in threads if on_pair else []:
                print(f"round {r + 1}/{args.rounds}: stereo pair {pw}x{ph}, {t} thread(s)", file=sys.stderr)
                cv2.setNumThreads(t)
                for k in on_pair:
                    rec = results.setdefault((k, pw, ph, t), {"cv": [], "pg": [], "err": None})
                    rec["cv"].append(time_cv2(table[k], pair, args.warmup, args.runs))
                png0 = next(iter(imgs.values()))[0]
                record(results, pw, ph, t,
                       run_peregrine(exe, png0, pw, ph, t, on_pair, args.runs, args.warmup, args.stereo))

    header = [
        f"date: {datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}",
        f"cpu: {cpu_model()} ({os.cpu_count()} logical CPUs)",
        f"cv2: {cv2.__version__}, numpy {np.__version__}, python {platform.python_version()}",
        f"peregrine build flags: {build_flags()}",
        f"peregrine --info: {info}",
        f"image: {args.image} resized with cv2.INTER_AREA; {args.rounds} rounds x {args.runs} runs "
        f"(+{args.warmup} warm-up); medians; ratio = Peregrine ms / OpenCV ms (< 1: Peregrine faster)",
    ] + ([f"stereo kernels: on the pair {args.stereo} ({pw}x{ph})"] if on_pair else [])
    cols = ["kernel", "size", "threads", "OpenCV ms", "Peregrine ms", "ratio"]
    rounds = args.rounds > 1
    if rounds:
        cols += ["round ratios q1 / median / q3", "rounds <= 1.0", "rounds <= 0.5"]
    rows = []
    for k, ksizes in [(k, sizes) for k in kernels] + [(k, [(pw, ph)]) for k in on_pair]:
        for w, h in ksizes:
            for t in threads:
                rec = results[(k, w, h, t)]
                cv = statistics.median(rec["cv"])
                if rec["pg"]:
                    pg = statistics.median(rec["pg"])
                    row = [k, f"{w}x{h}", str(t), f"{cv:.3f}", f"{pg:.3f}", f"{pg / cv:.2f}"]
                    if rounds:
                        # Rounds are paired by position; a round whose Peregrine call failed has no entry in "pg".
                        rs = [p / c for p, c in zip(rec["pg"], rec["cv"])] if len(rec["pg"]) == len(rec["cv"]) else []
                        if len(rs) > 1:
                            q = statistics.quantiles(rs, n=4, method="inclusive")
                            row += [f"{q[0]:.2f} / {q[1]:.2f} / {q[2]:.2f}", f"{sum(x <= 1.0 for x in rs)}/{len(rs)}",
                                    f"{sum(x <= 0.5 for x in rs)}/{len(rs)}"]
                        else:
                            row += ["-", "-", "-"]
                    rows.append(row)
                else:
                    rows.append([k, f"{w}x{h}", str(t), f"{cv:.3f}", "error", rec["err"] or "-"]
                                + (["-", "-", "-"] if rounds else []))
    widths = [max(len(c), *(len(r[i]) for r in rows)) if rows else len(c) for i, c in enumerate(cols)]
    print("\n".join(header))
    print("  ".join(c.ljust(widths[i]) for i, c in enumerate(cols)))
    for r in rows:
        print("  ".join(v.ljust(widths[i]) for i, v in enumerate(r)).rstrip())
    if args.markdown:
        md = ["# Peregrine vs OpenCV", ""] + [f"- {h}" for h in header] + ["", "| " + " | ".join(cols) + " |",
                                                                             "|" + "---|" * len(cols)]
        md += ["| " + " | ".join(r) + " |" for r in rows]
        Path(args.markdown).write_text("\n".join(md) + "\n")
        print(f"wrote {args.markdown}", file=sys.stderr)


if __name__ == "__main__":
    main()
