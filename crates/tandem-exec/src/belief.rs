//! Learning the user: a belief over the six user profiles (speed alpha_u, verbosity beta_u of
//! Canal et al., ICRA 2018), updated from the user's reactions, and a planner that acts on it.
//!
//! **The belief** is a posterior b(u) over the profiles u in {slow, medium, quick} x {informative,
//! non-informative}. After every action it is updated by Bayes' rule, b'(u) ∝ b(u) L(o | u), with
//! the likelihood L of what the robot observed:
//!
//! - **Outcome of a motion**: the probability the domain's outcome model of profile u gives the
//!   observed successor's observable facts, L = Σ_{s' ~ o} P_u(s' | s, a), i.e. the model's own
//!   statement that a motion faster than the user likes ends with the foot withdrawn (0.4 instead of
//!   0.1 for `approach_foot`), a slower one with the foot moving about (fatigue), and so on. A
//!   successor profile u did not predict gets `floor` (the model is not the world).
//!   This factor is tempered (raised to `outcome_temper` ≤ 1): the hand-set probabilities are
//!   modelling choices, not measurements (`tandem calibrate` estimates them from experience).
//! - **What the user said** (the speech recognizer's output, [`tandem_sim::UserRemark`]): after an
//!   inform, "you don't need to tell me" has likelihood `remark_own` for a non-informative user and
//!   `remark_stray` for an informative one; after a motion started without an inform, "what are you
//!   doing?" has `remark_own` for an informative user and `remark_stray` otherwise. During a
//!   motion at speed s near the person (approach, insertion, release), "too fast!" has likelihood
//!   `too_fast[k]` for a profile that likes a speed k steps slower than s (k = 0 for the others),
//!   and "you can go a bit faster" `go_faster[k]` for one that likes a speed k steps faster.
//!   Silence is evidence too: 1 − `too_fast[k]`. The defaults are close to the rates of the
//!   simulated population (measured over 108 episodes of robots told the wrong speed: "too fast!"
//!   in 18–35 % of the motions near the foot one step too fast, 72 % of those two steps too fast,
//!   0–20 % of the others; "go faster" in 14–19 % one step too slow, 23 % two steps, under 3 %
//!   otherwise). Far from the foot the remarks say little, so they are not used there.
//!
//! **Learned reactions** ([`AdaptConfig::reactions`], opt-in: `--reactions embedded|FILE`): where the reaction table of
//! [`crate::reactions`] (fitted on a labelled population study) has a row for the motion and
//! whether it was announced, the motion's observation (the observable facts after it and the speed
//! remarks heard with it, jointly) is scored by the table instead, L = P(o | a, announced,
//! u)^`table_temper`, and the two factors above (domain outcome, speed remarks) are not used for
//! it; the verbosity remarks below are used either way.
//!
//! **Answers to preference questions** ([`AdaptConfig::ask`], on by default; `--no-ask` turns it
//! off): the robot may ask "how fast would you like me to move?" or "shall I tell you what I am
//! going to do?" ([`Question`]); the answer is a [`UserRemark`] heard like any other. Its
//! likelihood is the robot's model of stated preferences: "as you like" with `answer_vague` for
//! every profile, otherwise the true preference with `answer_true` and the rest spread evenly
//! (P(say k | u) = (1 − v)·(t if k = α_u else (1 − t)/2) for speed). When to ask is
//! [`AdaptivePlanner::question`]: value of information against the question's cost.
//!
//! Every factor is raised to `temper` (1: plain Bayes); probabilities are kept above `min_prob`
//! so that no profile is ever ruled out for good (a user's preferences may change with fatigue).
//!
//! **Acting on it** ([`Choice`]):
//! - [`Choice::MostProbable`]: plan for the most probable profile, switching only when another one is
//!   `hysteresis` times more probable than the one in use (no flip-flopping between near-ties);
//! - [`Choice::Qmdp`]: the action maximising the expected Q-value under the belief,
//!   argmax_a Σ_u b(u) Q_u(s, a) (Littman, Cassandra & Kaelbling, ICML 1995), with each Q_u from the
//!   solved MDP of profile u; it trades the penalties of the profiles against each other but never
//!   acts to gather information;
//! - [`Choice::Thompson`]: posterior sampling (Thompson 1933; Strens, ICML 2000): after every motion
//!   a profile is drawn from the belief and its policy is followed, which explores in proportion to
//!   the remaining doubt (a medium user is told apart from a quick one only by running medium and
//!   hearing no "go faster"); once the most probable profile holds `confident` of the mass, the
//!   robot acts for it;
//! - [`Choice::Knowledge`]: QMDP plus `weight` times the knowledge gradient of each motion
//!   (Ryzhov, Powell & Frazier, Operations Research 2012: an online-learning policy that adds to the
//!   immediate value the expected improvement of the decision from what the action reveals,
//!   weighted by the decisions still to come), computed from the reaction table's predictive
//!   distribution of the motion's observation; it runs a speed whose reactions tell the remaining
//!   candidates apart while the belief is uncertain, and becomes QMDP as it concentrates.
//!
//! All six policies are solved once (value iteration over the reachable states, well under a
//! millisecond each); a belief update plus the next choice costs microseconds (`cargo bench
//! --bench belief`).
//!
//! **Memory** ([`UserFile`]): the posterior is kept between visits in a small versioned JSON file;
//! between episodes it is pulled back toward the prior by `forget` (b ← (1 − f) b + f prior), so a
//! changed preference is found again.

use crate::outcome::Successor;
use crate::planner::PlannerError;
use crate::reactions::{ReactionIndex, TableEvidence, observation_key};
use crate::symbolic::FactMap;
use crate::user::{Speed, UserModel};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::Arc;
use tandem_mdp::Policy;
use tandem_ppddl::{State, Task};
use tandem_sim::{Question, UserRemark};

/// Number of user profiles.
pub const N_PROFILES: usize = 6;

/// The profiles in belief order, the order of [`UserModel::all`] (slow, medium, quick;
/// informative first), without an allocation per call.
pub const PROFILES: [UserModel; N_PROFILES] = {
    const fn p(speed: Speed, informative: bool) -> UserModel {
        UserModel { speed, informative }
    }
    [
        p(Speed::Slow, true),
        p(Speed::Slow, false),
        p(Speed::Medium, true),
        p(Speed::Medium, false),
        p(Speed::Quick, true),
        p(Speed::Quick, false),
    ]
};

/// The profiles in belief order ([`PROFILES`]).
pub fn profiles() -> [UserModel; N_PROFILES] {
    PROFILES
}

/// Index of a profile in [`PROFILES`].
pub fn profile_index(m: UserModel) -> usize {
    2 * m.speed.index() + usize::from(!m.informative)
}

/// The observation model of the belief update (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReactionModel {
    /// Likelihood of a successor the profile's model did not predict.
    pub floor: f64,
    /// Probability of the remark a user of the matching kind makes (annoyed after an inform,
    /// confused by an unannounced motion).
    pub remark_own: f64,
    /// Probability of the same remark from the other kind of user.
    pub remark_stray: f64,
    /// "Too fast!" during a motion near the person: its probability for a user who likes a speed
    /// 0 (or faster), 1 or 2 steps slower than the motion's.
    pub too_fast: [f64; 3],
    /// "You can go a bit faster" during a motion near the person: its probability for a user who
    /// likes a speed 0 (or slower), 1 or 2 steps faster than the motion's.
    pub go_faster: [f64; 3],
    /// Exponent applied to the domain-outcome factor.
    pub outcome_temper: f64,
    /// Exponent applied to the learned reaction table's factor ([`AdaptConfig::reactions`]).
    #[serde(default = "default_table_temper")]
    pub table_temper: f64,
    /// Exponent applied to every likelihood factor (1: plain Bayes; < 1: tempered).
    pub temper: f64,
    /// Lower bound of every profile's probability after an update.
    pub min_prob: f64,
    /// The robot's model of a person's answer to a preference question ([`Question`]): the
    /// probability that it says nothing ("as you like"), for every profile.
    #[serde(default = "default_answer_vague")]
    pub answer_vague: f64,
    /// The robot's model of a non-vague answer: the probability that it states the person's true
    /// preference; the rest is spread evenly over the other speeds (or the other verbosity).
    #[serde(default = "default_answer_true")]
    pub answer_true: f64,
}

fn default_table_temper() -> f64 {
    DEFAULT_TABLE_TEMPER
}

fn default_answer_vague() -> f64 {
    0.15
}

fn default_answer_true() -> f64 {
    0.8
}

/// Default exponent of the reaction table's factor: 1, plain Bayes (the table's observation is
/// joint, so a startle and the remark said with it are not counted twice). An exponent of 0.7
/// (a development build with that constant, no flag) did no better in `experiment adapt`.
pub const DEFAULT_TABLE_TEMPER: f64 = 1.0;

impl Default for ReactionModel {
    /// floor 0.02, remarks 0.5 / 0.05, "too fast" 0.08 / 0.25 / 0.6, "go faster" 0.02 / 0.17 /
    /// 0.23, outcome temper 0.5, table temper [`DEFAULT_TABLE_TEMPER`], temper 1, min_prob 1e-4;
    /// answers vague 0.15, true 0.8 (less sure of people's words than the simulated population
    /// warrants: 0.1 and 0.9 there).
    fn default() -> Self {
        ReactionModel {
            floor: 0.02,
            remark_own: 0.5,
            remark_stray: 0.05,
            too_fast: [0.08, 0.25, 0.6],
            go_faster: [0.02, 0.17, 0.23],
            outcome_temper: 0.5,
            table_temper: DEFAULT_TABLE_TEMPER,
            temper: 1.0,
            min_prob: 1e-4,
            answer_vague: default_answer_vague(),
            answer_true: default_answer_true(),
        }
    }
}

/// A posterior over the six profiles (sums to 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UserBelief {
    /// Probability of each profile, in [`profiles`] order.
    pub p: [f64; N_PROFILES],
}

impl UserBelief {
    /// The uniform prior (a new person: the population prior).
    pub fn uniform() -> UserBelief {
        UserBelief {
            p: [1.0 / N_PROFILES as f64; N_PROFILES],
        }
    }

    /// A prior that puts `weight` on `told` and spreads the rest evenly (what the robot was told,
    /// held with some doubt).
    pub fn told(told: UserModel, weight: f64) -> UserBelief {
        let w = weight.clamp(0.0, 1.0);
        let rest = (1.0 - w) / (N_PROFILES - 1) as f64;
        let mut p = [rest; N_PROFILES];
        p[profile_index(told)] = w;
        UserBelief { p }
    }

    /// Checks that the probabilities are finite, non-negative and sum to 1 (within 1e-6).
    pub fn validate(&self) -> Result<(), String> {
        if self.p.iter().any(|x| !x.is_finite() || *x < 0.0) {
            return Err(format!(
                "probabilities must be finite and >= 0, got {:?}",
                self.p
            ));
        }
        let s: f64 = self.p.iter().sum();
        if (s - 1.0).abs() > 1e-6 {
            return Err(format!("probabilities must sum to 1, they sum to {s}"));
        }
        Ok(())
    }

    /// The most probable profile and its probability (the first on ties).
    pub fn top(&self) -> (UserModel, f64) {
        let mut k = 0;
        for i in 1..N_PROFILES {
            if self.p[i] > self.p[k] {
                k = i;
            }
        }
        (profiles()[k], self.p[k])
    }

