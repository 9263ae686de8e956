//! The user model: the planner's belief of the user's preferences (speed alpha, verbosity beta),
//! as in Canal et al. (ICRA 2018), where each action's reward is
//! R_i = R_d - P_alpha [alpha_i != alpha_u] - P_beta [beta_i != beta_u].
//!
//! The model selects which PPDDL problem of the shoe-fitting domain is solved (the problem's
//! `:init` holds `(user-speed ?s)` and, for an informative user, `(user-informative)`).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Speed of a motion: the domain's `speed` constants and the duration factor of each
/// (`tandem-motion`'s [`Speed`](tandem_motion::Speed): slow 1.5, medium 1.0, quick 0.7).
pub use tandem_motion::Speed;

/// A user profile: preferred speed and whether they like to be told what happens.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct UserModel {
    /// Preferred speed alpha_u.
    pub speed: Speed,
    /// Verbosity beta_u: true for an informative user.
    pub informative: bool,
}

impl Default for UserModel {
    /// The default user of `tandem run`: medium speed, informative.
    fn default() -> Self {
        UserModel {
            speed: Speed::Medium,
            informative: true,
        }
    }
}

impl UserModel {
    /// All six profiles.
    pub fn all() -> Vec<UserModel> {
        Speed::ALL
            .iter()
            .flat_map(|&speed| [true, false].map(|informative| UserModel { speed, informative }))
            .collect()
    }

    /// The verbosity word used in file names: `informative` or `non-informative`.
    pub fn verbosity_name(&self) -> &'static str {
        if self.informative {
            "informative"
        } else {
            "non-informative"
        }
    }
}

impl fmt::Display for UserModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},{}", self.speed, self.verbosity_name())
    }
}

/// Error parsing a user profile.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "bad user profile {input:?}: {why} (expected SPEED,VERBOSITY with SPEED in slow|medium|quick and VERBOSITY in informative|non-informative, e.g. slow,informative)"
)]
pub struct UserParseError {
    /// The text given.
    pub input: String,
    /// What is wrong.
    pub why: String,
}

impl FromStr for UserModel {
    type Err = UserParseError;

    /// Parses `slow,informative`, `quick,non-informative`, ... (case-insensitive; either order;
    /// a missing part takes the default: medium, informative).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |why: String| UserParseError {
            input: s.to_string(),
            why,
        };
        let mut m = UserModel::default();
        let (mut got_speed, mut got_verb) = (false, false);
        for part in s.split(',').map(|p| p.trim().to_ascii_lowercase()) {
            if part.is_empty() {
                return Err(err("empty part".into()));
            }
            if let Some(sp) = Speed::from_name(&part) {
                if got_speed {
                    return Err(err("speed given twice".into()));
                }
                m.speed = sp;
                got_speed = true;
            } else if part == "informative" || part == "non-informative" || part == "noninformative"
            {
                if got_verb {
                    return Err(err("verbosity given twice".into()));
                }
                m.informative = part == "informative";
                got_verb = true;
            } else {
                return Err(err(format!("unknown word {part:?}")));
            }
        }
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_profiles_and_rejects_junk() {
        let m: UserModel = "slow,informative".parse().unwrap();
        assert_eq!(m.speed, Speed::Slow);
        assert!(m.informative);
        let m: UserModel = "Non-Informative, QUICK".parse().unwrap();
        assert_eq!(m.speed, Speed::Quick);
        assert!(!m.informative);
        assert_eq!(m.to_string(), "quick,non-informative");
        assert!("fast".parse::<UserModel>().is_err());
        assert!("slow,slow".parse::<UserModel>().is_err());
        assert!("slow,,informative".parse::<UserModel>().is_err());
        assert_eq!(UserModel::all().len(), 6);
    }
}
