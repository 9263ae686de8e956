//! The adaptive planner's flags, shared by `tandem run` and `tandem ros exec`: parsed, checked
//! and turned into the planner (`tandem_exec::belief::AdaptivePlanner`: a belief over the six
//! user profiles, QMDP or another [`Choice`], value-of-information questions) in one place.

use anyhow::Result;
use std::path::PathBuf;
use tandem_exec::belief::{AdaptConfig, AdaptivePlanner, AskPolicy, Choice, UserBelief, UserFile};
use tandem_exec::calibrate::person::PersonOutcomes;

/// Flags of the adaptive planner (`tandem run`, `tandem ros exec`).
#[derive(clap::Args)]
pub struct AdaptArgs {
    /// Learn the user instead of being told: the planner starts from the uniform prior (or the
    /// --user-file's posterior) over the six profiles and updates it after every action; --user
    /// is then only the simulated person. The belief carries over from episode to episode.
    #[arg(long)]
    pub adapt: bool,
    /// How the adaptive planner acts on its belief: qmdp, kg or kg:W (QMDP plus W times the
    /// knowledge gradient of the motion's observation), thompson, top or top:H.
    #[arg(long, default_value = "qmdp", value_parser = Choice::parse)]
    pub choice: Choice,
    /// What the adaptive robot reads people's reactions with: `none` (the hand-set domain model
    /// and remark rates), `embedded` (the shoe package's reaction table, learned from a labelled
    /// population study) or a FILE of `tandem calibrate --reactions`.
    #[arg(long, default_value = "none")]
    pub reactions: String,
    /// Never ask the person about their preferences. By default the adaptive robot asks how fast
    /// it should move and whether it should say what it does when the answer is worth more than
    /// the bother (value of information against the cost of a question;
    /// `tandem_exec::belief::AdaptivePlanner::question`).
    #[arg(long)]
    pub no_ask: bool,
    /// The visits to come with this person that a question's value is counted for, besides this
    /// one (the belief is kept between visits; default 19, the visits over which the memory keeps
    /// an answer's worth: Σ_j 0.95^j; fewer makes the robot ask less).
    // A negative count is taken as the value (and refused by `check`, naming the flag), not
    // as an unknown flag.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub visits_to_come: Option<f64>,
    /// Plan for this person with outcome probabilities calibrated by their own observed
    /// transitions (a Dirichlet posterior centred on each profile's model, κ = 2, pooled over
    /// the memory facts: `tandem_exec::calibrate::person`), kept in the --user-file between runs
    /// (which records them either way) and gathered over --episodes.
    #[arg(long)]
    pub learn_outcomes: bool,
    /// The robot's memory of this person (implies --adapt): read at the start if it exists (a
    /// new person starts from the uniform prior), rewritten atomically after every episode.
    #[arg(long)]
    pub user_file: Option<PathBuf>,
}

impl AdaptArgs {
    /// Whether the planner learns the person (`--adapt`, or a `--user-file` to remember them in).
    pub fn enabled(&self) -> bool {
        self.adapt || self.user_file.is_some()
    }

    /// Refuses the adaptive planner's flags without it, and a `--visits-to-come` that is not a
    /// number of visits or has no questions to count for (a flag silently ignored is an error).
    pub fn check(&self) -> Result<()> {
        let adapt = self.enabled();
        if !adapt && self.choice != Choice::Qmdp {
            anyhow::bail!(
                "--choice {} is how the adaptive planner acts on its belief: add --adapt (or --user-file)",
                self.choice.name()
            );
        }
        if !adapt && self.learn_outcomes {
            anyhow::bail!(
                "--learn-outcomes is the adaptive planner's: add --adapt (or --user-file)"
            );
        }
        if let Some(v) = self.visits_to_come {
            if !(v.is_finite() && v >= 0.0) {
                anyhow::bail!("--visits-to-come {v}: not a number of visits (>= 0)");
            }
            if !adapt || self.no_ask {
                anyhow::bail!(
                    "--visits-to-come is the asking adaptive planner's: add --adapt (or --user-file), without --no-ask"
                );
            }
        }
        if !adapt && self.no_ask {
            anyhow::bail!("--no-ask is the adaptive planner's: add --adapt (or --user-file)");
        }
        if !adapt && self.reactions != "none" {
            anyhow::bail!(
                "--reactions is read by the adaptive planner only: add --adapt (or --user-file)"
            );
        }
        Ok(())
    }