    /// Marginal probability of each speed (slow, medium, quick).
    pub fn speed_marginal(&self) -> [f64; 3] {
        std::array::from_fn(|s| self.p[2 * s] + self.p[2 * s + 1])
    }

    /// Marginal probability that the user is informative.
    pub fn informative_marginal(&self) -> f64 {
        (0..3).map(|s| self.p[2 * s]).sum()
    }

    /// Shannon entropy, bits.
    pub fn entropy_bits(&self) -> f64 {
        -self
            .p
            .iter()
            .filter(|&&x| x > 0.0)
            .map(|x| x * x.log2())
            .sum::<f64>()
    }

    /// Bayes' rule with a likelihood per profile (tempered, floored at `model.min_prob`).
    pub fn update(&mut self, lik: &[f64; N_PROFILES], model: &ReactionModel) {
        let mut post = [0.0; N_PROFILES];
        for i in 0..N_PROFILES {
            let l = lik[i].max(1e-300);
            // x^1 = x exactly: the power is skipped at plain Bayes (the question check runs this
            // hundreds of times per state).
            post[i] = self.p[i]
                * if model.temper == 1.0 {
                    l
                } else {
                    l.powf(model.temper)
                };
        }
        let s: f64 = post.iter().sum();
        if !(s.is_finite() && s > 0.0) {
            return;
        }
        for x in post.iter_mut() {
            *x = (*x / s).max(model.min_prob);
        }
        let s: f64 = post.iter().sum();
        for (x, y) in self.p.iter_mut().zip(post) {
            *x = y / s;
        }
    }

    /// Pulls the belief toward `prior`: b ← (1 − f) b + f prior (between visits).
    pub fn forget(&mut self, prior: &UserBelief, f: f64) {
        let f = f.clamp(0.0, 1.0);
        for (x, y) in self.p.iter_mut().zip(prior.p) {
            *x = (1.0 - f) * *x + f * y;
        }
    }

    /// `slow,informative 0.71, medium,informative 0.12, ...`, most probable first (top `n`).
    pub fn describe(&self, n: usize) -> String {
        let mut idx: Vec<usize> = (0..N_PROFILES).collect();
        idx.sort_by(|&a, &b| self.p[b].total_cmp(&self.p[a]));
        idx.iter()
            .take(n)
            .map(|&i| format!("{} {:.2}", profiles()[i], self.p[i]))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// How the planner acts on the belief (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Choice {
    /// Plan for the most probable profile; switch when another is `hysteresis` times likelier.
    MostProbable {
        /// Ratio another profile's probability must exceed the current one's by (≥ 1).
        hysteresis: f64,
    },
    /// argmax_a Σ_u b(u) Q_u(s, a).
    Qmdp,
    /// The knowledge gradient (Ryzhov, Powell & Frazier, *Operations Research* 60(1), 2012):
    /// argmax_a Σ_u b(u) Q_u(s, a) + `weight` · KG(a), where KG(a) = E_o[V(b_o)] − V(b) is how much
    /// a motion's observation o (its predictive distribution from the reaction table) is expected
    /// to sharpen the belief, V(b) the probability of the most probable speed plus that of the
    /// most probable verbosity; `weight` is what knowing the person is worth (the penalties saved
    /// over the motions still to come).
    Knowledge {
        /// Reward units per unit of KG (≥ 0; 0 is QMDP).
        weight: f64,
    },
    /// Follow the policy of a profile drawn from the belief after every motion, until the most
    /// probable profile has probability `confident`; then act for it.
    Thompson {
        /// Probability of the top profile above which sampling stops (in (0, 1]; 1: never).
        confident: f64,
    },
}

impl Choice {
    /// Parses `top` (hysteresis 2), `top:H`, `qmdp`, `kg` (weight [`DEFAULT_KG_WEIGHT`]), `kg:W`,
    /// `thompson` (confident 0.9), `thompson:C`.
    pub fn parse(s: &str) -> Result<Choice, String> {
        let l = s.trim().to_ascii_lowercase();
        let unknown = || {
            format!(
                "unknown choice {s:?}: expected qmdp, kg, kg:W (W >= 0), top, top:H (H >= 1), thompson or thompson:C (0 < C <= 1)"
            )
        };
        match l.as_str() {
            "qmdp" => Ok(Choice::Qmdp),
            "kg" => Ok(Choice::Knowledge {
                weight: DEFAULT_KG_WEIGHT,
            }),
            "thompson" => Ok(Choice::Thompson { confident: 0.9 }),
            "top" => Ok(Choice::MostProbable { hysteresis: 2.0 }),
            _ => {
                let (kind, x) = l.split_once(':').ok_or_else(unknown)?;
                let v = x.parse::<f64>().ok().filter(|v| v.is_finite());
                match (kind, v) {
                    ("top", Some(h)) if h >= 1.0 => Ok(Choice::MostProbable { hysteresis: h }),
                    ("top", _) => Err(format!(
                        "bad hysteresis {x:?} in {s:?}: expected a number >= 1, e.g. top:2"
                    )),
                    ("kg", Some(w)) if w >= 0.0 => Ok(Choice::Knowledge { weight: w }),
                    ("kg", _) => Err(format!(
                        "bad weight {x:?} in {s:?}: expected a number >= 0, e.g. kg:{DEFAULT_KG_WEIGHT}"
                    )),
                    ("thompson", Some(c)) if c > 0.0 && c <= 1.0 => {
                        Ok(Choice::Thompson { confident: c })
                    }
                    ("thompson", _) => Err(format!(
                        "bad confidence {x:?} in {s:?}: expected a number in (0, 1], e.g. thompson:0.9"
                    )),
                    _ => Err(unknown()),
                }
            }
        }
    }

    /// `top:H`, `qmdp` or `thompson:C`.
    pub fn name(&self) -> String {
        match self {
            Choice::MostProbable { hysteresis } => format!("top:{hysteresis}"),
            Choice::Qmdp => "qmdp".into(),
            Choice::Knowledge { weight } => format!("kg:{weight}"),
            Choice::Thompson { confident } => format!("thompson:{confident}"),
        }
    }
}

/// Default weight of [`Choice::Knowledge`], in reward units per unit of knowledge gradient.
pub const DEFAULT_KG_WEIGHT: f64 = 20.0;

/// When the robot asks the person about their preferences (see [`AdaptivePlanner::question`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AskPolicy {
    /// Cost of asking, reward units: the time a question takes (the shoe domain's R_d of one
    /// action, 1).
    pub time_cost: f64,
    /// Added cost for a person who does not want to be talked to (the shoe domain's P_β of an
    /// unwanted inform, 2), weighted by the belief that the person is non-informative.
    pub unwanted_cost: f64,
    /// Each question is asked at most this many times per episode.
    pub max_per_episode: u32,
    /// Visits to come the robot counts with this person (it keeps the belief between visits,
    /// so knowing the person is worth something again at each): the value of a question is the
    /// episode's regret reduction times 1 + `future_visits`, and up to that many answers (one
    /// per visit) are looked ahead (`--visits-to-come`). `None` (the default): the horizon of
    /// the config's own memory, [`memory_horizon`] of [`AdaptConfig::forget`] (19 at
    /// [`DEFAULT_FORGET`]); see [`AskPolicy::visits_to_come`].
    #[serde(default)]
    pub future_visits: Option<f64>,
}

/// Default of [`AdaptConfig::forget`]: between visits the belief is pulled 5 % of the way back
/// to the prior (a person's preferences may change).
pub const DEFAULT_FORGET: f64 = 0.05;

/// Most visits [`memory_horizon`] counts (a memory that never fades: about three years of daily
/// visits).
pub const MAX_MEMORY_HORIZON: f64 = 1000.0;

/// The visits to come over which what the robot learns now keeps its worth, when the belief is
/// pulled a share `forget` back to the prior between visits ([`UserBelief::forget`]) and the
/// person is visited indefinitely: what is known at visit 0 is held with weight (1 − f)^j at
/// visit j, so the visits to come count Σ_{j ≥ 1} (1 − f)^j = (1 − f)/f (19 at f = 0.05; at
/// most [`MAX_MEMORY_HORIZON`]; 0 at f ≥ 1). The robot is not told the last visit: a care robot
/// that dresses a resident does not know which visit will be the last one.
pub fn memory_horizon(forget: f64) -> f64 {
    if forget.is_nan() || forget >= 1.0 {
        return 0.0;
    }
    if forget <= 0.0 {
        return MAX_MEMORY_HORIZON;
    }
    // 1/f − 1 rather than (1 − f)/f: exactly 19 at f = 0.05.
    (1.0 / forget - 1.0).min(MAX_MEMORY_HORIZON)
}

impl AskPolicy {
    /// This policy with [`AskPolicy::future_visits`] set to `visits` when given.
    pub fn with_visits_to_come(self, visits: Option<f64>) -> Self {
        AskPolicy {
            future_visits: visits.or(self.future_visits),
            ..self
        }
    }

    /// The visits to come a question's value counts for a memory that forgets `forget` between
    /// visits: [`AskPolicy::future_visits`] when set, else [`memory_horizon`]`(forget)`; never
    /// below 0.
    pub fn visits_to_come(&self, forget: f64) -> f64 {
        self.future_visits
            .unwrap_or_else(|| memory_horizon(forget))
            .max(0.0)
    }
}

impl Default for AskPolicy {
    /// Time cost 1, unwanted cost 2, at most 2 times per question and episode, the visits to
    /// come of the config's memory (`None`: [`memory_horizon`] of [`AdaptConfig::forget`], 19 at
    /// [`DEFAULT_FORGET`]).
    fn default() -> Self {
        AskPolicy {
            time_cost: 1.0,
            unwanted_cost: 2.0,
            max_per_episode: 2,
            future_visits: None,
        }
    }
}

fn default_ask() -> Option<AskPolicy> {
    Some(AskPolicy::default())
}

/// Settings of user adaptation.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AdaptConfig {
    /// How the belief is acted on.
    pub choice: Choice,
    /// The observation model.
    pub model: ReactionModel,
    /// Between episodes, the belief is pulled this far toward the prior.
    pub forget: f64,
    /// The learned reaction table ([`crate::reactions`]) the belief reads motions with; `None`:
    /// the hand-set domain model and remark rates of [`ReactionModel`] for every motion.
    #[serde(skip)]
    pub reactions: Option<Arc<ReactionIndex>>,
    /// Whether and when the robot asks the person about their preferences; `None`: never
    /// (absent from a serialized config: the default, questions on).
    #[serde(default = "default_ask")]
    pub ask: Option<AskPolicy>,
}

impl PartialEq for AdaptConfig {
    fn eq(&self, o: &AdaptConfig) -> bool {
        self.choice == o.choice
            && self.model == o.model
            && self.forget == o.forget
            && self.ask == o.ask
            && match (&self.reactions, &o.reactions) {
                (None, None) => true,
                (Some(a), Some(b)) => Arc::ptr_eq(a, b),
                _ => false,
            }
    }
}

