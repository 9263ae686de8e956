//! The simulated user: preferences (speed, verbosity) and hazard-based reactions.
//!
//! Every reaction is a point process with a hazard rate h(t) (events per second) computed each tick
//! from the situation; an event fires when the integrated hazard since the last event of that kind
//! exceeds a unit exponential draw (`Lambda(t) = integral h >= E`, `E ~ Exp(1)`), which samples the
//! inhomogeneous Poisson process exactly at any time step: reactions do not depend on dt.
//!
//! Reactions (all rates and probabilities are fields of [`UserParams`]):
//! - **Scare** (the foot jerks away): `h = prox(d) * (scare_rate_fast * max(0, v / v_comfort - 1) +
//!   scare_rate_unannounced * [informative user, motion started without an inform])`, with
//!   `prox(d) = exp(-d / proximity_scale)`, `v` the end-effector speed, `d` the distance from the
//!   gripper or held shoe to the foot (so scares are likelier near contact).
//! - **Tiring**: fatigue (seconds) grows at rate 1 while a motion has lasted `tiring_grace` and its
//!   peak speed so far is below the user's `bored_speed`, and at `idle_tiring_rate` while the robot
//!   has been still for `idle_grace`; it drives the hazards of **fidgeting** (`fidget_rate_base +
//!   fidget_rate_per_fatigue * fatigue`, the foot moves about; ends at rate `1 / fidget_duration_mean`)
//!   and of **dropping** the foot (`drop_rate_base + drop_rate_per_fatigue * fatigue`).
//! - **Asks**: "bring the foot back" (foot withdrawn or dropped) and "hold still" are complied with
//!   with probability `comply_bring_prob` / `comply_still_prob`, after a log-normal reaction time
//!   (median `reaction_time_median`, log-std `reaction_time_log_sigma`); compliance relieves fatigue.
//!   A withdrawn or dropped foot also comes back unasked at `spontaneous_return_rate`.
//! - **Pull-off**: when the gripper lets go of a fitted shoe, the user pulls it off with probability
//!   `pull_off_prob` (`pull_off_prob_hurried` if the robot moves faster than the user's comfort speed
//!   within `hurried_distance` of the foot before it happens) after a delay uniform in `pull_off_delay`; the foot then goes away with
//!   probability `pull_off_part_away_prob`.
//!
//! The defaults are the simulated *population*, deliberately not the planner's model in
//! `tasks/shoe/domain.ppddl` (which assumes e.g. 0.8 compliance and 0.1 / 0.3 pull-offs).

use crate::error::{SimError, check_pos, check_prob, check_range};
use crate::events::{AskKind, EventKind, Question, ScareCause, UserRemark};
use crate::part::{Part, PartMode};
use rand::RngExt;
use rand::rngs::SmallRng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
/// The speed a user is comfortable with: the planner's and the primitives' `slow | medium | quick`.
pub use tandem_motion::Speed;

/// Who the simulated user is: the true preferences (which the planner's model may get wrong).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct UserProfile {
    /// Preferred speed.
    pub speed: Speed,
    /// Whether the user wants to be told before each motion.
    pub informative: bool,
}

impl Default for UserProfile {
    /// Medium speed, informative.
    fn default() -> Self {
        UserProfile {
            speed: Speed::Medium,
            informative: true,
        }
    }
}

