//! Linear triangulation and reprojection to 3D. (Not yet implemented: issue 6.)
