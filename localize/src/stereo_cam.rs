//! Stereo-camera localizer: LK-tracked Harris corners, stereo landmarks, LM pose. (Not yet implemented.)
