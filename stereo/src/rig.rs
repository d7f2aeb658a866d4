//! A rectified stereo rig: intrinsics, baseline, the Q matrix, depth ↔ disparity. (Not yet implemented: issue 6.)
