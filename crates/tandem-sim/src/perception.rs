//! Perception of the foot and the shoe by a camera: Gaussian noise, latency, frame rate and
//! drop-outs.
//!
//! The camera captures every `period_ticks` ticks; each capture is corrupted by Gaussian noise
//! (position std `pos_sigma` per axis; orientation by a rotation vector with std `rot_sigma` per axis)
//! and becomes available `latency_ticks` ticks later (a delay line). Drop-outs follow a two-state
//! (Gilbert) model: a burst starts at hazard `dropout_rate` and lasts an exponential time of mean
//! `dropout_mean`; an injected burst ([`crate::Faults::perception_dropout_burst`]) is added on top.
//! During a burst captures carry nothing. The latest available capture is reported while it is
//! younger than `hold_ticks` past its availability; after that (e.g. in a burst) the observation is
//! `None`.

use crate::error::{SimError, check_range};
use crate::geom::{Pose, pose};
use crate::user::Hazard;
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand::rngs::SmallRng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Largest supported latency, in captures in flight (latency_ticks / period_ticks + 1).
pub const MAX_IN_FLIGHT: usize = 64;

/// Camera parameters (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionConfig {
    /// Latency from capture to availability, ticks (ms at 1 kHz).
    pub latency_ticks: u32,
    /// Capture period, ticks.
    pub period_ticks: u32,
    /// A capture is reported for this many ticks after it became available.
    pub hold_ticks: u32,
    /// Foot position noise std per axis, metres.
    pub pos_sigma: f64,
    /// Foot orientation noise std per axis (rotation vector), radians.
    pub rot_sigma: f64,
    /// Shoe position noise std per axis, metres.
    pub garment_pos_sigma: f64,
    /// Shoe orientation noise std per axis, radians.
    pub garment_rot_sigma: f64,
    /// Hazard of a drop-out burst starting, 1/s.
    pub dropout_rate: f64,
    /// Mean duration of a drop-out burst, s.
    pub dropout_mean: f64,
    /// Contact force sensor noise std, N.
    pub force_sigma: f64,
}

impl Default for PerceptionConfig {
    /// 30 ms latency, 100 Hz captures held 15 ms, 2 mm / 0.02 rad noise on foot and shoe, drop-outs
    /// at 0.03 /s lasting 0.25 s on average, force noise 0.2 N.
    fn default() -> Self {
        PerceptionConfig {
            latency_ticks: 30,
            period_ticks: 10,
            hold_ticks: 15,
            pos_sigma: 0.002,
            rot_sigma: 0.02,
            garment_pos_sigma: 0.002,
            garment_rot_sigma: 0.02,
            dropout_rate: 0.03,
            dropout_mean: 0.25,
            force_sigma: 0.2,
        }
    }
}

impl PerceptionConfig {
    /// Validates the parameters (latency must fit in [`MAX_IN_FLIGHT`] captures).
    pub fn validate(&self) -> Result<(), SimError> {
        check_range(
            "perception.period_ticks",
            self.period_ticks as f64,
            1.0,
            1e6,
        )?;
        let in_flight = (self.latency_ticks / self.period_ticks.max(1)) as f64 + 1.0;
        check_range(
            "perception.latency_ticks / period_ticks + 1",
            in_flight,
            1.0,
            MAX_IN_FLIGHT as f64,
        )?;
        check_range("perception.hold_ticks", self.hold_ticks as f64, 0.0, 1e9)?;
        check_range("perception.pos_sigma", self.pos_sigma, 0.0, 1.0)?;
        check_range("perception.rot_sigma", self.rot_sigma, 0.0, 3.0)?;
        check_range(
            "perception.garment_pos_sigma",
            self.garment_pos_sigma,
            0.0,
            1.0,
        )?;
        check_range(
            "perception.garment_rot_sigma",
            self.garment_rot_sigma,
            0.0,
            3.0,
        )?;
        check_range("perception.dropout_rate", self.dropout_rate, 0.0, 1e3)?;
        check_range("perception.dropout_mean", self.dropout_mean, 1e-6, 1e3)?;
        check_range("perception.force_sigma", self.force_sigma, 0.0, 1e3)?;
        Ok(())
    }
}

/// One camera measurement.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Measured pose (noisy).
    pub pose: Pose,
    /// Time of capture, seconds (the observation is older than "now" by the latency).
    pub stamp: f64,
}

#[derive(Clone, Copy, Debug)]
struct Capture {
    avail_tick: u64,
    part: Option<Measurement>,
    garment: Option<Measurement>,
}

/// The camera state: delay line and drop-out process.
#[derive(Clone, Debug)]
pub(crate) struct Camera {
    cfg: PerceptionConfig,
    rng: SmallRng,
    ring: [Option<Capture>; MAX_IN_FLIGHT],
    head: usize,
    len: usize,
    latest: Option<Capture>,
    dropout: Hazard,
    dropout_until: f64,
    forced: Option<(f64, f64)>,
    in_burst: bool,
}

