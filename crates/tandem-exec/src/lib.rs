//! tandem-exec (under construction).
