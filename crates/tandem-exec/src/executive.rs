//! The executive's symbolic loop: observe -> abstract -> state -> policy -> dispatch -> compare the
//! outcome with the prediction -> replan when it is not the expected one.
//!
//! The loop is written against the [`Body`] trait (what the robot can do in its world); the shipped
//! body is [`crate::body::SimBody`], the simulated world of `tandem-sim` driven by the learned
//! primitives, the LQT tracker and operational-space control. The loop itself only deals with
//! symbols, the log and the counters.
//!
//! What each action does comes from the task package (`cfg.task`, [`crate::task`]), bound once to
//! the grounded task at the start of the episode into a per-action table: the loop has no
//! task-specific code.
//!
//! Episode end: the goal (the shoe package's `(and (shoe-fitted) (shoe-released))`) observed and
//! still holding after a settle period (`settle_time`: the user may pull the shoe off right after
//! the fit, which the executive must see and recover from), or a clear reason ([`EndReason`]).

use crate::abstraction::Predicates;
use crate::belief::{AdaptivePlanner, Evidence};
use crate::log::{EndReason, EpisodeLog, PredictedOutcome, Record};
use crate::monitor::Trip;
use crate::outcome::{compare, successors};
use crate::stats::EpisodeSummary;
use crate::symbolic::{FactMap, Memory, facts_of};
use crate::task::{ActionSpec, MotionStep, Request, TaskPackage};
use crate::user::{Speed, UserModel};
use std::sync::Arc;
use tandem_mdp::Policy;
use tandem_ppddl::{State, Task};

/// What a motion did.
#[derive(Clone, Debug, Default)]
pub struct MotionReport {
    /// The monitor that stopped the motion, if one did.
    pub trip: Option<Trip>,
    /// A fault that makes the body unable to continue (e.g. the gripper is stuck), if any.
    pub fault: Option<String>,
}

/// What the executive needs from the robot and its world.
pub trait Body {
    /// Simulated time, seconds.
    fn now(&self) -> f64;
    /// Observes the world and abstracts it to the domain's predicates (runs the hysteresis).
    fn observe(&mut self) -> Predicates;
    /// Runs the primitives of `steps` (with their gripper steps) at `speed` for the action schema
    /// `action`, monitoring; logs trips and user events.
    fn run_motion(
        &mut self,
        action: &str,
        speed: Speed,
        steps: &[MotionStep],
        log: &mut EpisodeLog,
    ) -> MotionReport;
    /// Lets the world run for up to `max_wait` seconds while the arm holds still, stopping early
    /// when `done(predicates)` holds for `confirm` seconds; logs user events. Returns the last
    /// predicates.
    fn wait_until(
        &mut self,
        max_wait: f64,
        confirm: f64,
        done: &dyn Fn(&Predicates) -> bool,
        log: &mut EpisodeLog,
    ) -> Predicates;
    /// Tells the user something (the simulated user hears asks, by what they `request`, and
    /// informs); returns whether it was also spoken aloud.
    fn utter(&mut self, request: Option<Request>, text: &str) -> bool;
    /// Asks the user a preference question (the answer comes through [`Body::heard`]); returns
    /// whether it was also spoken aloud.
    fn question(&mut self, q: tandem_sim::Question) -> bool;
    /// What the user said since the last call (the speech recognizer's output).
    fn heard(&mut self) -> Vec<tandem_sim::UserRemark> {
        Vec::new()
    }
    /// Why the robot can no longer be driven (its link went silent, it was interrupted), once
    /// it cannot; the episode then ends.
    fn halted(&self) -> Option<String> {
        None
    }
    /// The evaluator's ground truth (the in-process simulation's), `None` on a real robot.
    fn evaluation(&mut self) -> Option<crate::robot::Evaluation> {
        None
    }
}

