"""Ground-truth accuracy of OpenCV's StereoBM on the Middlebury motorcycle pair (scikit-image), and the inputs for
the Rust side (`cargo run --release -p peregrine-stereo --example stereo_gt -- DIR`), which prints the same figures for Peregrine.

    python3 benches/stereo_gt.py DIR      # writes DIR/{left,right}.png, DIR/gt.npy, DIR/corners.npy; prints OpenCV's
    python3 benches/stereo_gt.py DIR --synthetic   # the same files for a synthetic pair with exact disparity (below)

Figures: among pixels with finite ground truth where the matcher gives a valid disparity, the share off by > 1 px
and > 2 px (and the share of GT pixels that got a valid disparity). skimage's disparity is Middlebury's disp0 scaled
to this resolution: x_left - x_right directly (doffs only enters depth), so it compares to disparity/16 as is.
"""

import sys
from pathlib import Path

import cv2
import numpy as np
import skimage.data as skd

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "fixtures"))
from inputs import grey  # noqa: E402


def stats(name, disp, valid, gt):
    ok = np.isfinite(gt) & valid
    err = np.abs(disp[ok] - gt[ok])
    cover = ok.sum() / np.isfinite(gt).sum()
    print(f"{name}: valid {ok.sum()} px ({cover:.1%} of GT), >1 px {np.mean(err > 1):.2%}, >2 px {np.mean(err > 2):.2%}, "
          f"median {np.median(err):.3f} px")


SUB = 4  # sub-samples per pixel side when rendering the synthetic pair (as skimage's 4x downscale of Middlebury)


def synthetic_pair(w=640, h=480, seed=20261215):
    """A rectified pair rendered from four textured planes with known disparity (a second pair with ground truth).

    Each layer k is a plane in disparity space, d_k(x, y) = a + b x + c y in left-image coordinates (a plane in 3D),
    covering a region of the left image and carrying a photograph (scikit-image) as texture in left coordinates.
    Left pixel: the visible layer at x is the one with the largest disparity whose region holds x. Right position
    xi: each layer's left position x = (xi + a + c y) / (1 - b); the visible one is the largest disparity among those
    whose region holds their x. Each pixel is the mean of SUB x SUB sub-samples (a camera's area integration), then
    noise (sigma 1 grey level) and a small exposure difference on the right (gain 0.97, offset +3), rounded to u8.
    Ground truth: the disparity of the visible layer at the left pixel centre (finite everywhere, as Middlebury's
    disp0, occluded pixels included). Layers: a slanted background, a fronto-parallel box, a slanted ellipse in
    front, a thin pole nearest.
    """
    rng = np.random.default_rng(seed)
    tex = {n: grey(getattr(skd, n)()) if getattr(skd, n)().ndim == 3 else getattr(skd, n)()
           for n in ("coffee", "chelsea", "astronaut", "gravel")}
    layers = [  # (texture, a, b, c, region(x, y) -> bool)
        ("coffee", 12.0, 0.02, 0.015, lambda x, y: np.ones_like(x, bool)),
        ("chelsea", 30.0, 0.0, 0.0, lambda x, y: (x >= 150) & (x < 330) & (y >= 80) & (y < 300)),
        ("astronaut", 45.0 - 0.03 * 420, 0.03, 0.0, lambda x, y: ((x - 420) / 120) ** 2 + ((y - 300) / 90) ** 2 < 1),
        ("gravel", 55.0, 0.0, 0.0, lambda x, y: (x >= 560) & (x < 570) & (y >= 40) & (y < 440)),
    ]

    def texture(name, x, y):
        t = tex[name].astype(np.float32)
        sx, sy = (t.shape[1] - 1) / w, (t.shape[0] - 1) / h
        return cv2.remap(t, (x * sx).astype(np.float32), (y * sy).astype(np.float32), cv2.INTER_CUBIC,
                         borderMode=cv2.BORDER_REFLECT)

    off = (np.arange(SUB) + 0.5) / SUB
    ys = (np.arange(h)[:, None] + off[None, :]).reshape(-1)
    xs = (np.arange(w)[:, None] + off[None, :]).reshape(-1)
    X, Y = np.meshgrid(xs, ys)

    def render(right):
        best_d = np.full(X.shape, -np.inf, np.float64)
        img = np.zeros(X.shape, np.float32)
        for name, a, b, c, region in layers:
            x = (X + a + c * Y) / (1 - b) if right else X
            d = a + b * x + c * Y
            vis = region(x, Y) & (d > best_d)
            best_d = np.where(vis, d, best_d)
            img = np.where(vis, texture(name, x, Y), img)
        return img.reshape(h, SUB, w, SUB).mean(axis=(1, 3))

    left = render(False) + rng.normal(0, 1.0, (h, w))
    right = 0.97 * render(True) + 3 + rng.normal(0, 1.0, (h, w))
    gl = np.clip(np.round(left), 0, 255).astype(np.uint8)
    gr = np.clip(np.round(right), 0, 255).astype(np.uint8)
    cx, cy = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    gt = np.full((h, w), -np.inf)
    for _, a, b, c, region in layers:
        d = a + b * cx + c * cy
        gt = np.where(region(cx, cy) & (d > gt), d, gt)
    return gl, gr, gt


def main():
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    if "--synthetic" in sys.argv[2:]:
        gl, gr, gt = synthetic_pair()
    else:
        ml, mr, gt = skd.stereo_motorcycle()
        gl, gr = grey(ml), grey(mr)
    cv2.imwrite(str(out / "left.png"), gl)
    cv2.imwrite(str(out / "right.png"), gr)
    np.save(out / "gt.npy", gt.astype(np.float32))
    corners = cv2.goodFeaturesToTrack(gl, 1000, 0.01, 7).reshape(-1, 2).astype(np.float32)
    np.save(out / "corners.npy", corners)
    for bs in (15, 21):
        bm = cv2.StereoBM_create(64, bs)
        d = bm.compute(gl, gr)
        stats(f"OpenCV StereoBM 64/{bs}", d.astype(np.float32) / 16, d > -16, gt)
    sg = cv2.StereoSGBM_create(0, 64, 5)
    d = sg.compute(gl, gr)
    stats("OpenCV StereoSGBM 64/5 (defaults otherwise)", d.astype(np.float32) / 16, d > -16, gt)


if __name__ == "__main__":
    main()
