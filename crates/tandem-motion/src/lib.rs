//! tandem-motion (under construction).