/// Options of one episode.
#[derive(Clone, Debug)]
pub struct ExecConfig {
    /// The planner's belief of the user (picks the problem); used for the log only here.
    pub user_model: UserModel,
    /// The simulated user's true profile, for the log (the evaluator's ground truth: the
    /// executive never reads it); `None` where the executive cannot know it (a real robot's
    /// person, `tandem ros exec`).
    pub user_true: Option<UserModel>,
    /// Seed (for the log).
    pub seed: u64,
    /// Replan on unexpected outcomes (true) or execute the nominal plan open-loop (false).
    pub replanning: bool,
    /// Action budget.
    pub max_actions: usize,
    /// Simulated-time budget, seconds.
    pub max_time: f64,
    /// After the goal is observed, watch this long for a pull-off before ending, seconds.
    pub settle_time: f64,
    /// After an ask, wait at most this long for the user to react, seconds.
    pub ask_wait: f64,
    /// After a preference question, listen this long for the answer, seconds.
    pub answer_wait: f64,
    /// The task package whose action table and predicates the episode uses.
    pub task: Arc<TaskPackage>,
}

impl Default for ExecConfig {
    fn default() -> Self {
        ExecConfig {
            user_model: UserModel::default(),
            user_true: Some(UserModel::default()),
            seed: 0,
            replanning: true,
            max_actions: 40,
            max_time: 150.0,
            settle_time: 3.0,
            ask_wait: 4.0,
            answer_wait: 2.0,
            task: TaskPackage::embedded(),
        }
    }
}

/// The nominal plan: follow the policy from the initial state along the most probable outcome of
/// each action until the goal (at most `max_len` actions). This is the "fixed plan" baseline.
pub fn nominal_plan(policy: &mut Policy, max_len: usize) -> Vec<usize> {
    nominal_plan_with(&mut Planner::Told(policy), max_len)
}

fn nominal_plan_with(planner: &mut Planner<'_>, max_len: usize) -> Vec<usize> {
    let mut s = planner.task().init.clone();
    let mut plan = Vec::new();
    while plan.len() < max_len && !planner.task().is_goal(&s) {
        let Some(a) = planner.best_action(&s) else {
            break;
        };
        plan.push(a);
        match successors(planner.task(), a, &s).into_iter().next() {
            Some(x) => s = x.state,
            None => break,
        }
    }
    plan
}

/// Whether a motion achieved its intended effect (the package's `achieves`), to tell success
/// from failure.
fn achieved(spec: &ActionSpec, p: &Predicates) -> bool {
    match spec {
        ActionSpec::Motion { achieves, .. } => achieves.iter().all(|&i| p.get(i)),
        ActionSpec::Say { .. } => true,
    }
}

/// What chooses the actions: the policy of a told user model, or a belief over the profiles.
pub enum Planner<'a> {
    /// The solved task of the told user model.
    Told(&'a mut Policy),
    /// The adaptive planner: a belief over the six profiles, updated after every action.
    Adaptive(&'a mut AdaptivePlanner),
}

impl Planner<'_> {
    /// The model whose predictions the outcomes are compared with.
    fn task(&self) -> &Task {
        match self {
            Planner::Told(p) => p.task(),
            Planner::Adaptive(a) => a.task(),
        }
    }

    fn best_action(&mut self, s: &State) -> Option<usize> {
        match self {
            Planner::Told(p) => p.best_action(s),
            Planner::Adaptive(a) => a.best_action(s),
        }
    }
}

/// Runs one episode. `policy` is the solved task for `cfg.user_model`; it is consulted (and, for
/// states it never saw, extended) after every outcome.
pub fn run_episode(
    policy: &mut Policy,
    body: &mut dyn Body,
    cfg: &ExecConfig,
    log: &mut EpisodeLog,
) -> EpisodeSummary {
    run_episode_with(Planner::Told(policy), body, cfg, log)
}