impl Default for AdaptConfig {
    /// QMDP, the default reaction model, forget 0.05, no reaction table (the hand-set model: the
    /// embedded table, [`embedded_reactions`], is opt-in until it does better; see the README),
    /// preference questions on ([`AskPolicy::default`]).
    fn default() -> Self {
        AdaptConfig {
            choice: Choice::Qmdp,
            model: ReactionModel::default(),
            forget: DEFAULT_FORGET,
            reactions: None,
            ask: Some(AskPolicy::default()),
        }
    }
}

/// The embedded reaction table, indexed once (`None` only if it does not load, which a test rules
/// out).
pub fn embedded_reactions() -> Option<Arc<ReactionIndex>> {
    static EMBEDDED: std::sync::OnceLock<Option<Arc<ReactionIndex>>> = std::sync::OnceLock::new();
    EMBEDDED
        .get_or_init(|| {
            crate::reactions::embedded()
                .ok()
                .map(|t| Arc::new(ReactionIndex::new(&t)))
        })
        .clone()
}

/// What the robot learned from one action: the evidence and the belief after it.
#[derive(Clone, Debug, PartialEq)]
pub struct BeliefNote {
    /// The belief after the update.
    pub belief: UserBelief,
    /// Why it changed (the evidence, in words); empty when nothing was learned.
    pub why: Vec<String>,
    /// The profile the planner now acts for (the acting policy).
    pub acting: UserModel,
}

/// What happened in one action, as the robot perceived it (no ground truth).
#[derive(Clone, Copy, Debug)]
pub struct Evidence<'a> {
    /// The ground action executed.
    pub action: usize,
    /// The state it was executed in.
    pub before: &'a State,
    /// The observed successor.
    pub after: &'a State,
    /// Whether it was a motion.
    pub motion: bool,
    /// Whether it was an inform.
    pub inform: bool,
    /// The motion's speed.
    pub speed: Option<Speed>,
    /// Whether the motion ran near the person (approach, insertion, release).
    pub near_user: bool,
    /// What the user said during and right after it.
    pub heard: &'a [UserRemark],
}