/// The reaction parameters of the simulated user (see the module doc for the formulas).
///
/// Speed thresholds refer to the end-effector's linear speed. They are set for primitives whose
/// nominal ("medium", duration factor 1.0) peak speed near the foot is about 0.2 m/s, as the teacher's
/// demonstrations are: with duration factors 1.6 (slow) and 0.6 (quick) the peaks are about 0.13 and
/// 0.33 m/s, so each user is comfortable at their own speed, scared one step faster, bored one step
/// slower.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UserParams {
    /// Comfort speed per preference [slow, medium, quick], m/s: faster is scary near the foot.
    pub comfort_speed: [f64; 3],
    /// Bored speed per preference, m/s: a motion whose peak speed stays below it tires the user.
    pub bored_speed: [f64; 3],
    /// Scare hazard per unit of relative excess speed `v / v_comfort - 1`, 1/s, at contact.
    pub scare_rate_fast: f64,
    /// Scare hazard during an unannounced motion (informative users only), 1/s, at contact.
    pub scare_rate_unannounced: f64,
    /// Length scale of the proximity factor `exp(-d / proximity_scale)`, metres.
    pub proximity_scale: f64,
    /// Contact force the user tolerates on the foot, newtons: above it, a push hurts.
    pub push_comfort: f64,
    /// Hazard of withdrawing the foot per unit of relative excess force `f / push_comfort - 1`,
    /// 1/s (a push above comfort is felt at once, so it is large).
    pub push_scare_rate: f64,
    /// End-effector speed above which the robot counts as moving, m/s.
    pub motion_speed: f64,
    /// Stillness needed before a movement counts as a new motion (which needs a new inform), s.
    pub motion_still_time: f64,
    /// An inform covers a motion that starts within this time, s.
    pub inform_valid_for: f64,
    /// Fatigue added when a non-informative user is talked to (annoyance), s.
    pub inform_annoyance: f64,
    /// A motion tires only after it has lasted this long, s.
    pub tiring_grace: f64,
    /// Fatigue rate while the robot stands still (after `idle_grace`), s per s.
    pub idle_tiring_rate: f64,
    /// Stillness after which waiting tires, s.
    pub idle_grace: f64,
    /// Fidget hazard with no fatigue, 1/s.
    pub fidget_rate_base: f64,
    /// Fidget hazard per second of fatigue, 1/s^2.
    pub fidget_rate_per_fatigue: f64,
    /// Mean duration of a fidget episode, s.
    pub fidget_duration_mean: f64,
    /// Drop hazard with no fatigue, 1/s.
    pub drop_rate_base: f64,
    /// Drop hazard per second of fatigue, 1/s^2.
    pub drop_rate_per_fatigue: f64,
    /// Probability of complying with "bring the foot back".
    pub comply_bring_prob: f64,
    /// Probability of complying with "hold still".
    pub comply_still_prob: f64,
    /// Median reaction time to a request, s.
    pub reaction_time_median: f64,
    /// Log-standard deviation of the reaction time.
    pub reaction_time_log_sigma: f64,
    /// How long a user who complied with "hold still" holds still, s.
    pub hold_still_duration: f64,
    /// Fatigue is multiplied by this when the user complies with a request (0..1).
    pub comply_fatigue_relief: f64,
    /// Hazard of a withdrawn or dropped foot coming back unasked, 1/s.
    pub spontaneous_return_rate: f64,
    /// Probability of pulling a fitted shoe off after the release.
    pub pull_off_prob: f64,
    /// The same when the robot moved faster than the user's comfort speed within
    /// `hurried_distance` of the foot after the release.
    pub pull_off_prob_hurried: f64,
    /// Distance to the foot within which a fast retreat counts as hurried, metres.
    pub hurried_distance: f64,
    /// Delay of the pull-off after the release, uniform in [lo, hi], s.
    pub pull_off_delay: [f64; 2],
    /// Probability that the foot goes away with a pulled-off shoe.
    pub pull_off_part_away_prob: f64,
    /// Probability that a non-informative user remarks on an inform ("you don't need to tell me").
    pub remark_annoyed_prob: f64,
    /// Probability that an informative user asks "what are you doing?" when a motion starts
    /// unannounced.
    pub remark_confused_prob: f64,
    /// Probability of the same remarks from the other kind of user (a remark is a noisy cue).
    pub remark_stray_prob: f64,
    /// Probability that a user startled by a fast motion says "too fast!".
    pub remark_startled_prob: f64,
    /// Probability that a user bored by a slow motion says "you can go a bit faster".
    pub remark_bored_prob: f64,
    /// Seconds of boredom within one motion before that remark may come, s.
    pub remark_bored_after: f64,
    /// Hazard of saying "too fast" per unit of relative excess speed, at contact, 1/s.
    pub remark_uneasy_rate: f64,
    /// Probability that an answer to a preference question ([`crate::Question`]) says nothing
    /// ("as you like").
    pub answer_vague_prob: f64,
    /// Probability that a non-vague answer states the user's true preference; otherwise it names
    /// a neighbouring speed (either neighbour of medium) or the other verbosity: stated
    /// preferences are not always the ones people react by.
    pub answer_true_prob: f64,
}

impl Default for UserParams {
    /// The simulated population (differs from the planner's model on purpose):
    /// comfort speeds 0.16 / 0.26 / 0.50 m/s, bored below 0 / 0.15 / 0.26 m/s; scare rates 4 /s
    /// (fast, per unit excess) and 0.6 /s (unannounced) at contact with a 12 cm proximity scale;
    /// a push above 20 N makes the foot withdraw at 20 /s per unit excess;
    /// fidget 0.01 /s + 0.02 /s^2 * fatigue for 3 s on average; drop 0.002 /s + 0.005 /s^2 * fatigue;
    /// compliance 0.7 (bring back) and 0.65 (hold still) after 0.7 s (median); spontaneous return
    /// 0.03 /s; pull-off 0.2 (hurried 0.4) after 0.5-2.5 s, foot away with it in 40 % of the cases;
    /// remarks 0.6 (annoyed, confused) and 0.03 (stray), 0.5 (startled), 0.5 (bored, after 2 s),
    /// uneasy 12 /s per unit excess speed; preference questions answered vaguely 10 % of the time,
    /// otherwise truly 90 %.
    fn default() -> Self {
        UserParams {
            comfort_speed: [0.16, 0.26, 0.50],
            bored_speed: [0.0, 0.15, 0.26],
            push_comfort: 20.0,
            push_scare_rate: 20.0,
            scare_rate_fast: 4.0,
            scare_rate_unannounced: 0.6,
            proximity_scale: 0.12,
            motion_speed: 0.02,
            motion_still_time: 0.5,
            inform_valid_for: 15.0,
            inform_annoyance: 1.0,
            tiring_grace: 0.8,
            idle_tiring_rate: 0.2,
            idle_grace: 2.0,
            fidget_rate_base: 0.01,
            fidget_rate_per_fatigue: 0.02,
            fidget_duration_mean: 3.0,
            drop_rate_base: 0.002,
            drop_rate_per_fatigue: 0.005,
            comply_bring_prob: 0.7,
            comply_still_prob: 0.65,
            reaction_time_median: 0.7,
            reaction_time_log_sigma: 0.35,
            hold_still_duration: 6.0,
            comply_fatigue_relief: 0.5,
            spontaneous_return_rate: 0.03,
            pull_off_prob: 0.2,
            pull_off_prob_hurried: 0.4,
            hurried_distance: 0.25,
            pull_off_delay: [0.5, 2.5],
            pull_off_part_away_prob: 0.4,
            remark_annoyed_prob: 0.6,
            remark_confused_prob: 0.6,
            remark_stray_prob: 0.03,
            remark_startled_prob: 0.5,
            remark_bored_prob: 0.5,
            remark_bored_after: 2.0,
            remark_uneasy_rate: 12.0,
            answer_vague_prob: 0.1,
            answer_true_prob: 0.9,
        }
    }
}

