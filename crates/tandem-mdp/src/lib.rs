//! tandem-mdp (under construction).