/// Errors building the adaptive planner.
#[derive(Debug, thiserror::Error)]
pub enum BeliefError {
    /// A profile's task did not load or solve.
    #[error(transparent)]
    Planner(#[from] PlannerError),
    /// A calibrated profile's task did not build or solve.
    #[error(transparent)]
    Calibration(#[from] crate::calibrate::CalibrationError),
    /// The six tasks do not share facts and actions (the user model must enter only through the
    /// rewards and probabilities).
    #[error("the profiles' tasks differ in {0}: the belief needs one state space")]
    Mismatch(&'static str),
}

/// Six solved profiles and a belief over them: the planner of an adaptive executive.
#[derive(Debug)]
pub struct AdaptivePlanner {
    policies: Vec<Policy>,
    facts: FactMap,
    belief: UserBelief,
    acting: usize,
    cfg: AdaptConfig,
    rng: SmallRng,
    /// Q_u(s, a) per state: (action, Q of each profile).
    q_cache: HashMap<State, Vec<(usize, [f64; N_PROFILES])>>,
    /// An announced motion: in this state, this action runs (until the next motion).
    promised: Option<(State, usize)>,
    /// Questions asked in this episode, per [`Question`] (in [`Question::ALL`] order).
    asked: [u32; Question::ALL.len()],
    /// R[u][w] = V_u(s) − V_u^{π_w}(s) per state: the regret of following profile w's policy
    /// when the person is u ([`AdaptivePlanner::question`]).
    regret_cache: HashMap<State, [[f64; N_PROFILES]; N_PROFILES]>,
}

impl AdaptivePlanner {
    /// Solves the six embedded profiles and starts from `prior`; `seed` drives posterior sampling.
    pub fn new(prior: UserBelief, cfg: AdaptConfig, seed: u64) -> Result<Self, BeliefError> {
        let policies = profiles()
            .iter()
            .map(|&m| crate::planner::solve(m))
            .collect::<Result<Vec<_>, _>>()?;
        Self::from_policies(policies, prior, cfg, seed)
    }

    /// From six solved policies in [`profiles`] order (they must share facts and actions).
    pub fn from_policies(
        policies: Vec<Policy>,
        prior: UserBelief,
        cfg: AdaptConfig,
        seed: u64,
    ) -> Result<Self, BeliefError> {
        check_aligned(&policies)?;
        let t0 = policies[0].task();
        let facts =
            FactMap::new(t0, &crate::task::TaskPackage::embedded()).map_err(PlannerError::from)?;
        let mut me = AdaptivePlanner {
            policies,
            facts,
            belief: prior,
            acting: 0,
            cfg,
            rng: SmallRng::seed_from_u64(seed ^ 0xbe11_ef00_u64),
            q_cache: HashMap::new(),
            promised: None,
            asked: [0; Question::ALL.len()],
            regret_cache: HashMap::new(),
        };
        me.acting = me.pick_acting(None);
        if me.cfg.ask.is_some() {
            me.fill_all_regret();
        }
        Ok(me)
    }

    /// Re-solves the six profiles with the outcome probabilities of `cal` (e.g. one person's
    /// calibration, [`crate::calibrate::person`]; `None`: the hand-set models) and keeps the
    /// belief. Between episodes: the Q-values and regret matrices are recomputed.
    pub fn recalibrate(
        &mut self,
        cal: Option<&crate::calibrate::Calibration>,
    ) -> Result<(), BeliefError> {
        let policies = profiles()
            .iter()
            .map(|&m| crate::calibrate::solve_with(m, cal))
            .collect::<Result<Vec<_>, _>>()?;
        check_aligned(&policies)?;
        self.policies = policies;
        self.q_cache.clear();
        self.regret_cache.clear();
        self.promised = None;
        if self.cfg.ask.is_some() {
            self.fill_all_regret();
        }
        Ok(())
    }

    /// The current belief.
    pub fn belief(&self) -> &UserBelief {
        &self.belief
    }

    /// The profile whose policy the planner follows (and whose model predicts outcomes); under
    /// QMDP the most probable profile, whose model predicts while the mixture chooses.
    pub fn acting(&self) -> UserModel {
        profiles()[self.acting]
    }

    /// The settings.
    pub fn config(&self) -> &AdaptConfig {
        &self.cfg
    }

    /// The task of the acting profile (predictions and the log use it).
    pub fn task(&self) -> &Task {
        self.policies[self.acting].task()
    }

    /// Starts a new episode (a new visit): forgets toward `prior` and re-picks the acting profile.
    pub fn new_episode(&mut self, prior: &UserBelief, seed: u64) {
        self.belief.forget(prior, self.cfg.forget);
        self.rng = SmallRng::seed_from_u64(seed ^ 0xbe11_ef00_u64);
        self.acting = self.pick_acting(None);
        self.asked = [0; Question::ALL.len()];
        self.promised = None;
    }

    fn pick_acting(&mut self, current: Option<usize>) -> usize {
        let b = &self.belief.p;
        let top = profile_index(self.belief.top().0);
        match self.cfg.choice {
            Choice::Thompson { confident } if self.belief.p[top] >= confident => top,
            Choice::Thompson { .. } => {
                let u: f64 = self.rng.random();
                let mut acc = 0.0;
                for (i, &x) in b.iter().enumerate() {
                    acc += x;
                    if u < acc {
                        return i;
                    }
                }
                N_PROFILES - 1
            }
            Choice::MostProbable { hysteresis } => match current {
                Some(c) if b[top] <= hysteresis * b[c] => c,
                _ => top,
            },
            Choice::Qmdp | Choice::Knowledge { .. } => top,
        }
    }

    /// Q_u(s, a) for every applicable action and profile (cached per state): the expected reward
    /// of the outcome plus the profile's value of the successor (the goal's terminal reward at a
    /// goal).
    fn q_row(&mut self, s: &State) -> &[(usize, [f64; N_PROFILES])] {
        if !self.q_cache.contains_key(s) {
            let applicable: Vec<usize> = self.policies[0].task().applicable(s).collect();
            let mut row = Vec::with_capacity(applicable.len());
            for a in applicable {
                let mut q = [0.0; N_PROFILES];
                for (u, pol) in self.policies.iter_mut().enumerate() {
                    let outcomes: Vec<(f64, State, f64)> = pol.task().actions[a]
                        .outcomes
                        .iter()
                        .filter(|o| o.prob > 0.0)
                        .map(|o| {
                            let (next, r) = o.apply(s);
                            (o.prob, next, r)
                        })
                        .collect();
                    let mut total = 0.0;
                    for (prob, next, r) in outcomes {
                        let v = if pol.task().is_goal(&next) {
                            pol.task().goal_reward
                        } else {
                            pol.value(&next).unwrap_or(f64::NEG_INFINITY)
                        };
                        total += prob * (r + v);
                    }
                    q[u] = total;
                }
                row.push((a, q));
            }
            self.q_cache.insert(s.clone(), row);
        }
        &self.q_cache[s]
    }

    /// Promises that action `a` runs in state `s` (an inform announced it): until the next motion,
    /// [`AdaptivePlanner::best_action`] answers `a` in `s`, whatever the belief learns meanwhile
    /// (the user's reply to the inform must not change the motion that was announced).
    pub fn promise(&mut self, s: State, a: usize) {
        self.promised = Some((s, a));
    }

    /// The action to take in `s` under the belief (see [`Choice`]); `None` at a goal or a state
    /// without an action. A promised action ([`AdaptivePlanner::promise`]) comes first.
    pub fn best_action(&mut self, s: &State) -> Option<usize> {
        if let Some((ps, a)) = &self.promised
            && ps == s
        {
            return Some(*a);
        }
        match self.cfg.choice {
            Choice::Qmdp | Choice::Knowledge { .. } => {
                if self.policies[0].task().is_goal(s) {
                    return None;
                }
                let b = self.belief.p;
                let weight = match self.cfg.choice {
                    Choice::Knowledge { weight } => weight,
                    _ => 0.0,
                };
                let announced = self.facts.memory(s).informed;
                let row: Vec<(usize, f64)> = self
                    .q_row(s)
                    .iter()
                    .map(|(a, q)| (*a, q.iter().zip(b).map(|(q, b)| q * b).sum::<f64>()))
                    .collect();
                row.into_iter()
                    .map(|(a, v)| {
                        if weight > 0.0 {
                            (a, v + weight * self.knowledge_gradient(a, announced))
                        } else {
                            (a, v)
                        }
                    })
                    .filter(|(_, v)| v.is_finite())
                    .fold(None, |best: Option<(usize, f64)>, (a, v)| match best {
                        Some((_, bv)) if bv >= v - 1e-9 => best,
                        _ => Some((a, v)),
                    })
                    .map(|(a, _)| a)
            }
            _ => self.policies[self.acting].best_action(s),
        }
    }

    /// KG(a) of [`Choice::Knowledge`]: the expected gain in V(b) (the most probable speed's plus
    /// the most probable verbosity's probability) from the observation after action `a`, by the
    /// reaction table's predictive distribution Σ_u b(u) P(o | a, u); 0 for an action the table
    /// has no row for.
    pub fn knowledge_gradient(&self, a: usize, announced: bool) -> f64 {
        let Some(idx) = &self.cfg.reactions else {
            return 0.0;
        };
        let name = &self.policies[0].task().actions[a].name;
        let Some(row) = idx.row(name, announced) else {
            return 0.0;
        };
        let value = |b: &[f64; N_PROFILES]| {
            let sp: [f64; 3] = std::array::from_fn(|k| b[2 * k] + b[2 * k + 1]);
            let inf: f64 = (0..3).map(|k| b[2 * k]).sum();
            sp.iter().fold(0.0f64, |m, &x| m.max(x)) + inf.max(1.0 - inf)
        };
        let b = self.belief.p;
        // The exponent the update applies (the table's, then every factor's: see `learn`).
        let t = self.cfg.model.table_temper * self.cfg.model.temper;
        let mut expected = 0.0;
        for l in &row {
            let pred: f64 = (0..N_PROFILES).map(|u| b[u] * l[u]).sum();
            let post: [f64; N_PROFILES] = std::array::from_fn(|u| b[u] * l[u].max(1e-12).powf(t));
            let z: f64 = post.iter().sum();
            if pred > 0.0 && z > 0.0 {
                expected += pred * value(&post.map(|x| x / z));
            }
        }
        (expected - value(&b)).max(0.0)
    }

    /// The likelihood of the evidence under each profile (see the module doc), and why, in words.
    pub fn likelihood(&self, ev: &Evidence<'_>) -> ([f64; N_PROFILES], Vec<String>) {
        let m = &self.cfg.model;
        let mut lik = [1.0; N_PROFILES];
        let mut why = Vec::new();
        let name = &self.policies[0].task().actions[ev.action].name;
        let announced = self.facts.memory(ev.before).informed;
        // The learned table reads a motion's outcome and speed remarks together (module
        // [`crate::reactions`]); where it has no row, the hand-set model below judges.
        let mut table_judged = false;
        if ev.motion
            && let Some(idx) = &self.cfg.reactions
        {
            let task = self.policies[0].task();
            let remarks: Vec<&str> = ev.heard.iter().map(|r| r.name()).collect();
            let key = observation_key(&self.facts.observable_facts(task, ev.after), &remarks);
            match idx.likelihood(name, announced, &key) {
                TableEvidence::NoRow => {}
                TableEvidence::Unseen => table_judged = true,
                TableEvidence::Likelihood(l) => {
                    table_judged = true;
                    let (lo, hi) = l
                        .iter()
                        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
                    if hi > 1.2 * lo {
                        let best: Vec<String> = (0..N_PROFILES)
                            .filter(|&u| l[u] >= hi - 1e-12)
                            .map(|u| profiles()[u].to_string())
                            .collect();
                        why.push(format!(
                            "after {name}{} people who are {} see \"{key}\" most often ({hi:.2} against {lo:.2}, learned reactions)",
                            if announced { " (announced)" } else { "" },
                            best.join(" or ")
                        ));
                    }
                    for u in 0..N_PROFILES {
                        lik[u] *= l[u].max(1e-12).powf(m.table_temper);
                    }
                }
            }
        }
        if ev.motion && !table_judged {
            let mut l = [0.0; N_PROFILES];
            for (u, pol) in self.policies.iter().enumerate() {
                let succ: Vec<Successor> =
                    crate::outcome::successors(pol.task(), ev.action, ev.before);
                let p: f64 = succ
                    .iter()
                    .filter(|x| self.facts.same_observables(&x.state, ev.after))
                    .map(|x| x.prob)
                    .sum();
                l[u] = if p > 0.0 { p } else { m.floor }.powf(m.outcome_temper);
            }
            let (lo, hi) = l
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
            if hi > lo + 1e-12 {
                let best = (0..N_PROFILES).filter(|&u| l[u] >= hi - 1e-12);
                let speeds: Vec<String> = {
                    let mut v: Vec<String> =
                        best.map(|u| profiles()[u].speed.to_string()).collect();
                    v.dedup();
                    v
                };
                why.push(format!(
                    "the outcome of {name} is likeliest ({hi:.2} against {lo:.2}) for a user who likes {}",
                    speeds.join(" or ")
                ));
            }
            for u in 0..N_PROFILES {
                lik[u] *= l[u];
            }
        }
        let remark = |r: UserRemark| ev.heard.contains(&r);
        if let Some(sp) = ev.speed.filter(|_| ev.motion && !table_judged) {
            let rank = Speed::index;
            let r = rank(sp);
            // `steps(liked)`: how many speed steps the motion is off in the remark's direction.
            let mut speed_cue =
                |heard: bool, probs: [f64; 3], steps: &dyn Fn(usize) -> usize, what: String| {
                    // Nobody likes it slower than slow (or faster than quick): no evidence.
                    if profiles().iter().all(|p| steps(rank(p.speed)) == 0) {
                        return;
                    }
                    for (u, p) in profiles().iter().enumerate() {
                        let q = probs[steps(rank(p.speed)).min(2)];
                        lik[u] *= if heard { q } else { 1.0 - q };
                    }
                    if heard {
                        why.push(what);
                    }
                };
            if ev.near_user {
                speed_cue(
                    remark(UserRemark::TooFast),
                    m.too_fast,
                    &|liked| r.saturating_sub(liked),
                    format!(
                        "heard \"too fast!\" during {name}: a user who likes it slower than {sp}"
                    ),
                );
                speed_cue(
                    remark(UserRemark::GoFaster),
                    m.go_faster,
                    &|liked| liked.saturating_sub(r),
                    format!(
                        "heard \"you can go a bit faster\" during {name}: a user who likes it faster than {sp}"
                    ),
                );
            }
        }
        let mut verbosity = |own_informative: bool, heard: bool, what: &str| {
            let (own, other) = if heard {
                (m.remark_own, m.remark_stray)
            } else {
                (1.0 - m.remark_own, 1.0 - m.remark_stray)
            };
            for (u, p) in profiles().iter().enumerate() {
                lik[u] *= if p.informative == own_informative {
                    own
                } else {
                    other
                };
            }
            if heard {
                why.push(what.to_string());
            }
        };
        let unannounced_motion = ev.motion && !announced;
        if ev.inform {
            verbosity(
                false,
                remark(UserRemark::NoNeedToTell),
                "heard \"you don't need to tell me every time\" after an inform: a non-informative user",
            );
        }
        if unannounced_motion {
            verbosity(
                true,
                remark(UserRemark::WhatAreYouDoing),
                "heard \"what are you doing?\" when an unannounced motion started: an informative user",
            );
        }
        // An answer to a preference question that came after the robot stopped listening for it.
        for &r in ev.heard {
            if let Some(l) = self.answer_likelihood(r) {
                for u in 0..N_PROFILES {
                    lik[u] *= l[u];
                }
                why.push(format!(
                    "heard \"{}\" (a late answer): {}",
                    r.text(),
                    answer_meaning(r)
                ));
            }
        }
        (lik, why)
    }

    /// V_u^{π_w} on every state reachable from `roots` under profile `w`'s policy: the expected
    /// reward (the goal's terminal reward included, as in [`AdaptivePlanner::best_action`]'s
    /// Q-values) of following w's policy when the person is profile `u`, by iterative policy
    /// evaluation over those states under u's outcome model (Gauss-Seidel to 1e-9, at most
    /// 10 000 sweeps, at most 10 000 states beyond the roots). Where w's policy has no action, u's own optimal
    /// value is used. Returns the states (the roots first, in order) and their values.
    fn cross_values(&mut self, u: usize, w: usize, roots: &[State]) -> (Vec<State>, Vec<f64>) {
        const MAX_STATES: usize = 10_000;
        let mut index: HashMap<State, usize> = HashMap::new();
        let mut states: Vec<State> = Vec::new();
        for r in roots {
            if !index.contains_key(r) {
                index.insert(r.clone(), states.len());
                states.push(r.clone());
            }
        }
        // Per state: a fixed value, or transitions (prob, reward, next index or goal value).
        enum Node {
            Fixed(f64),
            Act(Vec<(f64, f64, Result<usize, f64>)>),
        }
        let mut nodes: Vec<Node> = Vec::new();
        let cap = states.len() + MAX_STATES;
        let mut i = 0;
        while i < states.len() && states.len() <= cap {
            let x = states[i].clone();
            i += 1;
            let task_u = self.policies[u].task();
            if task_u.is_goal(&x) {
                nodes.push(Node::Fixed(task_u.goal_reward));
                continue;
            }
            let Some(a) = self.policies[w].best_action(&x) else {
                let v = self.policies[u].value(&x).unwrap_or(f64::NEG_INFINITY);
                nodes.push(Node::Fixed(v));
                continue;
            };
            let task_u = self.policies[u].task();
            let mut tr = Vec::new();
            for o in task_u.actions[a].outcomes.iter().filter(|o| o.prob > 0.0) {
                let (next, r) = o.apply(&x);
                let to = if task_u.is_goal(&next) {
                    Err(task_u.goal_reward)
                } else {
                    let n = states.len();
                    Ok(*index.entry(next.clone()).or_insert_with(|| {
                        states.push(next);
                        n
                    }))
                };
                tr.push((o.prob, r, to));
            }
            nodes.push(Node::Act(tr));
        }
        // Beyond the state cap: u's own values for the rest (never in the shoe domain).
        if nodes.len() < states.len() {
            tracing::warn!(
                "question values: {} states beyond the roots' {MAX_STATES} evaluated; the rest take profile {u}'s own values",
                states.len() - nodes.len()
            );
        }
        while nodes.len() < states.len() {
            let v = self.policies[u]
                .value(&states[nodes.len()])
                .unwrap_or(f64::NEG_INFINITY);
            nodes.push(Node::Fixed(v));
        }
        let mut v = vec![0.0f64; nodes.len()];
        for _ in 0..10_000 {
            let mut delta = 0.0f64;
            for k in 0..nodes.len() {
                let nv = match &nodes[k] {
                    Node::Fixed(x) => *x,
                    Node::Act(tr) => tr
                        .iter()
                        .map(|&(p, r, to)| p * (r + to.map_or_else(|g| g, |j| v[j])))
                        .sum(),
                };
                delta = delta.max((nv - v[k]).abs());
                v[k] = nv;
            }
            if delta < 1e-9 {
                break;
            }
        }
        (states, v)
    }

    /// Fills the regret cache ([`AdaptivePlanner::regret`]) for `roots` and every state their
    /// policies reach: 36 policy evaluations in all, so that no question check pays for a state
    /// the solved profiles know.
    fn fill_regret(&mut self, roots: &[State]) {
        let mut vals: Vec<Vec<HashMap<State, f64>>> = Vec::with_capacity(N_PROFILES);
        for u in 0..N_PROFILES {
            let mut row = Vec::with_capacity(N_PROFILES);
            for w in 0..N_PROFILES {
                let (st, v) = self.cross_values(u, w, roots);
                row.push(st.into_iter().zip(v).collect::<HashMap<State, f64>>());
            }
            vals.push(row);
        }
        for s in roots {
            let mut r = [[0.0; N_PROFILES]; N_PROFILES];
            for (u, row) in r.iter_mut().enumerate() {
                let own = vals[u][u][s];
                for (w, x) in row.iter_mut().enumerate() {
                    *x = if w == u {
                        0.0
                    } else {
                        (own - vals[u][w][s]).max(0.0)
                    };
                }
            }
            self.regret_cache.insert(s.clone(), r);
        }
    }

    /// [`AdaptivePlanner::fill_regret`] for every state of the solved profiles' reachable spaces.
    fn fill_all_regret(&mut self) {
        let mut roots: Vec<State> = Vec::new();
        let mut seen: std::collections::HashSet<State> = std::collections::HashSet::new();
        for p in &self.policies {
            let st = p.store();
            for id in 0..st.len() as u32 {
                let x = st.state(id);
                if seen.insert(x.clone()) {
                    roots.push(x);
                }
            }
        }
        self.fill_regret(&roots);
    }

    /// The regret matrix R[u][w] = V_u^{π_u}(s) − V_u^{π_w}(s) ≥ 0 at `s` (cached per state;
    /// the states the solved profiles reach are filled when the planner is built with
    /// questions on).
    fn regret(&mut self, s: &State) -> [[f64; N_PROFILES]; N_PROFILES] {
        if let Some(r) = self.regret_cache.get(s) {
            return *r;
        }
        self.fill_regret(std::slice::from_ref(s));
        self.regret_cache[s]
    }

    /// P(answer | u) under the robot's answer model ([`ReactionModel::answer_vague`],
    /// [`ReactionModel::answer_true`]); `None` for a remark that is not an answer.
    pub fn answer_likelihood(&self, answer: UserRemark) -> Option<[f64; N_PROFILES]> {
        let m = &self.cfg.model;
        let (v, t) = (m.answer_vague, m.answer_true);
        let speed = |k: usize| -> [f64; N_PROFILES] {
            std::array::from_fn(|u| {
                (1.0 - v)
                    * if PROFILES[u].speed.index() == k {
                        t
                    } else {
                        (1.0 - t) / 2.0
                    }
            })
        };
        let verbosity = |informative: bool| -> [f64; N_PROFILES] {
            std::array::from_fn(|u| {
                (1.0 - v)
                    * if PROFILES[u].informative == informative {
                        t
                    } else {
                        1.0 - t
                    }
            })
        };
        if let Some(k) = answer.answered_speed() {
            Some(speed(k))
        } else if let Some(inf) = answer.answered_informative() {
            Some(verbosity(inf))
        } else if answer == UserRemark::AnswerAsYouLike {
            Some([v; N_PROFILES])
        } else {
            None
        }
    }

    /// The answers `q` can get.
    fn answers(q: Question) -> &'static [UserRemark] {
        match q {
            Question::Speed => &[
                UserRemark::AnswerSlow,
                UserRemark::AnswerMedium,
                UserRemark::AnswerQuick,
                UserRemark::AnswerAsYouLike,
            ],
            Question::Verbosity => &[
                UserRemark::AnswerTellMe,
                UserRemark::AnswerDontTell,
                UserRemark::AnswerAsYouLike,
            ],
        }
    }

    /// The value of asking `q` in `s` and its cost per answer (both in reward units; see
    /// [`AdaptivePlanner::question`]): the best, over k = 1 ..= min(⌈1 + future visits⌉, 6), of
    /// the value of k answers (this one and one at each of the next k − 1 visits) less the costs
    /// of the k − 1 later ones, so that asking pays when `value > cost`.
    pub fn question_value(&mut self, q: Question, s: &State) -> (f64, f64) {
        let Some(ask) = self.cfg.ask else {
            return (0.0, f64::INFINITY);
        };
        let r = self.regret(s);
        let b = self.belief.p;
        let liks: Vec<[f64; N_PROFILES]> = Self::answers(q)
            .iter()
            .filter_map(|&a| self.answer_likelihood(a))
            .collect();
        let cost = ask.time_cost + ask.unwanted_cost * (1.0 - self.belief.informative_marginal());
        if liks.is_empty() {
            return (0.0, cost);
        }
        let mut lookahead = AnswerLookahead::new(self.belief, &liks, self.cfg.model, &r);
        let now = lookahead.committed(&b);
        let visits = 1.0 + ask.visits_to_come(self.cfg.forget);
        let k_max = (visits.ceil() as usize).clamp(1, MAX_LOOKAHEAD_ANSWERS);
        let mut after = vec![now; k_max + 1];
        // Visit j (0 = this one) profits from min(j + 1, k) answers, and the answer asked at
        // visit j costs there; a fractional last visit counts (gains and cost) by its fraction.
        // Visits from k − 1 on all profit from k answers: summed in closed form, so any number of
        // visits costs k_max terms.
        let weight = |j: usize| (visits - j as f64).clamp(0.0, 1.0);
        let later_costs = |k: usize| -> f64 { (1..k).map(|j| weight(j) * cost).sum() };
        let mut best = 0.0f64;
        for k in 1..=k_max {
            // No gain exceeds `now` (the value of perfect information), so k or more answers are
            // worth at most Σ_j weight(j)·now = visits·now less the costs of the k − 1 later
            // ones: once that cannot beat the best so far, the larger k are skipped (exactly the
            // same maximum; a negative cost would make more answers cheaper: never pruned).
            if k > 1 && cost >= 0.0 && visits * now - later_costs(k) <= best {
                break;
            }
            after[k] = lookahead.after(k);
            let gain = |k: usize| (now - after[k]).max(0.0);
            let early: f64 = (0..k - 1).map(|j| weight(j) * gain(j + 1)).sum();
            let late = (visits - (k - 1) as f64).max(0.0) * gain(k);
            best = best.max(early + late - later_costs(k));
        }
        // The expected regrets of the k weighed (the pruned larger k are left out).
        after.truncate(lookahead.weighed() + 1);
        tracing::trace!(?after, ?r, ?b, "lookahead");
        (best, cost)
    }

    /// The preference question to ask before acting in `s`, if any: the one whose value of
    /// information exceeds its cost by most (Howard, "Information value theory", IEEE Trans.
    /// Systems Science and Cybernetics 2(1), 1966). The value of asking q is the expected
    /// reduction of the regret of committing to the best single profile for the rest of the
    /// episode, min_w Σ_u b(u) R[u][w] − E_answer[min_w Σ_u b'(u) R[u][w]], counted for this
    /// visit and [`AskPolicy::future_visits`] more (the belief is kept between visits), with
    /// R[u][w] = V_u(s) − V_u^{π_w}(s) from policy evaluation of each profile's policy under each
    /// profile's model, and b' the posterior after the answer under the robot's answer model.
    /// Where one answer cannot change the decision but several would (a firm but wrong belief:
    /// the myopic value is then 0), the value of k answers, one at this visit and one at each of
    /// the next k − 1, less their k costs, is weighed too (a semi-myopic, "blinkered" value of
    /// information: Tolpin & Shimony, "Semimyopic measurement selection for optimization under
    /// uncertainty", IEEE Trans. SMC-B 42(2), 2012; answers are exchangeable given the profile,
    /// so the expectation runs over answer counts, k ≤ 1 + future visits and ≤ 6; the floor
    /// `min_prob` is applied once to k answers' product, where the belief applies it after each,
    /// so the value of k ≥ 2 answers is approximate there). It ignores
    /// what the motions' reactions will still teach (so it values a question somewhat high) and
    /// takes a later visit to start where this one does. The cost is [`AskPolicy::time_cost`] plus
    /// [`AskPolicy::unwanted_cost`] times the belief that the person is non-informative. Never
    /// between an inform and the motion it announced, never at a goal, at most
    /// [`AskPolicy::max_per_episode`] times per question; `None` without [`AdaptConfig::ask`].
    pub fn question(&mut self, s: &State) -> Option<Question> {
        let ask = self.cfg.ask?;
        if self.promised.is_some() || self.policies[0].task().is_goal(s) {
            return None;
        }
        let mut best: Option<(Question, f64)> = None;
        for q in Question::ALL {
            if self.asked[q as usize] >= ask.max_per_episode {
                continue;
            }
            let (value, cost) = self.question_value(q, s);
            tracing::debug!(
                question = q.name(),
                value_net_of_later_answers = value,
                cost,
                "value of a question"
            );
            let net = value - cost;
            if net > 0.0 && best.is_none_or(|(_, b)| net > b) {
                best = Some((q, net));
            }
        }
        best.map(|(q, _)| q)
    }

    /// Updates the belief with the answers heard after asking `q` (remarks that are not answers
    /// are ignored here), counts the question, and re-picks the acting profile.
    pub fn learn_answer(&mut self, q: Question, heard: &[UserRemark]) -> BeliefNote {
        let k = q as usize;
        self.asked[k] = self.asked[k].saturating_add(1);
        let mut why = Vec::new();
        let mut lik = [1.0; N_PROFILES];
        for &r in heard {
            let Some(l) = self.answer_likelihood(r) else {
                continue;
            };
            for u in 0..N_PROFILES {
                lik[u] *= l[u];
            }
            why.push(format!(
                "asked about {}, heard \"{}\": {}",
                q.name(),
                r.text(),
                answer_meaning(r)
            ));
            if r != UserRemark::AnswerAsYouLike {
                // Asked again, a person repeats what they said: no second question this episode.
                self.asked[k] = u32::MAX;
            }
        }
        if why.is_empty() {
            why.push(format!("asked about {}, heard no answer", q.name()));
        } else {
            let model = self.cfg.model;
            self.belief.update(&lik, &model);
        }
        if !matches!(self.cfg.choice, Choice::Thompson { .. }) {
            self.acting = self.pick_acting(Some(self.acting));
        }
        BeliefNote {
            belief: self.belief,
            why,
            acting: self.acting(),
        }
    }

    /// Updates the belief with one action's evidence and re-picks the acting profile.
    pub fn learn(&mut self, ev: &Evidence<'_>) -> BeliefNote {
        let (lik, why) = self.likelihood(ev);
        let model = self.cfg.model;
        self.belief.update(&lik, &model);
        // Posterior sampling draws anew after motions only; a promise holds until a motion ran.
        if ev.motion {
            self.promised = None;
        }
        if ev.motion || !matches!(self.cfg.choice, Choice::Thompson { .. }) {
            self.acting = self.pick_acting(Some(self.acting));
        }
        BeliefNote {
            belief: self.belief,
            why,
            acting: self.acting(),
        }
    }
}

/// At most this many answers are looked ahead in [`AdaptivePlanner::question_value`].
const MAX_LOOKAHEAD_ANSWERS: usize = 6;

/// Calls `f` with every vector of `kinds` non-negative counts summing to `k`.
fn for_each_count(kinds: usize, k: usize, f: &mut dyn FnMut(&[usize])) {
    fn rec(n: &mut Vec<usize>, i: usize, left: usize, f: &mut dyn FnMut(&[usize])) {
        if i + 1 == n.len() {
            n[i] = left;
            f(n);
            return;
        }
        for c in 0..=left {
            n[i] = c;
            rec(n, i + 1, left - c, f);
        }
    }
    if kinds > 0 {
        rec(&mut vec![0; kinds], 0, k, f);
    }
}

/// The expected regret of committing to the best single profile after k answers to one question
/// ([`AdaptivePlanner::question_value`]): E_n[min_w Σ_u b'_n(u) R[u][w]] over the answer counts
/// n (answers are exchangeable given the profile), b'_n the posterior after one update with the
/// counts' likelihood.
///
/// An answer with the same likelihood for every profile ("as you like") teaches nothing: among k
/// answers, j such ones only scale the posterior by v^j, which the normalisation removes. So with
/// v the summed likelihood of those answers and n the counts of the others (|n| = m), the
/// expectation is Σ_{m ≤ k} k!/(k − m)! · v^{k−m} · S_m, with S_m = Σ_{|n| = m} Z(n) C(n) / Π_a n_a!,
/// Z(n) = Σ_u b(u) Π_a P(a | u)^{n_a} the predictive weight and C(n) the committed regret at the
/// posterior after n. S_m does not depend on k, so k = 1 ..= K costs the count vectors of the
/// telling answers up to K once.
struct AnswerLookahead<'a> {
    belief: UserBelief,
    model: ReactionModel,
    regret: &'a [[f64; N_PROFILES]; N_PROFILES],
    /// Summed likelihood of the answers that tell no profile apart.
    flat: f64,
    /// pw[a][u][n] = P(a | u)^n for the telling answers, n ≤ [`MAX_LOOKAHEAD_ANSWERS`].
    pw: Vec<[[f64; MAX_LOOKAHEAD_ANSWERS + 1]; N_PROFILES]>,
    /// S_0, S_1, ... as far as computed.
    s: Vec<f64>,
}

impl<'a> AnswerLookahead<'a> {
    fn new(
        belief: UserBelief,
        liks: &[[f64; N_PROFILES]],
        model: ReactionModel,
        regret: &'a [[f64; N_PROFILES]; N_PROFILES],
    ) -> Self {
        let flat = |l: &[f64; N_PROFILES]| l.iter().all(|&x| x == l[0]);
        AnswerLookahead {
            belief,
            model,
            regret,
            flat: liks.iter().filter(|l| flat(l)).map(|l| l[0]).sum(),
            pw: liks
                .iter()
                .filter(|l| !flat(l))
                .map(|l| std::array::from_fn(|u| std::array::from_fn(|n| l[u].powi(n as i32))))
                .collect(),
            s: Vec::new(),
        }
    }