impl UserParams {
    /// A calm user for tests: never startled, never tired, never pulls the shoe off, always
    /// complies, never comes back unasked (the foot still drifts and trembles).
    pub fn calm() -> UserParams {
        UserParams {
            scare_rate_fast: 0.0,
            scare_rate_unannounced: 0.0,
            push_scare_rate: 0.0,
            inform_annoyance: 0.0,
            idle_tiring_rate: 0.0,
            fidget_rate_base: 0.0,
            fidget_rate_per_fatigue: 0.0,
            drop_rate_base: 0.0,
            drop_rate_per_fatigue: 0.0,
            comply_bring_prob: 1.0,
            comply_still_prob: 1.0,
            spontaneous_return_rate: 0.0,
            pull_off_prob: 0.0,
            pull_off_prob_hurried: 0.0,
            ..UserParams::default()
        }
    }

    /// Validates every field (probabilities in [0, 1], rates finite and >= 0, times > 0).
    pub fn validate(&self) -> Result<(), SimError> {
        for i in 0..3 {
            check_pos("user.comfort_speed", self.comfort_speed[i])?;
            check_range("user.bored_speed", self.bored_speed[i], 0.0, 10.0)?;
        }
        let rates = [
            ("user.scare_rate_fast", self.scare_rate_fast),
            ("user.scare_rate_unannounced", self.scare_rate_unannounced),
            ("user.push_scare_rate", self.push_scare_rate),
            ("user.inform_annoyance", self.inform_annoyance),
            ("user.idle_tiring_rate", self.idle_tiring_rate),
            ("user.fidget_rate_base", self.fidget_rate_base),
            ("user.fidget_rate_per_fatigue", self.fidget_rate_per_fatigue),
            ("user.drop_rate_base", self.drop_rate_base),
            ("user.drop_rate_per_fatigue", self.drop_rate_per_fatigue),
            ("user.spontaneous_return_rate", self.spontaneous_return_rate),
            ("user.reaction_time_log_sigma", self.reaction_time_log_sigma),
            ("user.tiring_grace", self.tiring_grace),
            ("user.idle_grace", self.idle_grace),
        ];
        for (f, v) in rates {
            check_range(f, v, 0.0, 1e6)?;
        }
        check_pos("user.proximity_scale", self.proximity_scale)?;
        check_pos("user.push_comfort", self.push_comfort)?;
        check_range("user.hurried_distance", self.hurried_distance, 0.0, 10.0)?;
        check_pos("user.motion_speed", self.motion_speed)?;
        check_pos("user.motion_still_time", self.motion_still_time)?;
        check_pos("user.inform_valid_for", self.inform_valid_for)?;
        check_pos("user.fidget_duration_mean", self.fidget_duration_mean)?;
        check_pos("user.reaction_time_median", self.reaction_time_median)?;
        check_pos("user.hold_still_duration", self.hold_still_duration)?;
        check_prob("user.comply_fatigue_relief", self.comply_fatigue_relief)?;
        check_prob("user.comply_bring_prob", self.comply_bring_prob)?;
        check_prob("user.comply_still_prob", self.comply_still_prob)?;
        check_prob("user.pull_off_prob", self.pull_off_prob)?;
        check_prob("user.pull_off_prob_hurried", self.pull_off_prob_hurried)?;
        check_prob("user.pull_off_part_away_prob", self.pull_off_part_away_prob)?;
        check_prob("user.remark_annoyed_prob", self.remark_annoyed_prob)?;
        check_prob("user.remark_confused_prob", self.remark_confused_prob)?;
        check_prob("user.remark_stray_prob", self.remark_stray_prob)?;
        check_prob("user.remark_startled_prob", self.remark_startled_prob)?;
        check_prob("user.remark_bored_prob", self.remark_bored_prob)?;
        check_pos("user.remark_bored_after", self.remark_bored_after)?;
        check_range("user.remark_uneasy_rate", self.remark_uneasy_rate, 0.0, 1e6)?;
        check_prob("user.answer_vague_prob", self.answer_vague_prob)?;
        check_prob("user.answer_true_prob", self.answer_true_prob)?;
        check_range("user.pull_off_delay[0]", self.pull_off_delay[0], 0.0, 1e3)?;
        check_range(
            "user.pull_off_delay[1]",
            self.pull_off_delay[1],
            self.pull_off_delay[0],
            1e3,
        )?;
        Ok(())
    }
}

/// An inhomogeneous Poisson event sampled by integrating the hazard up to an Exp(1) threshold.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hazard {
    acc: f64,
    threshold: f64,
}

fn exp1(rng: &mut SmallRng) -> f64 {
    let u: f64 = rng.random();
    -(1.0 - u).ln()
}

impl Hazard {
    pub(crate) fn new(rng: &mut SmallRng) -> Hazard {
        Hazard {
            acc: 0.0,
            threshold: exp1(rng),
        }
    }

    /// Integrates `rate` (1/s) over `dt`; true when the event fires (then re-arms).
    #[inline]
    pub(crate) fn advance(&mut self, rate: f64, dt: f64, rng: &mut SmallRng) -> bool {
        if rate.is_nan() || rate <= 0.0 {
            return false;
        }
        self.acc += rate * dt;
        if self.acc >= self.threshold {
            self.acc = 0.0;
            self.threshold = exp1(rng);
            true
        } else {
            false
        }
    }
}

