//! Episode summaries, their aggregation into experiment tables, and running episodes in parallel.

use crate::log::EndReason;
use crate::user::Speed;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What one episode did (from the executive's counters and the world's ground truth). The
/// default is an episode that has not started: all counts zero, reason [`EndReason::Timeout`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// Seed of the world and the user.
    pub seed: u64,
    /// Whether the shoe ended on the foot and released (ground truth).
    pub fitted: bool,
    /// Why the episode ended.
    pub reason: EndReason,
    /// Actions executed (motions and speech acts).
    pub actions: usize,
    /// Motions executed.
    pub motions: usize,
    /// Replans (outcome not the expected one, or monitor trip).
    pub replans: usize,
    /// `ask_bring_foot` utterances.
    pub asks_bring_part: usize,
    /// `ask_hold_still` utterances.
    pub asks_hold_still: usize,
    /// `inform` utterances.
    pub informs: usize,
    /// `inform` utterances made while `(repeated-failure)` held.
    pub informs_after_repeated_failure: usize,
    /// Preference questions asked (the adaptive robot's; none with `--no-ask`).
    #[serde(default)]
    pub questions: usize,
    /// User scares (the simulated user jerked the foot away; ground truth).
    pub scares: usize,
    /// Times the user pulled the shoe off after a fit (ground truth).
    pub pull_offs: usize,
    /// Re-grasps after a pull-off (grasp_shoe executed after the shoe had been fitted once).
    pub regrasps: usize,
    /// Monitor trips.
    pub trips: usize,
    /// Safety-bound violations (must be 0).
    pub violations: usize,
    /// Highest end-effector speed near the foot, m/s.
    pub max_speed_near_part: f64,
    /// Highest contact-force proxy, N.
    pub max_force: f64,
    /// Simulated duration, seconds.
    pub sim_time: f64,
    /// Wall-clock duration, seconds.
    pub wall_time: f64,
    /// Motions per speed chosen: slow, medium, quick.
    pub speeds: [usize; 3],
    /// Whether `fitted`, `scares`, `pull_offs` and the safety figures are the evaluator's ground
    /// truth (an in-process simulation); `false` on a robot without one, where `fitted` is what
    /// the robot perceived and the others are 0.
    pub ground_truth: bool,
}

impl EpisodeSummary {
    /// Counts a motion at `speed`.
    pub fn count_speed(&mut self, speed: Speed) {
        self.speeds[speed.index()] += 1;
    }

    /// Asks of both kinds.
    pub fn asks(&self) -> usize {
        self.asks_bring_part + self.asks_hold_still
    }
}

/// Aggregate of a set of episodes: one row of an experiment table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Label of the row (condition).
    pub label: String,
    /// Number of episodes.
    pub episodes: usize,
    /// Fraction of episodes that ended fitted.
    pub success_rate: f64,
    /// Mean actions per episode.
    pub actions: f64,
    /// Mean replans per episode.
    pub replans: f64,
    /// Mean asks per episode (both kinds).
    pub asks: f64,
    /// Mean `ask_bring_foot` per episode.
    pub asks_bring_part: f64,
    /// Mean `ask_hold_still` per episode.
    pub asks_hold_still: f64,
    /// Mean informs per episode.
    pub informs: f64,
    /// Mean informs after repeated failure per episode.
    pub informs_after_repeated_failure: f64,
    /// Mean scares per episode.
    pub scares: f64,
    /// Mean pull-offs per episode.
    pub pull_offs: f64,
    /// Mean re-grasps per episode.
    pub regrasps: f64,
    /// Mean simulated duration, seconds.
    pub mean_duration: f64,
    /// Total safety violations (must be 0).
    pub violations: usize,
    /// Highest end-effector speed near the foot over all episodes, m/s.
    pub max_speed_near_part: f64,
    /// Highest contact force over all episodes, N.
    pub max_force: f64,
    /// Fraction of motions at each speed (slow, medium, quick).
    pub speed_share: [f64; 3],
    /// Episodes by end reason.
    pub reasons: BTreeMap<String, usize>,
    /// Total simulated time / total wall time (speed-up over real time).
    pub realtime_factor: f64,
}