    /// The expected regret of committing to the best single profile under the (possibly
    /// unnormalised) weighting `m`: min_w Σ_u m(u) R[u][w].
    fn committed(&self, m: &[f64; N_PROFILES]) -> f64 {
        let r = self.regret;
        (0..N_PROFILES)
            .map(|w| (0..N_PROFILES).map(|u| m[u] * r[u][w]).sum::<f64>())
            .fold(f64::INFINITY, f64::min)
    }

    /// S_m (see the type's doc).
    fn s_m(&self, m: usize) -> f64 {
        let b = self.belief.p;
        let mut total = 0.0;
        let mut each = |n: &[usize]| {
            let mut post = [1.0; N_PROFILES];
            for (u, x) in post.iter_mut().enumerate() {
                for (a, &na) in n.iter().enumerate() {
                    *x *= self.pw[a][u][na];
                }
            }
            let z: f64 = (0..N_PROFILES).map(|u| b[u] * post[u]).sum();
            if z > 0.0 {
                let mut bel = self.belief;
                // Untempered: `update` applies the temper itself.
                bel.update(&post, &self.model);
                let inv_factorials: f64 = n
                    .iter()
                    .map(|&na| (1..=na).map(|i| 1.0 / i as f64).product::<f64>())
                    .product();
                total += z * self.committed(&bel.p) * inv_factorials;
            }
        };
        if self.pw.is_empty() {
            if m == 0 {
                each(&[]);
            }
        } else {
            for_each_count(self.pw.len(), m, &mut each);
        }
        total
    }