/// What the world tells the user each tick.
#[derive(Clone, Copy, Debug)]
pub(crate) struct UserInput {
    pub t: f64,
    pub dt: f64,
    /// End-effector linear speed, m/s.
    pub ee_speed: f64,
    /// Distance from the gripper / held shoe to the foot, m.
    pub dist_to_part: f64,
    /// Magnitude of the contact force on the foot, N.
    pub contact_force: f64,
}

/// What the user does to the shoe (the world carries it out).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum UserAct {
    PullOff { part_away: bool },
}

#[derive(Clone, Copy, Debug)]
struct PendingPullOff {
    t_fire: f64,
    u: f64,
    hurried: bool,
}

/// The simulated user's internal state.
#[derive(Clone, Debug)]
pub(crate) struct User {
    pub profile: UserProfile,
    pub params: UserParams,
    rng: SmallRng,
    /// The remarks' own stream (drawing from `rng` would change every later reaction).
    remark_rng: SmallRng,
    /// The answers' own stream (a question draws nothing from the reaction and remark streams).
    answer_rng: SmallRng,
    /// The preference stated per question kind ([`Question`] order), once drawn.
    stated: [Option<UserRemark>; 2],
    /// Remarks said since the world last collected them (time, remark).
    pub said: Vec<(f64, UserRemark)>,
    /// Unease about the speed (drawn from `remark_rng`).
    uneasy: Hazard,
    uneasy_remarked: bool,
    scare: Hazard,
    push: Hazard,
    fidget: Hazard,
    fidget_end: Hazard,
    drop: Hazard,
    comeback: Hazard,
    moving: bool,
    still_since: f64,
    segment_start: f64,
    segment_peak: f64,
    /// Seconds the user has been bored in this motion; the bored remark was considered once.
    segment_bored: f64,
    bored_remarked: bool,
    unannounced: bool,
    told_at: Option<f64>,
    pub fatigue: f64,
    pending: [Option<f64>; 2],
    hold_until: Option<f64>,
    pull_off: Option<PendingPullOff>,
}

impl User {
    pub(crate) fn new(
        profile: UserProfile,
        params: UserParams,
        mut rng: SmallRng,
        mut remark_rng: SmallRng,
        answer_rng: SmallRng,
    ) -> User {
        User {
            profile,
            params,
            answer_rng,
            stated: [None; 2],
            uneasy: Hazard::new(&mut remark_rng),
            uneasy_remarked: false,
            remark_rng,
            said: Vec::new(),
            scare: Hazard::new(&mut rng),
            push: Hazard::new(&mut rng),
            fidget: Hazard::new(&mut rng),
            fidget_end: Hazard::new(&mut rng),
            drop: Hazard::new(&mut rng),
            comeback: Hazard::new(&mut rng),
            rng,
            moving: false,
            still_since: 0.0,
            segment_start: 0.0,
            segment_peak: 0.0,
            segment_bored: 0.0,
            bored_remarked: false,
            unannounced: false,
            told_at: None,
            fatigue: 0.0,
            pending: [None, None],
            hold_until: None,
            pull_off: None,
        }
    }

    fn comfort(&self) -> f64 {
        self.params.comfort_speed[self.profile.speed.index()]
    }

    fn reaction_time(&mut self) -> f64 {
        let n: f64 = self.rng.sample(StandardNormal);
        self.params.reaction_time_median * (self.params.reaction_time_log_sigma * n).exp()
    }

    /// Says `remark` with probability `p_own` if `own` (the user's kind of situation), else with
    /// the stray probability.
    fn maybe_remark(&mut self, t: f64, own: bool, p_own: f64, remark: UserRemark) {
        let p = if own {
            p_own
        } else {
            self.params.remark_stray_prob
        };
        if self.remark_rng.random::<f64>() < p {
            self.say(t, remark);
        }
    }

    fn say(&mut self, t: f64, remark: UserRemark) {
        // Nobody listening: keep the latest few only.
        if self.said.len() >= 64 {
            self.said.remove(0);
        }
        self.said.push((t, remark));
    }

    /// The user is asked `q` at time `t` and answers at once (the robot waits for the answer):
    /// "as you like" with probability `answer_vague_prob`, else the preference they state
    /// ([`User::draw_statement`], drawn at the first non-vague answer to `q` and repeated after).
    /// Being asked is talk: a non-informative user tires of it as of an inform
    /// (`inform_annoyance`).
    pub(crate) fn answer(&mut self, q: Question, t: f64) -> EventKind {
        if !self.profile.informative {
            self.fatigue += self.params.inform_annoyance;
        }
        let p = self.params;
        let vague = self.answer_rng.random::<f64>() < p.answer_vague_prob;
        let remark = if vague {
            UserRemark::AnswerAsYouLike
        } else {
            // What the person states is drawn once per question kind and kept: asked again, they
            // say the same (a second answer is no independent evidence).
            let k = q as usize;
            match self.stated[k] {
                Some(r) => r,
                None => {
                    let r = self.draw_statement(q);
                    self.stated[k] = Some(r);
                    r
                }
            }
        };
        self.say(t, remark);
        EventKind::Answered(q)
    }