impl Row {
    /// Aggregates episodes into a row.
    pub fn from_episodes(label: &str, eps: &[EpisodeSummary]) -> Row {
        let n = eps.len().max(1) as f64;
        let mean = |f: &dyn Fn(&EpisodeSummary) -> f64| eps.iter().map(f).sum::<f64>() / n;
        let motions: usize = eps.iter().map(|e| e.speeds.iter().sum::<usize>()).sum();
        let mut share = [0.0; 3];
        for (i, s) in share.iter_mut().enumerate() {
            let c: usize = eps.iter().map(|e| e.speeds[i]).sum();
            *s = if motions > 0 {
                c as f64 / motions as f64
            } else {
                0.0
            };
        }
        let mut reasons = BTreeMap::new();
        for e in eps {
            *reasons
                .entry(
                    serde_json::to_value(e.reason)
                        .ok()
                        .and_then(|v| v.as_str().map(String::from))
                        .unwrap_or_default(),
                )
                .or_insert(0) += 1;
        }
        let wall: f64 = eps.iter().map(|e| e.wall_time).sum();
        let sim: f64 = eps.iter().map(|e| e.sim_time).sum();
        Row {
            label: label.to_string(),
            episodes: eps.len(),
            success_rate: mean(&|e| if e.fitted { 1.0 } else { 0.0 }),
            actions: mean(&|e| e.actions as f64),
            replans: mean(&|e| e.replans as f64),
            asks: mean(&|e| e.asks() as f64),
            asks_bring_part: mean(&|e| e.asks_bring_part as f64),
            asks_hold_still: mean(&|e| e.asks_hold_still as f64),
            informs: mean(&|e| e.informs as f64),
            informs_after_repeated_failure: mean(&|e| e.informs_after_repeated_failure as f64),
            scares: mean(&|e| e.scares as f64),
            pull_offs: mean(&|e| e.pull_offs as f64),
            regrasps: mean(&|e| e.regrasps as f64),
            mean_duration: mean(&|e| e.sim_time),
            violations: eps.iter().map(|e| e.violations).sum(),
            max_speed_near_part: eps
                .iter()
                .map(|e| e.max_speed_near_part)
                .fold(0.0, f64::max),
            max_force: eps.iter().map(|e| e.max_force).fold(0.0, f64::max),
            speed_share: share,
            reasons,
            realtime_factor: if wall > 0.0 { sim / wall } else { 0.0 },
        }
    }
}

/// Runs `run(seed)` for every seed in `seeds` on `threads` threads (std::thread::scope), returning
/// the results in seed order. The closure must be thread-safe (each call builds its own world).
pub fn run_parallel<T: Send, F>(seeds: &[u64], threads: usize, run: F) -> Vec<T>
where
    F: Fn(u64) -> T + Sync,
{
    let next = AtomicUsize::new(0);
    let threads = threads.clamp(1, seeds.len().max(1));
    let mut parts: Vec<Vec<(usize, T)>> = Vec::new();
    std::thread::scope(|sc| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                sc.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(&seed) = seeds.get(i) else { break };
                        out.push((i, run(seed)));
                    }
                    out
                })
            })
            .collect();
        for h in handles {
            // A panicking worker would be a bug; propagate it to the caller's thread.
            match h.join() {
                Ok(v) => parts.push(v),
                Err(e) => std::panic::resume_unwind(e),
            }
        }
    });
    let mut all: Vec<(usize, T)> = parts.into_iter().flatten().collect();
    all.sort_by_key(|(i, _)| *i);
    all.into_iter().map(|(_, t)| t).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(seed: u64, fitted: bool) -> EpisodeSummary {
        EpisodeSummary {
            seed,
            fitted,
            reason: if fitted {
                EndReason::Fitted
            } else {
                EndReason::Timeout
            },
            actions: 4,
            motions: 4,
            replans: if fitted { 0 } else { 2 },
            asks_bring_part: 1,
            max_speed_near_part: 0.1 * seed as f64,
            sim_time: 10.0,
            wall_time: 0.1,
            speeds: [4, 0, 0],
            ..EpisodeSummary::default()
        }
    }

    #[test]
    fn row_aggregates() {
        let r = Row::from_episodes("x", &[ep(1, true), ep(2, false)]);
        assert_eq!(r.episodes, 2);
        assert!((r.success_rate - 0.5).abs() < 1e-12);
        assert!((r.replans - 1.0).abs() < 1e-12);
        assert!((r.asks - 1.0).abs() < 1e-12);
        assert_eq!(r.speed_share, [1.0, 0.0, 0.0]);
        assert!((r.max_speed_near_part - 0.2).abs() < 1e-12);
        assert_eq!(r.reasons.get("fitted"), Some(&1));
        assert!((r.realtime_factor - 100.0).abs() < 1e-9);
    }

    #[test]
    fn parallel_keeps_seed_order() {
        let seeds: Vec<u64> = (0..37).collect();
        let out = run_parallel(&seeds, 2, |s| s * 2);
        assert_eq!(out, seeds.iter().map(|s| s * 2).collect::<Vec<_>>());
        assert!(run_parallel(&[], 2, |s: u64| s).is_empty());
    }
}

/// One experiment's results: a titled table of rows and the checks it must pass.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExperimentTable {
    /// Short name (`recovery`, `ask`, `speed`).
    pub name: String,
    /// One-line description of the experiment.
    pub title: String,
    /// The rows (conditions).
    pub rows: Vec<Row>,
    /// Checks: a description and whether it passed.
    pub checks: Vec<Check>,
}

/// A pass/fail check of an experiment (e.g. "success rate with replanning >= 98 %").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// What is checked, with the measured figure.
    pub what: String,
    /// Whether it holds.
    pub passed: bool,
}

impl ExperimentTable {
    /// Total safety violations over all rows.
    pub fn violations(&self) -> usize {
        self.rows.iter().map(|r| r.violations).sum()
    }
}
