//! tandem-sim (under construction).