    /// The planner's settings: the `--choice`, the `--reactions` table (read here, the file
    /// named when it is bad) and the questions' policy (none with `--no-ask`; the value of an
    /// answer counted over `--visits-to-come`).
    pub fn config(&self, max_input_bytes: u64) -> Result<AdaptConfig> {
        Ok(AdaptConfig {
            choice: self.choice,
            reactions: crate::calibrate::load_reactions(
                &self.reactions,
                max_input_bytes,
                self.choice,
            )?,
            ask: (!self.no_ask)
                .then(|| AskPolicy::default().with_visits_to_come(self.visits_to_come)),
            ..AdaptConfig::default()
        })
    }

    /// With `--learn-outcomes` and transitions seen: re-solves the profiles with the outcome
    /// probabilities calibrated by this person's (`tandem_exec::calibrate::person`, prior
    /// strength `DEFAULT_PRIOR_STRENGTH`).
    pub fn recalibrate_for_person(
        &self,
        planner: &mut AdaptivePlanner,
        person: &PersonOutcomes,
    ) -> Result<()> {
        if self.learn_outcomes && person.total() > 0 {
            planner.recalibrate(Some(
                &person.calibration(tandem_exec::calibrate::DEFAULT_PRIOR_STRENGTH)?,
            ))?;
        }
        Ok(())
    }

    /// The planner at the start of a visit: from the user file's posterior (a new person: the
    /// uniform `prior`), calibrated by the person's transitions (`--learn-outcomes`), and for a
    /// known person the memory faded a little toward the prior (a new visit).
    pub fn planner(
        &self,
        cfg: AdaptConfig,
        user_file: Option<&UserFile>,
        person: &PersonOutcomes,
        prior: &UserBelief,
        seed: u64,
    ) -> Result<AdaptivePlanner> {
        let start = match user_file {
            Some(f) => f.belief().map_err(anyhow::Error::msg)?,
            None => *prior,
        };
        let mut a = AdaptivePlanner::new(start, cfg, seed)?;
        self.recalibrate_for_person(&mut a, person)?;
        if user_file.is_some() {
            // A new visit of a known person: the memory fades a little toward the prior.
            a.new_episode(prior, seed);
        }
        Ok(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(learn_outcomes: bool) -> AdaptArgs {
        AdaptArgs {
            adapt: true,
            choice: Choice::Qmdp,
            reactions: "none".into(),
            no_ask: true,
            visits_to_come: None,
            learn_outcomes,
            user_file: None,
        }
    }

    #[test]
    fn learn_outcomes_replans_with_the_persons_calibration_and_only_with_it() {
        // One transition seen three times (a cell of a user file written by `tandem run`).
        let person: PersonOutcomes = serde_json::from_str(
            r#"{"cells": [{"action": "grasp_shoe quick", "speed": "quick", "pre": [],
                "post": ["(shoe-grasped)"], "count": 3}]}"#,
        )
        .unwrap();
        let prior = UserBelief::uniform();
        let actions = |a: &AdaptArgs, p: &PersonOutcomes| {
            let cfg = a.config(1 << 20).unwrap();
            let planner = a.planner(cfg, None, p, &prior, 1).unwrap();
            planner.task().actions.len()
        };
        let hand_set = actions(&args(false), &person);
        // The calibrated task splits the observed action by its pre-state: more ground actions.
        let calibrated = actions(&args(true), &person);
        assert!(calibrated > hand_set, "{calibrated} vs {hand_set}");
        // Nothing seen yet: nothing to calibrate by, the hand-set models.
        assert_eq!(actions(&args(true), &PersonOutcomes::default()), hand_set);
    }
}
