//! Dense disparity: block matching (`StereoBM`) and semi-global matching (`StereoSGBM`). (Not yet implemented: issue 6.)