fn noisy(p: &Pose, s_pos: f64, s_rot: f64, rng: &mut SmallRng) -> Pose {
    let mut n = [0.0; 6];
    for x in &mut n {
        *x = rng.sample(StandardNormal);
    }
    let dp = Vector3::new(n[0], n[1], n[2]) * s_pos;
    let dr = Vector3::new(n[3], n[4], n[5]) * s_rot;
    pose(
        p.translation.vector + dp,
        p.rotation * UnitQuaternion::from_scaled_axis(dr),
    )
}

impl Camera {
    pub(crate) fn new(
        cfg: PerceptionConfig,
        forced: Option<(f64, f64)>,
        mut rng: SmallRng,
    ) -> Camera {
        Camera {
            cfg,
            dropout: Hazard::new(&mut rng),
            rng,
            ring: [None; MAX_IN_FLIGHT],
            head: 0,
            len: 0,
            latest: None,
            dropout_until: f64::NEG_INFINITY,
            forced,
            in_burst: false,
        }
    }

    /// Whether a drop-out burst is on at time `t` (natural or injected).
    pub(crate) fn in_dropout(&self) -> bool {
        self.in_burst
    }

    /// One tick at tick index `k` (time `t`): capture if due, advance the delay line.
    pub(crate) fn step(&mut self, k: u64, t: f64, dt: f64, part: &Pose, garment: Option<&Pose>) {
        let c = self.cfg;
        if t >= self.dropout_until && self.dropout.advance(c.dropout_rate, dt, &mut self.rng) {
            let u: f64 = self.rng.random();
            self.dropout_until = t - c.dropout_mean * (1.0 - u).ln();
        }
        let forced = self.forced.is_some_and(|(s, d)| t >= s && t < s + d);
        self.in_burst = forced || t < self.dropout_until;
        if k.is_multiple_of(c.period_ticks as u64) {
            let cap = if self.in_burst {
                Capture {
                    avail_tick: k + c.latency_ticks as u64,
                    part: None,
                    garment: None,
                }
            } else {
                let f = noisy(part, c.pos_sigma, c.rot_sigma, &mut self.rng);
                let s = garment.map(|s| Measurement {
                    pose: noisy(s, c.garment_pos_sigma, c.garment_rot_sigma, &mut self.rng),
                    stamp: t,
                });
                Capture {
                    avail_tick: k + c.latency_ticks as u64,
                    part: Some(Measurement { pose: f, stamp: t }),
                    garment: s,
                }
            };
            if self.len == MAX_IN_FLIGHT {
                // Cannot happen with a validated configuration; drop the oldest.
                self.head = (self.head + 1) % MAX_IN_FLIGHT;
                self.len -= 1;
            }
            self.ring[(self.head + self.len) % MAX_IN_FLIGHT] = Some(cap);
            self.len += 1;
        }
        while self.len > 0 {
            match self.ring[self.head] {
                Some(cap) if cap.avail_tick <= k => {
                    self.latest = Some(cap);
                    self.ring[self.head] = None;
                    self.head = (self.head + 1) % MAX_IN_FLIGHT;
                    self.len -= 1;
                }
                _ => break,
            }
        }
        if let Some(l) = self.latest
            && k > l.avail_tick + c.hold_ticks as u64
        {
            self.latest = None;
        }
    }

    /// The latest available foot measurement, if any.
    pub(crate) fn part(&self) -> Option<Measurement> {
        self.latest.and_then(|c| c.part)
    }

    /// The latest available shoe measurement, if any (the shoe is not tracked by the camera while
    /// in the gripper).
    pub(crate) fn garment(&self) -> Option<Measurement> {
        self.latest.and_then(|c| c.garment)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn latency_and_frame_rate() {
        let cfg = PerceptionConfig {
            dropout_rate: 0.0,
            pos_sigma: 0.0,
            rot_sigma: 0.0,
            ..Default::default()
        };
        let mut cam = Camera::new(cfg, None, SmallRng::seed_from_u64(1));
        let dt = 1e-3;
        for k in 0..200u64 {
            let t = k as f64 * dt;
            let part = pose(Vector3::new(t, 0.0, 0.0), UnitQuaternion::identity());
            cam.step(k, t, dt, &part, None);
            let m = cam.part();
            if k < cfg.latency_ticks as u64 {
                assert!(m.is_none(), "tick {k}");
            } else {
                let m = m.unwrap();
                let age = t - m.stamp;
                assert!((0.030 - 1e-9..0.040 + 1e-9).contains(&age), "age {age}");
                assert!((m.pose.translation.vector.x - m.stamp).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn forced_burst_hides_the_part() {
        let cfg = PerceptionConfig {
            dropout_rate: 0.0,
            ..Default::default()
        };
        let mut cam = Camera::new(cfg, Some((0.5, 0.3)), SmallRng::seed_from_u64(2));
        let part = Pose::identity();
        let mut seen = [0u32; 3];
        for k in 0..1500u64 {
            let t = k as f64 * 1e-3;
            cam.step(k, t, 1e-3, &part, None);
            let slot = if t < 0.5 {
                0
            } else if (0.6..0.8).contains(&t) {
                1
            } else {
                2
            };
            if cam.part().is_some() {
                seen[slot] += 1;
            }
        }
        assert_eq!(seen[1], 0, "no observation inside the burst");
        assert!(seen[0] > 400 && seen[2] > 400, "{seen:?}");
    }
}