/// Runs one episode with `planner` (see [`run_episode`]); an adaptive planner's belief is updated
/// after every action from what the robot perceived (the outcome's observable facts and what the
/// user said), and each update is logged ([`Record::Belief`]).
pub fn run_episode_with(
    mut planner: Planner<'_>,
    body: &mut dyn Body,
    cfg: &ExecConfig,
    log: &mut EpisodeLog,
) -> EpisodeSummary {
    let policy = &mut planner;
    let task: Task = policy.task().clone();
    let wall = std::time::Instant::now();
    log.restart_clock();
    let mut sum = EpisodeSummary {
        seed: cfg.seed,
        ..EpisodeSummary::default()
    };
    log.push(
        body.now(),
        Record::EpisodeStart {
            seed: cfg.seed,
            user_model: match policy {
                Planner::Told(_) => cfg.user_model.to_string(),
                Planner::Adaptive(a) => format!(
                    "learning ({}; acting for {})",
                    a.belief().describe(3),
                    a.acting()
                ),
            },
            user_true: cfg.user_true.map(|m| m.to_string()).unwrap_or_default(),
            problem: policy.task().problem.clone(),
            replanning: cfg.replanning,
            domain: task.domain.clone(),
            log_version: crate::log::LOG_FORMAT_VERSION,
        },
    );
    let pkg = cfg.task.clone();
    let world_decides = pkg.success == crate::task::Success::World;
    let (table, facts): (Vec<crate::task::BoundAction>, FactMap) = match pkg.bind(&task) {
        Ok(b) => (b.actions, b.facts),
        Err(e) => {
            return finish(
                (world_decides, &pkg.texts),
                body,
                log,
                sum,
                EndReason::Fault,
                e.to_string(),
            );
        }
    };
    let fixed: Vec<usize> = if cfg.replanning {
        Vec::new()
    } else {
        nominal_plan_with(policy, cfg.max_actions)
    };
    let mut memory = Memory::default();
    let mut pred = body.observe();
    let mut state: State = facts.to_state(&pred, &memory);
    // Every predicate observed true so far in the episode (a regrasp is a grasp after a fit).
    let mut seen = Predicates::default();
    let end: (EndReason, String);
    loop {
        if let Some(why) = body.halted() {
            end = (EndReason::Fault, why);
            break;
        }
        if body.now() > cfg.max_time {
            end = (
                EndReason::Timeout,
                format!("{:.0} s of simulated time used", cfg.max_time),
            );
            break;
        }
        if task.is_goal(&state) {
            // Watch for a pull-off before declaring success.
            let mem = memory;
            let p = body.wait_until(
                cfg.settle_time,
                cfg.settle_time,
                &|p| task.is_goal(&facts.to_state(p, &mem)),
                log,
            );
            let after = facts.to_state(&p, &memory);
            if task.is_goal(&after) {
                end = (EndReason::Fitted, pkg.texts.goal.clone());
                break;
            }
            pred = p;
            state = after;
            let next = if cfg.replanning {
                policy
                    .best_action(&state)
                    .map(|a| task.actions[a].name.clone())
            } else {
                None
            };
            log.push(
                body.now(),
                Record::Replan {
                    reason: pkg.texts.goal_lost.clone(),
                    next_action: next,
                },
            );
            sum.replans += 1;
            if !cfg.replanning && sum.actions >= fixed.len() {
                end = (EndReason::PlanExhausted, pkg.texts.plan_exhausted.clone());
                break;
            }
            continue;
        }
        if sum.actions >= cfg.max_actions {
            end = (
                EndReason::MaxActions,
                format!("{} actions executed", cfg.max_actions),
            );
            break;
        }
        // The adaptive robot may first ask about the person's preferences (off with `--no-ask`).
        if let (true, Planner::Adaptive(ad)) = (cfg.replanning, &mut *policy)
            && let Some(q) = ad.question(&state)
        {
            sum.questions += 1;
            let spoken = body.question(q);
            log.push(
                body.now(),
                Record::Question {
                    question: q.name().to_string(),
                    text: q.text().to_string(),
                    spoken,
                },
            );
            body.wait_until(cfg.answer_wait, cfg.answer_wait, &|_| false, log);
            let heard = body.heard();
            log_heard(log, body.now(), &heard);
            let note = ad.learn_answer(q, &heard);
            log_belief(
                log,
                body.now(),
                format!("question about {}", q.name()),
                note,
            );
            // The person may have moved while answering: observe again before choosing.
            pred = body.observe();
            seen.0 |= pred.0;
            state = facts.to_state(&pred, &memory);
            continue;
        }
        log.push(
            body.now(),
            Record::Observe {
                facts: facts_of(&task, &state),
            },
        );
        let a = if cfg.replanning {
            policy.best_action(&state)
        } else {
            fixed.get(sum.actions).copied()
        };
        let Some(a) = a else {
            end = if cfg.replanning {
                (
                    EndReason::NoAction,
                    "the policy has no action in the observed state".into(),
                )
            } else {
                (
                    EndReason::PlanExhausted,
                    format!("all {} actions of the fixed plan executed", fixed.len()),
                )
            };
            break;
        };
        let name = task.actions[a].name.clone();
        let predicted = successors(policy.task(), a, &state);
        let Some(bound) = table.get(a) else {
            end = (
                EndReason::Fault,
                format!("the action table has no action {a} ({name})"),
            );
            break;
        };
        let (spec, speed) = (&bound.spec, bound.speed);
        let prims: Vec<&str> = match spec {
            ActionSpec::Motion { steps, .. } => steps.iter().map(|s| s.name.as_str()).collect(),
            ActionSpec::Say { .. } => Vec::new(),
        };
        let is_motion = spec.is_motion();
        let is_inform = spec.is_inform();
        log.push(
            body.now(),
            Record::Action {
                step: sum.actions,
                action: name.clone(),
                speed: speed.map(|s| s.name().to_string()),
                primitives: prims.iter().map(|p| p.to_string()).collect(),
                predicted: predicted
                    .iter()
                    .map(|x| PredictedOutcome {
                        prob: x.prob,
                        facts: facts_of(&task, &x.state),
                    })
                    .collect(),
            },
        );
        sum.actions += 1;
        let t0 = body.now();
        let mut trip = None;
        let mut fault = None;
        match (spec, speed) {
            (
                ActionSpec::Motion {
                    steps,
                    regrasp_after,
                    ..
                },
                Some(sp),
            ) => {
                sum.motions += 1;
                sum.count_speed(sp);
                if regrasp_after.is_some_and(|i| seen.get(i)) {
                    sum.regrasps += 1;
                }
                let r = body.run_motion(&bound.schema, sp, steps, log);
                if r.trip.is_some() {
                    sum.trips += 1;
                }
                trip = r.trip;
                fault = r.fault;
            }
            (
                ActionSpec::Say {
                    text: own_text,
                    request,
                    until,
                    confirm,
                    ..
                },
                _,
            ) => {
                let text = if is_inform {
                    {
                        // Announce what the policy will do after informing.
                        let (after, _) = predicted
                            .first()
                            .map(|x| (x.state.clone(), x.prob))
                            .unwrap_or((state.clone(), 1.0));
                        let next = if cfg.replanning {
                            policy.best_action(&after)
                        } else {
                            fixed.get(sum.actions).copied()
                        };
                        // What is announced is what runs, whatever the user's reply teaches.
                        if let (Planner::Adaptive(ad), Some(n)) = (&mut *policy, next) {
                            ad.promise(after.clone(), n);
                        }
                        match next.and_then(|n| table.get(n)) {
                            Some(b) if b.spec.is_motion() => {
                                pkg.announce(b.speed.map(|sp| (&b.spec, sp)))
                            }
                            _ => own_text.clone(),
                        }
                    }
                } else {
                    own_text.clone()
                };
                sum.informs += usize::from(is_inform);
                if is_inform && memory.repeated_failure {
                    sum.informs_after_repeated_failure += 1;
                }
                sum.asks_bring_part += usize::from(*request == Some(Request::BringBack));
                sum.asks_hold_still += usize::from(*request == Some(Request::HoldStill));
                let spoken = body.utter(*request, &text);
                log.push(
                    body.now(),
                    Record::Utterance {
                        text,
                        action: name.clone(),
                        spoken,
                    },
                );
                if let Some((i, want)) = *until {
                    body.wait_until(cfg.ask_wait, *confirm, &|p| p.get(i) == want, log);
                }
            }
            (ActionSpec::Motion { .. }, None) => {
                end = (
                    EndReason::Fault,
                    format!("the motion {name} has no speed argument"),
                );
                break;
            }
        }
        pred = body.observe();
        seen.0 |= pred.0;
        let failed = is_motion && (trip.is_some() || !achieved(spec, &pred));
        memory = facts.memory_after(&predicted, &pred, memory, is_inform, is_motion, failed);
        let observed = facts.to_state(&pred, &memory);
        let verdict = compare(&predicted, &observed);
        let heard = body.heard();
        log_heard(log, body.now(), &heard);
        if let Planner::Adaptive(ad) = policy {
            let before_top = ad.belief().top().0;
            let note = ad.learn(&Evidence {
                action: a,
                before: &state,
                after: &observed,
                motion: is_motion,
                inform: is_inform,
                speed,
                near_user: matches!(
                    spec,
                    ActionSpec::Motion {
                        near_user: true,
                        ..
                    }
                ),
                heard: &heard,
            });
            if !note.why.is_empty() || note.belief.top().0 != before_top {
                log_belief(log, body.now(), name.clone(), note);
            }
        }
        log.push(
            body.now(),
            Record::Outcome {
                action: name.clone(),
                observed: facts_of(&task, &observed),
                expected: predicted
                    .first()
                    .map(|x| facts_of(&task, &x.state))
                    .unwrap_or_default(),
                status: verdict.label().to_string(),
                prob: verdict.prob(),
                duration: body.now() - t0,
            },
        );
        state = observed;
        if let Some(f) = fault {
            end = (EndReason::Fault, f);
            break;
        }
        if !verdict.is_expected() || trip.is_some() {
            sum.replans += 1;
            let reason = match &trip {
                Some(t) => format!("monitor {}: {}", t.kind.name(), t.describe()),
                None => format!("{} outcome of {name}", verdict.label()),
            };
            let next = if cfg.replanning {
                policy
                    .best_action(&state)
                    .map(|a| task.actions[a].name.clone())
            } else {
                fixed
                    .get(sum.actions)
                    .map(|&a| format!("{} (fixed plan, no replanning)", task.actions[a].name))
            };
            log.push(
                body.now(),
                Record::Replan {
                    reason,
                    next_action: next,
                },
            );
        }
    }
    let _ = pred;
    let (reason, detail) = end;
    sum.wall_time = wall.elapsed().as_secs_f64();
    finish((world_decides, &pkg.texts), body, log, sum, reason, detail)
}