    /// The preference the person states when asked `q`: the true one with probability
    /// `answer_true_prob`, else a neighbouring speed (either neighbour of medium) or the other
    /// verbosity.
    fn draw_statement(&mut self, q: Question) -> UserRemark {
        let honest = self.answer_rng.random::<f64>() < self.params.answer_true_prob;
        let side = self.answer_rng.random::<f64>() < 0.5;
        match q {
            Question::Speed => {
                let true_k = self.profile.speed.index();
                let k = match (honest, true_k) {
                    (true, k) => k,
                    (false, 0 | 2) => 1,
                    (false, _) if side => 0,
                    (false, _) => 2,
                };
                UserRemark::speed_answer(k)
            }
            Question::Verbosity => UserRemark::verbosity_answer(self.profile.informative == honest),
        }
    }

    /// The user hears an utterance; returns the event to record.
    pub(crate) fn hear(&mut self, ask: Option<AskKind>, t: f64, part: &Part) -> EventKind {
        let Some(kind) = ask else {
            self.told_at = Some(t);
            if !self.profile.informative {
                self.fatigue += self.params.inform_annoyance;
            }
            let p = self.params.remark_annoyed_prob;
            self.maybe_remark(t, !self.profile.informative, p, UserRemark::NoNeedToTell);
            return EventKind::Informed;
        };
        let (slot, p) = match kind {
            AskKind::BringPart => (0, self.params.comply_bring_prob),
            AskKind::HoldStill => (1, self.params.comply_still_prob),
        };
        let relevant = match kind {
            AskKind::BringPart => matches!(
                part.mode(),
                PartMode::Withdrawing | PartMode::Withdrawn | PartMode::Dropped
            ),
            AskKind::HoldStill => true,
        };
        let u: f64 = self.rng.random();
        if relevant && u < p {
            if self.pending[slot].is_none() {
                let delay = self.reaction_time();
                self.pending[slot] = Some(t + delay);
            }
            EventKind::WillComply(kind)
        } else {
            EventKind::Refused(kind)
        }
    }

    /// The gripper let go of a fitted shoe at time `t`: arm a possible pull-off.
    pub(crate) fn fitted_garment_released(&mut self, t: f64) {
        let [lo, hi] = self.params.pull_off_delay;
        let d: f64 = lo + (hi - lo) * self.rng.random::<f64>();
        let u: f64 = self.rng.random();
        self.pull_off = Some(PendingPullOff {
            t_fire: t + d,
            u,
            hurried: false,
        });
    }

    /// Cancels a pending pull-off (the shoe was taken again before it happened).
    pub(crate) fn cancel_pull_off(&mut self) {
        self.pull_off = None;
    }

