//! Time-of-flight localizer by Harris corners and spatial relations, and its camera simulator.
//! (Not yet implemented: issue 7.)
