//! Sparse stereo matching of given left-image points along rectified rows. (Not yet implemented: issue 6.)
