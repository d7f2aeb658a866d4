"""cv2.StereoBM(64, 15) timing, median of N runs at T threads: python3 benches/bm_timing.py LEFT RIGHT [RUNS] [T]."""
import sys
import time

import cv2
import numpy as np

l = cv2.imread(sys.argv[1], cv2.IMREAD_UNCHANGED)
r = cv2.imread(sys.argv[2], cv2.IMREAD_UNCHANGED)
runs = int(sys.argv[3]) if len(sys.argv) > 3 else 30
cv2.setNumThreads(int(sys.argv[4]) if len(sys.argv) > 4 else 1)
bm = cv2.StereoBM_create(64, 15)
for _ in range(3):
    bm.compute(l, r)
t = []
for _ in range(runs):
    s = time.perf_counter()
    bm.compute(l, r)
    t.append((time.perf_counter() - s) * 1e3)
print(f"cv2 StereoBM {l.shape[1]}x{l.shape[0]} threads {cv2.getNumThreads()}: median {np.median(t):.2f} ms")