    /// The largest number of answers weighed so far.
    fn weighed(&self) -> usize {
        self.s.len().saturating_sub(1)
    }

    /// The expected committed regret after `k` ≤ [`MAX_LOOKAHEAD_ANSWERS`] answers.
    fn after(&mut self, k: usize) -> f64 {
        while self.s.len() <= k {
            let m = self.s.len();
            let s = self.s_m(m);
            self.s.push(s);
        }
        (0..=k)
            .map(|m| {
                let falling: f64 = (k - m + 1..=k).map(|i| i as f64).product();
                falling * self.flat.powi((k - m) as i32) * self.s[m]
            })
            .sum()
    }
}

/// k! / Π n_a! for the counts `n` summing to k (checks [`for_each_count`] in the tests).
#[cfg(test)]
fn multinomial_coefficient(n: &[usize]) -> f64 {
    let mut c = 1.0;
    let mut total = 0usize;
    for &na in n {
        for i in 1..=na {
            total += 1;
            c = c * total as f64 / i as f64;
        }
    }
    c
}

/// What an answer says, in words.
fn answer_meaning(r: UserRemark) -> String {
    if let Some(k) = r.answered_speed() {
        format!("a person who likes {}", PROFILES[2 * k].speed)
    } else {
        match r.answered_informative() {
            Some(true) => "an informative person".into(),
            Some(false) => "a non-informative person".into(),
            None => "nothing learned".into(),
        }
    }
}

/// The six policies must share facts and actions (the user model enters only through rewards
/// and probabilities), so that one observed state and one action index answer all six.
fn check_aligned(policies: &[Policy]) -> Result<(), BeliefError> {
    if policies.len() != N_PROFILES {
        return Err(BeliefError::Mismatch("number (six profiles needed)"));
    }
    let t0 = policies[0].task();
    for p in &policies[1..] {
        let t = p.task();
        if t.facts != t0.facts {
            return Err(BeliefError::Mismatch("facts"));
        }
        if t.actions.len() != t0.actions.len()
            || t.actions
                .iter()
                .zip(&t0.actions)
                .any(|(a, b)| a.name != b.name)
        {
            return Err(BeliefError::Mismatch("actions"));
        }
    }
    Ok(())
}

/// The robot's memory of one person: the posterior over their profile, kept between visits
/// (`--user-file`), written atomically.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UserFile {
    /// Always [`UserFile::FORMAT`].
    pub format: String,
    /// Format version, [`UserFile::VERSION`].
    pub version: u32,
    /// Episodes (visits) seen so far.
    pub episodes: u64,
    /// The posterior, per profile name (`slow,informative`, ...).
    pub posterior: std::collections::BTreeMap<String, f64>,
    /// The transitions observed with this person (version 2; empty in version 1 files), from
    /// which the robot calibrates its outcome models for them ([`crate::calibrate::person`],
    /// `--learn-outcomes`).
    #[serde(default)]
    pub outcomes: crate::calibrate::person::PersonOutcomes,
}

/// Errors reading a user file.
#[derive(Debug, thiserror::Error)]
pub enum UserFileError {
    /// Not JSON, or not the expected shape.
    #[error("{path}: line {line}, column {column}: not a tandem user file: {msg}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What serde said.
        msg: String,
    },
    /// The right shape but wrong content.
    #[error("{path}: {msg}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong.
        msg: String,
    },
}

impl UserFile {
    /// The `format` tag.
    pub const FORMAT: &'static str = "tandem-user";
    /// The version written now (2: with `outcomes`); versions 1 and 2 are read.
    pub const VERSION: u32 = 2;

    /// A file holding `belief` after `episodes` visits.
    pub fn new(belief: &UserBelief, episodes: u64) -> UserFile {
        UserFile {
            format: Self::FORMAT.into(),
            version: Self::VERSION,
            episodes,
            posterior: profiles()
                .iter()
                .zip(belief.p)
                .map(|(m, p)| (m.to_string(), p))
                .collect(),
            outcomes: Default::default(),
        }
    }

    /// The same with the person's observed transitions.
    pub fn with_outcomes(mut self, outcomes: crate::calibrate::person::PersonOutcomes) -> UserFile {
        self.outcomes = outcomes;
        self
    }