    /// One tick of the user's reactions; events are pushed to `ev`.
    pub(crate) fn step(
        &mut self,
        inp: &UserInput,
        part: &mut Part,
        ev: &mut impl FnMut(EventKind),
    ) -> Option<UserAct> {
        let p = self.params;
        let t = inp.t;
        let dt = inp.dt;
        // Motion segments: a movement after enough stillness is a new motion.
        if inp.ee_speed > p.motion_speed {
            if !self.moving {
                self.moving = true;
                if t - self.still_since >= p.motion_still_time || self.segment_start == 0.0 {
                    self.segment_start = t;
                    self.segment_peak = 0.0;
                    self.segment_bored = 0.0;
                    self.bored_remarked = false;
                    self.uneasy_remarked = false;
                    let told = self.told_at.is_some_and(|tt| t - tt <= p.inform_valid_for);
                    self.unannounced = self.profile.informative && !told;
                    self.told_at = None;
                    if !told {
                        let own = self.profile.informative;
                        let pc = p.remark_confused_prob;
                        self.maybe_remark(t, own, pc, UserRemark::WhatAreYouDoing);
                    }
                }
            }
            self.segment_peak = self.segment_peak.max(inp.ee_speed);
        } else if self.moving {
            self.moving = false;
            self.still_since = t;
        }
        if !self.moving && t - self.still_since >= p.motion_still_time {
            self.unannounced = false;
        }
        // Tiring.
        let part_up = matches!(part.mode(), PartMode::Resting | PartMode::Returning);
        if part_up {
            let bored = p.bored_speed[self.profile.speed.index()];
            if self.moving && t - self.segment_start > p.tiring_grace && self.segment_peak < bored {
                self.fatigue += dt;
                self.segment_bored += dt;
                if self.segment_bored >= p.remark_bored_after && !self.bored_remarked {
                    self.bored_remarked = true;
                    self.maybe_remark(t, true, p.remark_bored_prob, UserRemark::GoFaster);
                }
            } else if !self.moving && t - self.still_since > p.idle_grace {
                self.fatigue += p.idle_tiring_rate * dt;
            }
        }
        part.set_fatigue(self.fatigue);
        // Scares.
        if matches!(part.mode(), PartMode::Resting | PartMode::Dropped) && self.moving {
            let prox = (-inp.dist_to_part.max(0.0) / p.proximity_scale).exp();
            let fast = p.scare_rate_fast * (inp.ee_speed / self.comfort() - 1.0).max(0.0);
            let uneasy =
                prox * p.remark_uneasy_rate * (inp.ee_speed / self.comfort() - 1.0).max(0.0);
            if !self.uneasy_remarked && self.uneasy.advance(uneasy, dt, &mut self.remark_rng) {
                self.uneasy_remarked = true;
                self.say(t, UserRemark::TooFast);
            }
            let unann = if self.unannounced {
                p.scare_rate_unannounced
            } else {
                0.0
            };
            if self.scare.advance(prox * (fast + unann), dt, &mut self.rng) {
                part.withdraw();
                let cause = if fast >= unann {
                    ScareCause::TooFast
                } else {
                    ScareCause::Unannounced
                };
                if cause == ScareCause::TooFast {
                    self.maybe_remark(t, true, p.remark_startled_prob, UserRemark::TooFast);
                }
                ev(EventKind::Scared(cause));
            }
        }
        // A push that hurts: the foot is pulled away, whatever the robot is doing.
        if matches!(
            part.mode(),
            PartMode::Resting | PartMode::Dropped | PartMode::Returning
        ) && inp.contact_force > p.push_comfort
        {
            let rate = p.push_scare_rate * (inp.contact_force / p.push_comfort - 1.0);
            if self.push.advance(rate, dt, &mut self.rng) {
                part.withdraw();
                ev(EventKind::Scared(ScareCause::Pushed));
            }
        }
        // Requests being carried out.
        if let Some(tf) = self.pending[0]
            && t >= tf
        {
            self.pending[0] = None;
            part.come_back();
            self.fatigue *= p.comply_fatigue_relief;
            ev(EventKind::Complied(AskKind::BringPart));
        }
        if let Some(tf) = self.pending[1]
            && t >= tf
        {
            self.pending[1] = None;
            part.set_hold_still(true);
            self.hold_until = Some(t + p.hold_still_duration);
            self.fatigue *= p.comply_fatigue_relief;
            ev(EventKind::Complied(AskKind::HoldStill));
        }
        if let Some(th) = self.hold_until
            && t >= th
        {
            self.hold_until = None;
            part.set_hold_still(false);
        }
        // Fatigue reactions.
        match part.mode() {
            PartMode::Resting if !part.holding_still() => {
                if part.fidgeting() {
                    if self
                        .fidget_end
                        .advance(1.0 / p.fidget_duration_mean, dt, &mut self.rng)
                    {
                        part.set_fidget(false);
                        ev(EventKind::FidgetEnded);
                    }
                } else if self.fidget.advance(
                    p.fidget_rate_base + p.fidget_rate_per_fatigue * self.fatigue,
                    dt,
                    &mut self.rng,
                ) {
                    part.set_fidget(true);
                    ev(EventKind::FidgetStarted);
                }
                if self.drop.advance(
                    p.drop_rate_base + p.drop_rate_per_fatigue * self.fatigue,
                    dt,
                    &mut self.rng,
                ) {
                    part.set_fidget(false);
                    part.drop_down();
                    ev(EventKind::PartDropped);
                }
            }
            PartMode::Withdrawn | PartMode::Dropped
                if self.pending[0].is_none()
                    && self
                        .comeback
                        .advance(p.spontaneous_return_rate, dt, &mut self.rng) =>
            {
                part.come_back();
                ev(EventKind::CameBackUnasked);
            }
            _ => {}
        }
        // Pull-off after a fit.
        if let Some(mut po) = self.pull_off {
            if inp.ee_speed > self.comfort() && inp.dist_to_part < p.hurried_distance {
                po.hurried = true;
            }
            if t >= po.t_fire {
                self.pull_off = None;
                let prob = if po.hurried {
                    p.pull_off_prob_hurried
                } else {
                    p.pull_off_prob
                };
                if po.u < prob {
                    let part_away = self.rng.random::<f64>() < p.pull_off_part_away_prob;
                    return Some(UserAct::PullOff { part_away });
                }
            } else {
                self.pull_off = Some(po);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn hazard_matches_the_exponential_law() {
        // A constant rate of 2/s: the mean waiting time is 0.5 s, whatever dt.
        for dt in [1e-3, 1e-2] {
            let mut rng = SmallRng::seed_from_u64(11);
            let mut h = Hazard::new(&mut rng);
            let (mut t, mut last, mut n, mut sum) = (0.0, 0.0, 0, 0.0);
            while n < 4000 {
                t += dt;
                if h.advance(2.0, dt, &mut rng) {
                    sum += t - last;
                    last = t;
                    n += 1;
                }
            }
            let mean = sum / n as f64;
            assert!((mean - 0.5).abs() < 0.03 + dt, "dt {dt}: mean {mean}");
        }
    }

    use crate::geom::{pose, ypr};
    use crate::part::PartConfig;
    use nalgebra::Vector3;

    fn rest() -> crate::geom::Pose {
        pose(
            Vector3::new(0.42, 0.05, 0.22),
            ypr(std::f64::consts::PI, 0.0, 0.0),
        )
    }

    fn idle(t: f64) -> UserInput {
        UserInput {
            t,
            dt: 1e-3,
            ee_speed: 0.0,
            dist_to_part: 0.5,
            contact_force: 0.0,
        }
    }

    /// Asks a withdrawn foot to come back; returns the reaction delay if the user complied.
    fn ask_once(params: UserParams, seed: u64) -> Option<f64> {
        let mut rng = SmallRng::seed_from_u64(seed);
        let mut part = Part::new(PartConfig::default(), rest());
        let mut user = User::new(
            UserProfile::default(),
            params,
            SmallRng::seed_from_u64(seed + 1000),
            SmallRng::seed_from_u64(seed + 2000),
            SmallRng::seed_from_u64(seed + 3000),
        );
        part.withdraw();
        let mut t = 0.0;
        for _ in 0..1500 {
            t += 1e-3;
            part.step(1e-3, &mut rng);
        }
        assert_eq!(part.mode(), PartMode::Withdrawn);
        let t_ask = t;
        let heard = user.hear(Some(AskKind::BringPart), t, &part);
        let mut complied_at = None;
        for _ in 0..5000 {
            t += 1e-3;
            user.step(&idle(t), &mut part, &mut |e| {
                if e == EventKind::Complied(AskKind::BringPart) {
                    complied_at = Some(t);
                }
            });
            part.step(1e-3, &mut rng);
        }
        match heard {
            EventKind::WillComply(_) => {
                let tc = complied_at.expect("a promised reaction happens");
                assert_ne!(part.mode(), PartMode::Withdrawn, "the foot came back");
                Some(tc - t_ask)
            }
            _ => {
                assert!(complied_at.is_none());
                None
            }
        }
    }

    #[test]
    fn compliance_comes_after_a_reaction_time_at_the_configured_rate() {
        let p = UserParams {
            comply_bring_prob: 0.6,
            spontaneous_return_rate: 0.0,
            ..UserParams::default()
        };
        let res: Vec<Option<f64>> = (0..120).map(|s| ask_once(p, s)).collect();
        let delays: Vec<f64> = res.iter().flatten().copied().collect();
        let rate = delays.len() as f64 / res.len() as f64;
        // Binomial(120, 0.6): std 0.045.
        assert!((rate - 0.6).abs() < 0.15, "compliance rate {rate}");
        assert!(
            delays.iter().all(|&d| d > 0.1),
            "always a reaction time: {delays:?}"
        );
        let mean = delays.iter().sum::<f64>() / delays.len() as f64;
        let expect = p.reaction_time_median * (p.reaction_time_log_sigma.powi(2) / 2.0).exp();
        assert!(
            (mean - expect).abs() < 0.15,
            "mean delay {mean} vs {expect}"
        );
    }

    #[test]
    fn pull_off_after_a_fit_at_the_configured_rate() {
        let p = UserParams {
            pull_off_prob: 0.25,
            ..UserParams::default()
        };
        let mut part = Part::new(PartConfig::default(), rest());
        let mut user = User::new(
            UserProfile::default(),
            p,
            SmallRng::seed_from_u64(5),
            SmallRng::seed_from_u64(6),
            SmallRng::seed_from_u64(7),
        );
        let (mut pulls, mut away, n) = (0, 0, 1000);
        let mut t = 0.0;
        for _ in 0..n {
            user.fitted_garment_released(t);
            for _ in 0..3000 {
                t += 1e-3;
                if let Some(UserAct::PullOff { part_away }) =
                    user.step(&idle(t), &mut part, &mut |_| {})
                {
                    pulls += 1;
                    away += part_away as u32;
                }
            }
        }
        let rate = pulls as f64 / n as f64;
        assert!((rate - 0.25).abs() < 0.05, "pull-off rate {rate}");
        let away_rate = away as f64 / pulls as f64;
        assert!(
            (away_rate - p.pull_off_part_away_prob).abs() < 0.12,
            "foot-away share {away_rate}"
        );
        // A hurried robot (faster than the comfort speed after the release) raises the rate.
        let mut hurried = 0;
        for _ in 0..n {
            user.fitted_garment_released(t);
            for _ in 0..3000 {
                t += 1e-3;
                let inp = UserInput {
                    ee_speed: 1.0,
                    dist_to_part: 0.1,
                    contact_force: 0.0,
                    ..idle(t)
                };
                if user.step(&inp, &mut part, &mut |_| {}).is_some() {
                    hurried += 1;
                }
                if part.mode() != PartMode::Resting {
                    part = Part::new(PartConfig::default(), rest());
                }
            }
        }
        let hr = hurried as f64 / n as f64;
        assert!(
            (hr - p.pull_off_prob_hurried).abs() < 0.06,
            "hurried pull-off rate {hr}"
        );
    }

    #[test]
    fn defaults_validate_and_bad_values_are_named() {
        UserParams::default().validate().unwrap();
        let p = UserParams {
            comply_bring_prob: 1.5,
            ..UserParams::default()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("comply_bring_prob"), "{e}");
        let p = UserParams {
            scare_rate_fast: f64::NAN,
            ..UserParams::default()
        };
        assert!(p.validate().is_err());
    }

    /// Remarks of `n` users of `profile`: after an inform, and during a slow (0.1 m/s) motion of
    /// 6 s in front of the foot, counted per remark.
    fn remarks(profile: UserProfile, n: u64) -> std::collections::HashMap<UserRemark, usize> {
        let mut counts = std::collections::HashMap::new();
        for seed in 0..n {
            let mut part = Part::new(PartConfig::default(), rest());
            let mut user = User::new(
                profile,
                UserParams::calm(),
                SmallRng::seed_from_u64(seed),
                SmallRng::seed_from_u64(seed + 10_000),
                SmallRng::seed_from_u64(seed + 20_000),
            );
            let _ = user.hear(None, 0.0, &part);
            // An unannounced motion (the inform expired) that bores anyone but a slow user.
            let mut t = 20.0;
            for _ in 0..6000 {
                t += 1e-3;
                let inp = UserInput {
                    t,
                    dt: 1e-3,
                    ee_speed: 0.1,
                    dist_to_part: 0.3,
                    contact_force: 0.0,
                };
                let _ = user.step(&inp, &mut part, &mut |_| {});
            }
            for (_, r) in user.said.drain(..) {
                *counts.entry(r).or_insert(0) += 1;
            }
        }
        counts
    }

    #[test]
    fn users_say_what_they_think_at_the_configured_rates() {
        let n = 400;
        let p = UserParams::default();
        let rate = |c: &std::collections::HashMap<UserRemark, usize>, r| {
            *c.get(&r).unwrap_or(&0) as f64 / n as f64
        };
        // Binomial(400, 0.6): std 0.025; (400, 0.03): std 0.009.
        let quiet = remarks(
            UserProfile {
                speed: Speed::Quick,
                informative: false,
            },
            n,
        );
        assert!((rate(&quiet, UserRemark::NoNeedToTell) - p.remark_annoyed_prob).abs() < 0.1);
        assert!((rate(&quiet, UserRemark::WhatAreYouDoing) - p.remark_stray_prob).abs() < 0.04);
        assert!((rate(&quiet, UserRemark::GoFaster) - p.remark_bored_prob).abs() < 0.1);
        let talky = remarks(
            UserProfile {
                speed: Speed::Slow,
                informative: true,
            },
            n,
        );
        assert!((rate(&talky, UserRemark::NoNeedToTell) - p.remark_stray_prob).abs() < 0.04);
        assert!((rate(&talky, UserRemark::WhatAreYouDoing) - p.remark_confused_prob).abs() < 0.1);
        // A slow user is never bored by a slow motion, and nobody was startled.
        assert_eq!(rate(&talky, UserRemark::GoFaster), 0.0);
        assert_eq!(rate(&talky, UserRemark::TooFast), 0.0);
    }

    #[test]
    fn a_fast_motion_near_the_part_makes_only_a_slower_user_say_so() {
        let share = |speed: Speed| {
            let mut said = 0;
            for seed in 0..200 {
                let mut part = Part::new(PartConfig::default(), rest());
                let mut user = User::new(
                    UserProfile {
                        speed,
                        informative: false,
                    },
                    UserParams::calm(),
                    SmallRng::seed_from_u64(seed),
                    SmallRng::seed_from_u64(seed + 10_000),
                    SmallRng::seed_from_u64(seed + 20_000),
                );
                let mut t = 0.0;
                for _ in 0..3000 {
                    t += 1e-3;
                    let inp = UserInput {
                        t,
                        dt: 1e-3,
                        ee_speed: 0.3,
                        dist_to_part: 0.05,
                        contact_force: 0.0,
                    };
                    let _ = user.step(&inp, &mut part, &mut |_| {});
                }
                // At most once per motion.
                let n = user
                    .said
                    .iter()
                    .filter(|(_, r)| *r == UserRemark::TooFast)
                    .count();
                assert!(n <= 1, "{n} remarks in one motion");
                said += n;
            }
            said as f64 / 200.0
        };
        assert!(share(Speed::Slow) > 0.9, "{}", share(Speed::Slow));
        assert_eq!(share(Speed::Quick), 0.0);
    }

    #[test]
    fn answers_to_preference_questions_state_the_preference_mostly() {
        let p = UserParams::default();
        for speed in [Speed::Slow, Speed::Medium, Speed::Quick] {
            for informative in [true, false] {
                let profile = UserProfile { speed, informative };
                let (mut right, mut vague, mut far, mut tell, n) = (0, 0, 0, 0, 2000);
                for seed in 0..n {
                    let mut user = User::new(
                        profile,
                        p,
                        SmallRng::seed_from_u64(seed),
                        SmallRng::seed_from_u64(seed + 10_000),
                        SmallRng::seed_from_u64(seed + 20_000),
                    );
                    assert_eq!(
                        user.answer(Question::Speed, 1.0),
                        EventKind::Answered(Question::Speed)
                    );
                    assert_eq!(
                        user.answer(Question::Verbosity, 2.0),
                        EventKind::Answered(Question::Verbosity)
                    );
                    let said: Vec<UserRemark> = user.said.iter().map(|x| x.1).collect();
                    assert_eq!(said.len(), 2);
                    assert!(said.iter().all(|r| r.is_answer()));
                    let k = match said[0] {
                        UserRemark::AnswerSlow => Some(0),
                        UserRemark::AnswerMedium => Some(1),
                        UserRemark::AnswerQuick => Some(2),
                        UserRemark::AnswerAsYouLike => None,
                        r => panic!("not a speed answer: {r:?}"),
                    };
                    match k {
                        None => vague += 1,
                        Some(k) if k == speed.index() => right += 1,
                        Some(k) if k.abs_diff(speed.index()) == 2 => far += 1,
                        _ => {}
                    }
                    tell += usize::from(said[1] == UserRemark::AnswerTellMe);
                    // Asked again, the person repeats the preference they stated (or is vague).
                    for _ in 0..3 {
                        user.answer(Question::Speed, 3.0);
                    }
                    let speeds: Vec<UserRemark> = user
                        .said
                        .iter()
                        .map(|x| x.1)
                        .filter(|r| r.answered_speed().is_some())
                        .collect();
                    assert!(speeds.windows(2).all(|w| w[0] == w[1]), "{speeds:?}");
                    // A non-informative user tires of being asked.
                    assert_eq!(user.fatigue > 0.0, !informative);
                }
                let share = |x: usize| x as f64 / n as f64;
                assert!(
                    (share(vague) - 0.1).abs() < 0.03,
                    "{profile:?}: vague {}",
                    share(vague)
                );
                assert!(
                    (share(right) - 0.81).abs() < 0.04,
                    "{profile:?}: right {}",
                    share(right)
                );
                assert_eq!(far, 0, "{profile:?}: an answer two speeds off");
                let tell_expected = if informative { 0.81 } else { 0.09 };
                assert!(
                    (share(tell) - tell_expected).abs() < 0.04,
                    "{profile:?}: tell me {}",
                    share(tell)
                );
            }
        }
    }
}