/// Logs what the speech recognizer heard.
fn log_heard(log: &mut EpisodeLog, t: f64, heard: &[tandem_sim::UserRemark]) {
    for r in heard {
        log.push(
            t,
            Record::Heard {
                remark: r.name().to_string(),
                text: r.text().to_string(),
            },
        );
    }
}

/// Logs a belief update (`after`: the action or question whose evidence it was).
fn log_belief(log: &mut EpisodeLog, t: f64, after: String, note: crate::belief::BeliefNote) {
    let (top, top_prob) = note.belief.top();
    log.push(
        t,
        Record::Belief {
            after,
            top: top.to_string(),
            top_prob,
            acting: note.acting.to_string(),
            posterior: note.belief.describe(crate::belief::N_PROFILES),
            why: note.why,
        },
    );
}

fn finish(
    (world_decides, texts): (bool, &crate::task::LogTexts),
    body: &mut dyn Body,
    log: &mut EpisodeLog,
    mut sum: EpisodeSummary,
    reason: EndReason,
    detail: String,
) -> EpisodeSummary {
    // The evaluator's safety figures always; its verdict where the package lets the world decide.
    let ev = body.evaluation();
    if let (Some(ev), false) = (&ev, world_decides) {
        sum.scares = ev.scares;
        sum.pull_offs = ev.pull_offs;
        sum.violations = ev.violations;
        sum.max_speed_near_part = ev.max_speed_near_part;
        sum.max_force = ev.max_force;
    }
    match ev.filter(|_| world_decides) {
        Some(ev) => {
            sum.ground_truth = true;
            sum.fitted = ev.fitted;
            // The verdict is the world's: a belief of "fitted" that the world contradicts is a
            // fault.
            sum.reason = if reason == EndReason::Fitted && !sum.fitted {
                EndReason::Fault
            } else {
                reason
            };
            sum.scares = ev.scares;
            sum.pull_offs = ev.pull_offs;
            sum.violations = ev.violations;
            sum.max_speed_near_part = ev.max_speed_near_part;
            sum.max_force = ev.max_force;
        }
        None => {
            // No evaluator (a real robot): the verdict is what the robot perceived.
            sum.fitted = reason == EndReason::Fitted;
            sum.reason = reason;
        }
    }
    sum.sim_time = body.now();
    let detail = if sum.reason != reason {
        format!("{detail}; {}", texts.world_disagrees)
    } else {
        detail
    };
    log.push(
        body.now(),
        Record::EpisodeEnd {
            fitted: sum.fitted,
            reason: sum.reason,
            detail,
            actions: sum.actions,
            replans: sum.replans,
            asks: sum.asks(),
            informs: sum.informs,
            scares: sum.scares,
            trips: sum.trips,
            violations: sum.violations,
        },
    );
    sum
}