    /// Parses the text of a user file (`path` names it in errors); a BOM is accepted.
    pub fn parse(text: &str, path: &str) -> Result<UserFile, UserFileError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let f: UserFile = serde_json::from_str(text).map_err(|e| UserFileError::Parse {
            path: path.into(),
            line: e.line(),
            column: e.column(),
            msg: e.to_string(),
        })?;
        let invalid = |msg: String| UserFileError::Invalid {
            path: path.into(),
            msg,
        };
        if f.format != Self::FORMAT {
            return Err(invalid(format!(
                "format is {:?}, expected {:?} (not a tandem user file)",
                f.format,
                Self::FORMAT
            )));
        }
        if !(1..=Self::VERSION).contains(&f.version) {
            return Err(invalid(format!(
                "version {} is not supported (this build reads versions 1 to {})",
                f.version,
                Self::VERSION
            )));
        }
        f.belief().map_err(invalid)?;
        f.outcomes.validate().map_err(invalid)?;
        Ok(f)
    }

    /// The belief it holds (every profile named once, probabilities valid).
    pub fn belief(&self) -> Result<UserBelief, String> {
        let mut p = [0.0; N_PROFILES];
        for (name, &x) in &self.posterior {
            let m: UserModel = name.parse().map_err(|e| format!("posterior: {e}"))?;
            if m.to_string() != *name {
                return Err(format!(
                    "posterior: profile {name:?} must be written as {:?}",
                    m.to_string()
                ));
            }
            p[profile_index(m)] = x;
        }
        if self.posterior.len() != N_PROFILES {
            return Err(format!(
                "posterior: {} profiles given, all {N_PROFILES} are needed",
                self.posterior.len()
            ));
        }
        let b = UserBelief { p };
        b.validate().map_err(|e| format!("posterior: {e}"))?;
        Ok(b)
    }

    /// Pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn planner(choice: Choice, prior: UserBelief) -> AdaptivePlanner {
        let cfg = AdaptConfig {
            choice,
            ..AdaptConfig::default()
        };
        AdaptivePlanner::new(prior, cfg, 1).unwrap()
    }

    fn asking(prior: UserBelief) -> (AdaptivePlanner, State) {
        let cfg = AdaptConfig {
            ask: Some(AskPolicy::default()),
            ..AdaptConfig::default()
        };
        let ad = AdaptivePlanner::new(prior, cfg, 1).unwrap();
        let pol = crate::planner::solve(UserModel::default()).unwrap();
        let s0 = pol.store().state(pol.init_id()).clone();
        (ad, s0)
    }

    #[test]
    fn answer_counts_cover_every_sequence_once() {
        // Σ_n k!/Π n_a! Π p_a^n_a = (Σ_a p_a)^k = 1 over the count vectors of k answers.
        let p: [f64; 4] = [0.5, 0.2, 0.2, 0.1];
        for k in 1..=MAX_LOOKAHEAD_ANSWERS {
            let (mut total, mut vectors) = (0.0, 0usize);
            for_each_count(p.len(), k, &mut |n| {
                assert_eq!(n.iter().sum::<usize>(), k);
                vectors += 1;
                total += multinomial_coefficient(n)
                    * n.iter()
                        .zip(p)
                        .map(|(&c, q)| q.powi(c as i32))
                        .product::<f64>();
            });
            assert!((total - 1.0).abs() < 1e-12, "k = {k}: {total}");
            // C(k + 3, 3) vectors of four counts.
            assert_eq!(vectors, (k + 1) * (k + 2) * (k + 3) / 6);
        }
        assert_eq!(multinomial_coefficient(&[2, 1, 0]), 3.0);
    }

    #[test]
    fn a_second_answer_counts_where_one_cannot_change_the_decision() {
        // Mostly slow: one "at a normal pace" (likelihood ratio 8) leaves committing to slow
        // best, so a single answer is worth nothing; two such answers (this visit and the next)
        // would change the decision.
        let mut p = [0.0067; N_PROFILES];
        p[1] = 0.79;
        p[3] = 0.13;
        p[5] = 0.06;
        let s: f64 = p.iter().sum();
        let prior = UserBelief {
            p: p.map(|x| x / s),
        };
        let value = |future_visits: f64| {
            let cfg = AdaptConfig {
                ask: Some(AskPolicy {
                    future_visits: Some(future_visits),
                    ..AskPolicy::default()
                }),
                ..AdaptConfig::default()
            };
            let mut ad = AdaptivePlanner::new(prior, cfg, 1).unwrap();
            let pol = crate::planner::solve(UserModel::default()).unwrap();
            let s0 = pol.store().state(pol.init_id()).clone();
            ad.question_value(Question::Speed, &s0)
        };
        let (one, cost) = value(0.0);
        assert!(one.abs() < 1e-9, "one answer: {one}");
        // Answers at this visit and the next ones would, net of their costs.
        let (two, cost2) = value(1.0);
        let (many, _) = value(5.0);
        eprintln!("one {one}, two {two}, six {many}; cost {cost}");
        assert_eq!(cost, cost2);
        assert!(many > 0.0, "answers over six visits: {many}");
        // More visits to come can only make knowing worth more.
        assert!(many >= two && two >= one, "{many} vs {two} vs {one}");
    }

    #[test]
    fn a_question_is_worth_asking_only_while_the_answer_matters() {
        let (mut ad, s0) = asking(UserBelief::uniform());
        let r = ad.regret(&s0);
        for (u, row) in r.iter().enumerate() {
            assert_eq!(row[u], 0.0);
            for (w, x) in row.iter().enumerate() {
                assert!(x.is_finite() && *x >= 0.0, "R[{u}][{w}] = {x}");
            }
        }
        // The matrices filled for every state at construction are those of an evaluation rooted
        // at the state alone.
        assert!(
            ad.regret_cache.len() > 10,
            "{} states filled",
            ad.regret_cache.len()
        );
        let filled = ad.regret_cache.clone();
        for (x, rx) in filled.iter().take(8) {
            ad.regret_cache.clear();
            let alone = ad.regret(x);
            for u in 0..N_PROFILES {
                for w in 0..N_PROFILES {
                    assert!((alone[u][w] - rx[u][w]).abs() < 1e-6, "{alone:?} vs {rx:?}");
                }
            }
        }
        ad.regret_cache = filled;
        // A person served the wrong speed for a whole episode loses more than a question costs.
        assert!(r[0][4] > 3.0, "slow served quick: regret {}", r[0][4]);
        let (vs, cs) = ad.question_value(Question::Speed, &s0);
        let (vv, cv) = ad.question_value(Question::Verbosity, &s0);
        eprintln!(
            "uniform: speed {vs:.3} (cost {cs:.3}), verbosity {vv:.3} (cost {cv:.3}); R = {r:?}"
        );
        assert!(
            vs > cs,
            "under the uniform prior the speed question pays: {vs} vs {cs}"
        );
        assert_eq!(ad.question(&s0), Some(Question::Speed));
        // A sure belief: nothing left to learn, no question.
        let (mut sure, _) = asking(UserBelief::told(UserModel::default(), 0.999));
        let (v, c) = sure.question_value(Question::Speed, &s0);
        assert!(v < 0.01 && v < c, "{v} {c}");
        assert_eq!(sure.question(&s0), None);
        // The answer moves the belief toward what was said; each question at most twice.
        let note = ad.learn_answer(Question::Speed, &[UserRemark::AnswerQuick]);
        assert_eq!(
            note.belief
                .speed_marginal()
                .iter()
                .cloned()
                .fold(0.0, f64::max),
            note.belief.speed_marginal()[2]
        );
        assert!(note.belief.speed_marginal()[2] > 0.7);
        ad.learn_answer(Question::Speed, &[UserRemark::AnswerAsYouLike]);
        ad.learn_answer(Question::Verbosity, &[]);
        ad.learn_answer(Question::Verbosity, &[]);
        assert_eq!(ad.question(&s0), None, "every question asked twice");
        // A new visit: questions may be asked again, the speed question still worth it after
        // one "quickly" and a vague answer (the belief is not sure yet), less than before.
        ad.new_episode(&UserBelief::uniform(), 2);
        let (v2, c2) = ad.question_value(Question::Speed, &s0);
        assert!(v2 > c2 && v2 < vs, "{v2} vs cost {c2}, first {vs}");
        // The verbosity answer moves the verbosity marginal, not the speed's.
        let before = ad.belief().speed_marginal();
        let note = ad.learn_answer(Question::Verbosity, &[UserRemark::AnswerTellMe]);
        assert!(note.belief.informative_marginal() > 0.7);
        for (x, y) in before.iter().zip(note.belief.speed_marginal()) {
            assert!((x - y).abs() < 1e-9);
        }
        // A stated preference is not asked for again in the episode (a person repeats it).
        assert_eq!(ad.question(&s0), Some(Question::Speed));
        ad.learn_answer(Question::Speed, &[UserRemark::AnswerQuick]);
        assert_eq!(ad.question(&s0), None);
    }

    #[test]
    fn the_answer_lookahead_equals_the_sum_over_every_answer_sequence() {
        // Against brute force: every sequence of k answers, its likelihood's product, one update.
        let b = UserBelief {
            p: [0.05, 0.4, 0.2, 0.15, 0.12, 0.08],
        };
        // A regret matrix: 0 on the diagonal, uneven elsewhere.
        let r: [[f64; N_PROFILES]; N_PROFILES] = std::array::from_fn(|u| {
            std::array::from_fn(|w| {
                if u == w {
                    0.0
                } else {
                    1.0 + ((u * 7 + w * 3) % 11) as f64
                }
            })
        });
        for (vague, model) in [
            (true, ReactionModel::default()),
            (
                false,
                ReactionModel {
                    answer_vague: 0.0,
                    ..ReactionModel::default()
                },
            ),
            (
                true,
                ReactionModel {
                    temper: 0.7,
                    min_prob: 0.01,
                    ..ReactionModel::default()
                },
            ),
        ] {
            let ad_liks = |q: Question| -> Vec<[f64; N_PROFILES]> {
                let cfg = AdaptConfig {
                    model,
                    ..AdaptConfig::default()
                };
                let ad = AdaptivePlanner::new(b, cfg, 1).unwrap();
                AdaptivePlanner::answers(q)
                    .iter()
                    .filter_map(|&a| ad.answer_likelihood(a))
                    .collect()
            };
            for q in Question::ALL {
                let liks = ad_liks(q);
                let mut la = AnswerLookahead::new(b, &liks, model, &r);
                for k in 1..=4usize {
                    let mut brute = 0.0;
                    let total = liks.len().pow(k as u32);
                    for code in 0..total {
                        let mut lik = [1.0; N_PROFILES];
                        let mut c = code;
                        for _ in 0..k {
                            let a = c % liks.len();
                            c /= liks.len();
                            for u in 0..N_PROFILES {
                                lik[u] *= liks[a][u];
                            }
                        }
                        let z: f64 = (0..N_PROFILES).map(|u| b.p[u] * lik[u]).sum();
                        if z > 0.0 {
                            let mut post = b;
                            post.update(&lik, &model);
                            brute += z * la.committed(&post.p);
                        }
                    }
                    let fast = la.after(k);
                    assert!(
                        (fast - brute).abs() <= 1e-9 * brute.abs().max(1.0),
                        "{q:?} k = {k}, vague {vague}: {fast} vs {brute}"
                    );
                }
            }
        }
    }

    #[test]
    fn pruning_the_larger_lookaheads_leaves_the_value_of_a_question_as_it_is() {
        // The value without pruning: the best over every k of the same net value.
        let unpruned = |ad: &mut AdaptivePlanner, q: Question, s: &State| -> f64 {
            let ask = ad.cfg.ask.unwrap();
            let r = ad.regret(s);
            let liks: Vec<[f64; N_PROFILES]> = AdaptivePlanner::answers(q)
                .iter()
                .filter_map(|&a| ad.answer_likelihood(a))
                .collect();
            let mut la = AnswerLookahead::new(ad.belief, &liks, ad.cfg.model, &r);
            let now = la.committed(&ad.belief.p);
            let cost = ask.time_cost + ask.unwanted_cost * (1.0 - ad.belief.informative_marginal());
            let visits = 1.0 + ask.visits_to_come(ad.cfg.forget);
            let k_max = (visits.ceil() as usize).clamp(1, MAX_LOOKAHEAD_ANSWERS);
            let after: Vec<f64> = (0..=k_max)
                .map(|k| if k == 0 { now } else { la.after(k) })
                .collect();
            let weight = |j: usize| (visits - j as f64).clamp(0.0, 1.0);
            let gain = |k: usize| (now - after[k]).max(0.0);
            (1..=k_max)
                .map(|k| {
                    let early: f64 = (0..k - 1).map(|j| weight(j) * gain(j + 1)).sum();
                    let late = (visits - (k - 1) as f64).max(0.0) * gain(k);
                    let later: f64 = (1..k).map(|j| weight(j) * cost).sum();
                    early + late - later
                })
                .fold(0.0f64, f64::max)
        };
        let mut slowish = [0.0067; N_PROFILES];
        slowish[1] = 0.79;
        slowish[3] = 0.13;
        slowish[5] = 0.06;
        let z: f64 = slowish.iter().sum();
        let beliefs = [
            UserBelief::uniform(),
            UserBelief::told(UserModel::default(), 0.999),
            UserBelief::told(UserModel::default(), 0.9),
            UserBelief {
                p: slowish.map(|x| x / z),
            },
        ];
        // A firm belief (0.999, 0.9) with many visits to come is where the larger k are pruned.
        for b in beliefs {
            for visits in [0.0, 0.5, 1.0, 4.0, 19.0, 1000.0] {
                let cfg = AdaptConfig {
                    ask: Some(AskPolicy {
                        future_visits: Some(visits),
                        ..AskPolicy::default()
                    }),
                    ..AdaptConfig::default()
                };
                let mut ad = AdaptivePlanner::new(b, cfg, 1).unwrap();
                let pol = crate::planner::solve(UserModel::default()).unwrap();
                let s0 = pol.store().state(pol.init_id()).clone();
                for q in Question::ALL {
                    let (v, _) = ad.question_value(q, &s0);
                    let reference = unpruned(&mut ad, q, &s0);
                    assert_eq!(v, reference, "{q:?} at {b:?}, {visits} visits to come");
                }
            }
        }
    }

    #[test]
    fn the_memory_horizon_is_the_discounted_count_of_visits_to_come() {
        for f in [0.05f64, 0.2, 0.5, 0.9] {
            // Σ_{j ≥ 1} (1 − f)^j, summed term by term.
            let sum: f64 = (1..20_000).map(|j| (1.0f64 - f).powi(j)).sum();
            assert!((memory_horizon(f) - sum).abs() < 1e-6, "{f}: {sum}");
        }
        assert_eq!(memory_horizon(DEFAULT_FORGET), 19.0);
        assert_eq!(memory_horizon(0.0), MAX_MEMORY_HORIZON);
        assert_eq!(memory_horizon(1e-9), MAX_MEMORY_HORIZON);
        assert_eq!(memory_horizon(1.0), 0.0);
        assert_eq!(memory_horizon(f64::NAN), 0.0);
        // The default asking robot counts the default memory's horizon, and a config that forgets
        // faster a shorter one, unless it sets its own count.
        let cfg = AdaptConfig::default();
        let ask = cfg.ask.unwrap();
        assert_eq!(ask.future_visits, None);
        assert_eq!(ask.visits_to_come(cfg.forget), 19.0);
        assert_eq!(ask.visits_to_come(0.2), 4.0);
        assert_eq!(ask.with_visits_to_come(Some(1.0)).visits_to_come(0.2), 1.0);
        assert_eq!(ask.with_visits_to_come(Some(-3.0)).visits_to_come(0.2), 0.0);
        assert_eq!(ask.with_visits_to_come(None).visits_to_come(0.5), 1.0);
    }

    #[test]
    fn profile_order_matches_index() {
        assert_eq!(PROFILES.to_vec(), UserModel::all());
        for (i, m) in profiles().iter().enumerate() {
            assert_eq!(profile_index(*m), i);
        }
    }

    #[test]
    fn qmdp_with_a_certain_belief_is_that_profiles_policy() {
        // On every state the told policy visits, QMDP with all mass on the profile picks an action
        // of the same value as the profile's own policy.
        for (i, m) in profiles().iter().enumerate() {
            let mut p = [0.0; N_PROFILES];
            p[i] = 1.0;
            let mut ad = planner(Choice::Qmdp, UserBelief { p });
            let mut pol = crate::planner::solve(*m).unwrap();
            let states: Vec<State> = pol
                .policy_states()
                .unwrap()
                .into_iter()
                .map(|id| pol.store().state(id).clone())
                .collect();
            assert!(states.len() > 5);
            for s in &states {
                let a = pol.best_action(s);
                let b = ad.best_action(s);
                assert_eq!(a.is_some(), b.is_some());
                if let (Some(a), Some(b)) = (a, b) {
                    let row = ad.q_row(s).to_vec();
                    let qa = row.iter().find(|r| r.0 == a).unwrap().1[i];
                    let qb = row.iter().find(|r| r.0 == b).unwrap().1[i];
                    assert!((qa - qb).abs() < 1e-6, "{m}: {a} {qa} vs {b} {qb}");
                    // And Q of the policy's action is the state's value.
                    let v = pol.value(s).unwrap();
                    assert!((qa - v).abs() < 1e-6, "{m}: Q {qa} vs V {v}");
                }
            }
        }
    }

    #[test]
    fn a_withdrawn_part_after_a_quick_approach_points_to_slower_users() {
        let mut ad = planner(
            Choice::MostProbable { hysteresis: 1.0 },
            UserBelief::uniform(),
        );
        let task = ad.task().clone();
        let fm = FactMap::new(&task, &crate::task::TaskPackage::embedded()).unwrap();
        let a = task
            .actions
            .iter()
            .position(|a| a.name == "approach_foot quick")
            .unwrap();
        let before = fm.to_state(
            &crate::abstraction::Predicates::with(
                &crate::task::TaskPackage::embedded(),
                &["shoe-grasped"],
            ),
            &crate::symbolic::Memory {
                informed: true,
                ..Default::default()
            },
        );
        let after = fm.to_state(
            &crate::abstraction::Predicates::with(
                &crate::task::TaskPackage::embedded(),
                &["shoe-grasped", "foot-away"],
            ),
            &crate::symbolic::Memory {
                failed: true,
                ..Default::default()
            },
        );
        let ev = Evidence {
            action: a,
            before: &before,
            after: &after,
            motion: true,
            inform: false,
            speed: Some(Speed::Quick),
            near_user: true,
            heard: &[],
        };
        // Withdrawn without a word: the slower speeds gain, although a slow user would likely
        // have said "too fast!" (0.6), so medium gains most.
        let note = ad.learn(&ev);
        let sp = note.belief.speed_marginal();
        assert!(sp[0] + sp[1] > 0.7 && sp[1] > sp[2], "{sp:?}");
        assert!(!note.why.is_empty());
        // Verbosity unchanged: the motion was announced, nothing was said of it.
        assert!((note.belief.informative_marginal() - 0.5).abs() < 1e-9);
        // Withdrawn with "too fast!": both slower speeds are well ahead of quick.
        let mut ad = planner(
            Choice::MostProbable { hysteresis: 1.0 },
            UserBelief::uniform(),
        );
        let note = ad.learn(&Evidence {
            heard: &[UserRemark::TooFast],
            ..ev
        });
        let sp = note.belief.speed_marginal();
        assert!(sp[0] > 2.0 * sp[2] && sp[1] > 2.0 * sp[2], "{sp:?}");
        assert_eq!(note.why.len(), 2, "{:?}", note.why);
    }

    #[test]
    fn remarks_move_the_verbosity_belief() {
        let mut ad = planner(Choice::Thompson { confident: 0.9 }, UserBelief::uniform());
        let task = ad.task().clone();
        let fm = FactMap::new(&task, &crate::task::TaskPackage::embedded()).unwrap();
        let inform = task
            .actions
            .iter()
            .position(|a| a.name == "inform")
            .unwrap();
        let s = fm.to_state(&Default::default(), &Default::default());
        let after = fm.to_state(
            &Default::default(),
            &crate::symbolic::Memory {
                informed: true,
                ..Default::default()
            },
        );
        let ev = Evidence {
            action: inform,
            before: &s,
            after: &after,
            motion: false,
            inform: true,
            speed: None,
            near_user: false,
            heard: &[UserRemark::NoNeedToTell],
        };
        let n = ad.learn(&ev);
        assert!(n.belief.informative_marginal() < 0.15, "{:?}", n.belief);
        // Silence after an inform is weaker evidence the other way.
        let mut ad = planner(Choice::Thompson { confident: 0.9 }, UserBelief::uniform());
        let n = ad.learn(&Evidence { heard: &[], ..ev });
        let pi = n.belief.informative_marginal();
        assert!(pi > 0.5 && pi < 0.7, "{pi}");
    }

    #[test]
    fn updates_keep_a_distribution_and_forget_pulls_back() {
        let mut b = UserBelief::uniform();
        let m = ReactionModel::default();
        for _ in 0..200 {
            b.update(&[0.9, 0.1, 0.1, 0.1, 0.1, 0.1], &m);
        }
        b.validate().unwrap();
        assert!(b.p[0] > 0.99 && b.p.iter().all(|&x| x >= 0.9 * m.min_prob));
        b.forget(&UserBelief::uniform(), 0.5);
        b.validate().unwrap();
        assert!(b.p[0] < 0.6);
        // A zero or NaN likelihood never breaks it.
        b.update(&[0.0; N_PROFILES], &m);
        b.update(&[f64::NAN; N_PROFILES], &m);
        b.validate().unwrap();
    }

    #[test]
    fn user_files_round_trip_and_refuse_junk() {
        let b = UserBelief::told(UserModel::default(), 0.5);
        let f = UserFile::new(&b, 3);
        let back = UserFile::parse(&f.to_json(), "u.json").unwrap();
        assert_eq!(back, f);
        let bb = back.belief().unwrap();
        for i in 0..N_PROFILES {
            assert!((bb.p[i] - b.p[i]).abs() < 1e-12);
        }
        let e = UserFile::parse("{\"format\":\"tandem-primitives\"}", "x.json").unwrap_err();
        assert!(e.to_string().contains("x.json"), "{e}");
        let e = UserFile::parse("[1,2", "y.json").unwrap_err().to_string();
        assert!(e.contains("y.json") && e.contains("line 1"), "{e}");
        let mut g = f.clone();
        g.posterior.insert("slow,informative".into(), 2.0);
        let e = UserFile::parse(&g.to_json(), "z.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sum to"), "{e}");
        let mut g = f.clone();
        g.version = 9;
        assert!(UserFile::parse(&g.to_json(), "v.json").is_err());
        let bom = format!("\u{feff}{}", f.to_json());
        UserFile::parse(&bom, "bom.json").unwrap();
        // A version 1 file (no outcomes) still reads, as a person with no outcome memory.
        let v1 = f
            .to_json()
            .replace("\"version\": 2", "\"version\": 1")
            .replace(",\n  \"outcomes\": {\n    \"cells\": []\n  }", "");
        assert!(
            !v1.contains("outcomes") && v1.contains("\"version\": 1"),
            "{v1}"
        );
        let old = UserFile::parse(&v1, "v1.json").unwrap();
        assert_eq!(old.outcomes.total(), 0);
        // Outcomes that are not of the shoe domain are refused with the file's name.
        let mut g = f.clone();
        g.outcomes.cells.push(crate::calibrate::person::PersonCell {
            action: "fly_away quick".into(),
            speed: None,
            pre: Vec::new(),
            post: Vec::new(),
            count: 1,
        });
        let e = UserFile::parse(&g.to_json(), "o.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("o.json") && e.contains("fly_away"), "{e}");
    }

    #[test]
    fn the_knowledge_gradient_values_telling_motions_while_the_belief_is_unsure() {
        let cfg = AdaptConfig {
            choice: Choice::Knowledge {
                weight: DEFAULT_KG_WEIGHT,
            },
            reactions: embedded_reactions(),
            ..AdaptConfig::default()
        };
        assert!(cfg.reactions.is_some(), "the embedded table loads");
        let task = planner(Choice::Qmdp, UserBelief::uniform()).task().clone();
        let id = |n: &str| task.actions.iter().position(|a| a.name == n).unwrap();
        let unsure = AdaptivePlanner::new(UserBelief::uniform(), cfg.clone(), 1).unwrap();
        let medium = UserModel {
            speed: Speed::Medium,
            informative: true,
        };
        let sure = AdaptivePlanner::new(UserBelief::told(medium, 0.999), cfg, 1).unwrap();
        for speed in ["slow", "medium", "quick"] {
            let a = id(&format!("approach_foot {speed}"));
            let (u, c) = (
                unsure.knowledge_gradient(a, true),
                sure.knowledge_gradient(a, true),
            );
            // KG is an expected gain of a convex function of the belief: never negative, and it
            // vanishes as the belief becomes certain.
            assert!(u > 1e-3, "{speed}: KG {u} under the uniform belief");
            assert!(
                (0.0..1e-3).contains(&c),
                "{speed}: KG {c} under a sure belief"
            );
        }
        // A speech act has no row in the table: no information value.
        assert_eq!(unsure.knowledge_gradient(id("inform"), false), 0.0);
    }

    #[test]
    fn choices_parse() {
        assert_eq!(Choice::parse("QMDP").unwrap(), Choice::Qmdp);
        assert_eq!(
            Choice::parse("top:3").unwrap(),
            Choice::MostProbable { hysteresis: 3.0 }
        );
        assert!(Choice::parse("top:0.5").is_err());
        assert!(Choice::parse("greedy").is_err());
        assert_eq!(
            Choice::parse("thompson:0.8").unwrap(),
            Choice::Thompson { confident: 0.8 }
        );
        assert!(Choice::parse("thompson:1.5").is_err());
        for c in ["qmdp", "top:2", "thompson:0.9"] {
            assert_eq!(Choice::parse(c).unwrap().name(), c);
        }
    }
}
