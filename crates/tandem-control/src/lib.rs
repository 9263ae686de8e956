//! tandem-control (under construction).
