"""Ground-truth accuracy of OpenCV's StereoBM on the Middlebury motorcycle pair (scikit-image), and the inputs for
the Rust side (`cargo run --release -p peregrine-stereo --example stereo_gt -- DIR`), which prints the same figures for Peregrine.

    python3 benches/stereo_gt.py DIR      # writes DIR/{left,right}.png, DIR/gt.npy, DIR/corners.npy; prints OpenCV's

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


def main():
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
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
