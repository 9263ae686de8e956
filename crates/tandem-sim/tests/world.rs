//! World-level behaviour: the simulated user's reactions (statistical, seeded), the foot's bounds,
//! perception, faults, determinism.

use nalgebra::Vector3;
use tandem_control::{CartesianCommand, Twist, Vector7};
use tandem_sim::scripted::{MinJerkMove, Phase, Scripted};
use tandem_sim::*;

fn world(profile: UserProfile, params: UserParams, faults: Faults, seed: u64) -> World {
    World::new(WorldConfig::default(), profile, params, faults, seed).unwrap()
}

/// Moves the end-effector to `centre` (slowly, 2.5 s), then oscillates it along `axis` with
/// amplitude `a` (m) and angular frequency `omega` (rad/s) until `t_end`. Peak speed = a * omega.
fn oscillate(
    w: &mut World,
    centre: Pose,
    axis: Vector3<f64>,
    a: f64,
    omega: f64,
    t_end: f64,
    mut each: impl FnMut(&World),
) {
    let go = MinJerkMove {
        from: w.ee_pose(),
        to: centre,
        t0: w.time(),
        duration: 2.5,
    };
    let t_osc = w.time() + 2.5;
    while w.time() < t_end {
        let t = w.time();
        let cmd = if t < t_osc {
            go.command(t)
        } else {
            let s = t - t_osc;
            let p = centre.translation.vector + axis * (a * (omega * s).sin());
            CartesianCommand {
                pose: tandem_sim::geom::pose(p, centre.rotation),
                twist: Twist::new(axis * (a * omega * (omega * s).cos()), Vector3::zeros()),
                accel: Twist::new(
                    axis * (-a * omega * omega * (omega * s).sin()),
                    Vector3::zeros(),
                ),
            }
        };
        w.step(&Command::cartesian(cmd));
        each(w);
    }
}

const QUIET: UserProfile = UserProfile {
    speed: Speed::Medium,
    informative: false,
};

#[test]
fn a_fast_robot_near_the_part_scares_more_than_a_slow_or_distant_one() {
    let n = 30;
    let mut scared = [0u32; 3];
    let mut peak = [0.0f64; 3];
    for seed in 0..n {
        for (i, (omega, near)) in [(10.0, true), (2.0, true), (10.0, false)]
            .into_iter()
            .enumerate()
        {
            let mut w = world(QUIET, UserParams::default(), Faults::default(), seed);
            let centre = if near {
                w.entry_ee_pose()
            } else {
                w.home_pose()
            };
            let mut pk = 0.0f64;
            oscillate(&mut w, centre, Vector3::y(), 0.05, omega, 6.0, |w| {
                pk = pk.max(w.safety().ee_speed)
            });
            peak[i] = peak[i].max(pk);
            if w.stats().scares > 0 {
                scared[i] += 1;
                assert!(
                    w.events()
                        .iter()
                        .any(|e| e.kind == EventKind::Scared(ScareCause::TooFast))
                );
            }
        }
    }
    eprintln!(
        "scared episodes of {n}: fast+near {}, slow+near {}, fast+far {}; peak speeds {peak:?}",
        scared[0], scared[1], scared[2]
    );
    assert!(
        peak[0] > 0.4 && peak[1] < 0.2,
        "the arm tracked the oscillation: {peak:?}"
    );
    assert!(
        scared[0] as f64 > 0.6 * n as f64,
        "fast near the foot scares most users"
    );
    assert!(
        scared[1] == 0,
        "a robot slower than the comfort speed never scares by speed"
    );
    assert!(
        scared[2] * 3 < scared[0],
        "far from the foot scares are rarer"
    );
}

#[test]
fn an_unannounced_motion_scares_an_informative_user_and_an_inform_prevents_it() {
    let n = 30;
    let mut count = [0u32; 2];
    for seed in 0..n {
        for (i, tell) in [false, true].into_iter().enumerate() {
            let profile = UserProfile {
                speed: Speed::Quick,
                informative: true,
            };
            let mut w = world(
                profile,
                UserParams {
                    scare_rate_unannounced: 3.0,
                    ..Default::default()
                },
                Faults::default(),
                seed,
            );
            if tell {
                w.say(&Utterance::Inform {
                    text: "I will bring the shoe to your foot".into(),
                });
            }
            let centre = w.entry_ee_pose();
            oscillate(&mut w, centre, Vector3::y(), 0.05, 2.0, 5.0, |_| {});
            count[i] += w.stats().scares_unannounced.min(1);
        }
    }
    eprintln!(
        "unannounced scares: silent {}, informed {}",
        count[0], count[1]
    );
    assert!(count[0] > 10 && count[1] == 0, "{count:?}");
}

#[test]
fn a_robot_slower_than_the_user_likes_tires_them() {
    let profile = UserProfile {
        speed: Speed::Quick,
        informative: false,
    };
    let (mut fat, mut reactions) = ([0.0; 2], [0u32; 2]);
    for seed in 0..8 {
        for (i, omega) in [2.0, 7.0].into_iter().enumerate() {
            let mut w = world(
                profile,
                UserParams::default(),
                Faults::default(),
                100 + seed,
            );
            let home = w.home_pose();
            oscillate(&mut w, home, Vector3::y(), 0.05, omega, 25.0, |_| {});
            fat[i] += w.user_fatigue() / 8.0;
            reactions[i] += w.stats().fidgets + w.stats().drops;
        }
    }
    eprintln!(
        "mean fatigue slow {:.1} s, fast {:.1} s; fidgets+drops slow {}, fast {}",
        fat[0], fat[1], reactions[0], reactions[1]
    );
    assert!(fat[0] > 5.0 && fat[1] < 3.0, "{fat:?}");
    assert!(reactions[0] > reactions[1] + 3, "{reactions:?}");
}

#[test]
fn the_part_stays_within_its_bounds_and_finite() {
    let cfg = WorldConfig::default();
    let params = UserParams {
        fidget_rate_base: 0.3,
        drop_rate_base: 0.05,
        ..UserParams::default()
    };
    for seed in 0..3 {
        let mut w = world(QUIET, params, Faults::default(), seed);
        let centre = w.entry_ee_pose();
        let rest = w.part_rest_pose().translation.vector;
        let (lo, hi) = (cfg.part.bounds_min, cfg.part.bounds_max);
        oscillate(&mut w, centre, Vector3::y(), 0.04, 9.0, 40.0, |w| {
            let p = w.part_pose().translation.vector;
            assert!(p.iter().all(|x| x.is_finite()));
            assert!(
                (0..3).all(|i| p[i] >= lo[i] - 1e-12 && p[i] <= hi[i] + 1e-12),
                "{p}"
            );
            assert!((p - rest).norm() < 0.45, "foot {p} far from rest {rest}");
            assert!(w.part_velocity().norm() < 3.0);
        });
        let s = w.stats();
        assert!(
            s.scares + s.fidgets + s.drops > 0,
            "the user did something: {s:?}"
        );
    }
}

#[test]
fn perception_has_latency_noise_and_drop_outs() {
    let mut cfg = WorldConfig::default();
    cfg.perception.dropout_rate = 1.0;
    let mut w = World::new(cfg, QUIET, UserParams::calm(), Faults::default(), 3).unwrap();
    let mut truth: Vec<Vector3<f64>> = vec![w.part_pose().translation.vector];
    let (mut none, mut n, mut se, mut ne) = (0usize, 0usize, 0.0, 0usize);
    while w.time() < 60.0 {
        w.step(&Command::hold());
        truth.push(w.part_pose().translation.vector);
        let o = w.observe();
        n += 1;
        match o.part {
            None => none += 1,
            Some(m) => {
                let age = o.t - m.stamp;
                assert!((0.030 - 1e-9..=0.056).contains(&age), "age {age}");
                let k = (m.stamp / cfg.dt).round() as usize;
                se += (m.pose.translation.vector - truth[k]).norm_squared();
                ne += 1;
            }
        }
    }
    let std = (se / (3.0 * ne as f64)).sqrt();
    assert!(
        (std - cfg.perception.pos_sigma).abs() < 0.3 * cfg.perception.pos_sigma,
        "noise std {std}"
    );
    // Gilbert model: fraction of time in a burst = rate * mean / (1 + rate * mean) = 0.2.
    let frac = none as f64 / n as f64;
    assert!((frac - 0.2).abs() < 0.08, "drop-out fraction {frac}");
    let w2 = World::new(
        WorldConfig::default(),
        QUIET,
        UserParams::calm(),
        Faults::default(),
        3,
    )
    .unwrap();
    assert!(
        w2.observe().part.is_none(),
        "nothing seen before the first capture arrives"
    );
}

#[test]
fn an_injected_drop_out_burst_hides_the_part() {
    let faults = Faults {
        perception_dropout_burst: Some(DropoutBurst {
            start: 1.0,
            duration: 2.0,
        }),
        ..Faults::default()
    };
    let mut cfg = WorldConfig::default();
    cfg.perception.dropout_rate = 0.0;
    let mut w = World::new(cfg, QUIET, UserParams::calm(), faults, 1).unwrap();
    let (mut inside, mut outside) = (0, 0);
    while w.time() < 4.0 {
        w.step(&Command::hold());
        let t = w.time();
        let seen = w.observe().part.is_some();
        if (1.1..3.0).contains(&t) {
            inside += seen as u32;
        } else if t > 0.1 && !(0.99..3.1).contains(&t) {
            outside += (!seen) as u32;
        }
    }
    assert_eq!(inside, 0);
    assert_eq!(outside, 0);
}

fn run_scripted(w: &mut World, speed: f64, t_max: f64) -> Vec<Pose> {
    let mut s = Scripted::new(speed);
    let mut feet = Vec::new();
    while w.time() < t_max {
        let c = s.command(w);
        w.step(&c);
        if w.ticks().is_multiple_of(100) {
            feet.push(w.part_pose());
        }
    }
    feet
}

#[test]
fn the_world_is_deterministic_for_a_seed() {
    let mk = |seed| {
        world(
            UserProfile::default(),
            UserParams::default(),
            Faults::default(),
            seed,
        )
    };
    let (mut a, mut b, mut c) = (mk(7), mk(7), mk(8));
    let fa = run_scripted(&mut a, 0.2, 15.0);
    let fb = run_scripted(&mut b, 0.2, 15.0);
    let fc = run_scripted(&mut c, 0.2, 15.0);
    assert_eq!(fa, fb);
    assert_eq!(a.events(), b.events());
    assert_eq!(a.arm_state(), b.arm_state());
    assert_ne!(fa, fc);
}

#[test]
fn a_pulled_off_garment_is_held_out_for_a_new_grasp() {
    let params = UserParams {
        pull_off_prob: 1.0,
        pull_off_part_away_prob: 0.0,
        ..UserParams::calm()
    };
    let mut w = world(QUIET, params, Faults::default(), 2);
    run_scripted(&mut w, 0.2, 25.0);
    assert_eq!(w.stats().fits, 1);
    assert_eq!(w.stats().pull_offs, 1);
    assert_eq!(w.garment_place(), GarmentPlace::HeldByUser);
    assert!(!w.is_fitted());
    // The foot stayed: the shoe is held right in front of it, near the entry pose.
    let d = (w.grasp_pose().translation.vector - w.entry_ee_pose().translation.vector).norm();
    assert!(d < 0.04, "held {d} m from the entry pose");
    // Held at the foot, the shoe moves with it (a tick behind): the foot drifts and trembles, the
    // shoe keeps its place in front of it (standing still, it was entered by a fidgeting foot:
    // 3 cm here).
    let rel0 = w.part_pose().inverse() * w.garment_pose();
    let part0 = w.part_pose().translation.vector;
    let (mut moved, mut off) = (0.0f64, 0.0f64);
    for _ in 0..3000 {
        w.step(&Command::hold());
        if w.garment_place() != GarmentPlace::HeldByUser {
            break;
        }
        let rel = w.part_pose().inverse() * w.garment_pose();
        off = off.max((rel.translation.vector - rel0.translation.vector).norm());
        moved = moved.max((w.part_pose().translation.vector - part0).norm());
    }
    assert!(moved > 1e-3, "the foot should have moved: {moved} m");
    assert!(off < 1e-3, "the held shoe left the foot by {off} m");
}

#[test]
fn faults_fail_grasps_stick_the_gripper_and_make_the_part_jump() {
    // Two failed grasps, then success.
    let mut w = world(
        QUIET,
        UserParams::calm(),
        Faults {
            grasp_fails: 2,
            ..Faults::default()
        },
        4,
    );
    run_scripted(&mut w, 0.2, 40.0);
    assert!(
        w.stats().grasp_failures >= 2 && w.stats().grasps == 1,
        "{:?}",
        w.stats()
    );
    assert_eq!(w.last_grasp_failure(), Some(GraspFailure::Injected));
    assert!(w.is_fitted());
    // A stuck gripper never closes.
    let mut w = world(
        QUIET,
        UserParams::calm(),
        Faults {
            gripper_stuck: Some(0.0),
            ..Faults::default()
        },
        4,
    );
    run_scripted(&mut w, 0.3, 30.0);
    assert_eq!(w.gripper(), GripperState::Open);
    assert_eq!(w.stats().grasps, 0);
    assert!(w.events().iter().any(|e| e.kind == EventKind::GripperStuck));
    // The foot jumps during insertion: a force spike the executive must react to.
    let mut w = world(
        QUIET,
        UserParams::calm(),
        Faults {
            part_jumps_during_insertion: true,
            ..Faults::default()
        },
        4,
    );
    let mut s = Scripted::new(0.2);
    let mut fmax = 0.0f64;
    while w.time() < 25.0 && s.phase() != Phase::Open {
        let c = s.command(&w);
        fmax = fmax.max(w.step(&c).contact_force);
    }
    assert!(w.events().iter().any(|e| e.kind == EventKind::PartJumped));
    assert!(fmax > 10.0, "force spike {fmax}");
}

#[test]
fn no_nan_under_faults_and_bad_commands() {
    let faults = Faults {
        perception_dropout_burst: Some(DropoutBurst {
            start: 2.0,
            duration: 3.0,
        }),
        grasp_fails: 1,
        part_jumps_during_insertion: true,
        gripper_stuck: Some(12.0),
        blocked_at_depth: Some(0.5),
    };
    let mut w = world(UserProfile::default(), UserParams::default(), faults, 9);
    let mut s = Scripted::new(0.3);
    while w.time() < 30.0 {
        let mut c = s.command(&w);
        let k = w.ticks();
        if k.is_multiple_of(997) {
            c.arm = ArmCommand::Torques(Vector7::from_element(f64::NAN));
        } else if k.is_multiple_of(991) {
            c.arm = ArmCommand::Torques(Vector7::from_element(f64::INFINITY));
        } else if k.is_multiple_of(983) {
            let mut cc = CartesianCommand::hold(w.ee_pose());
            cc.pose.translation.vector.x = f64::NAN;
            c.arm = ArmCommand::Cartesian(cc);
        }
        if k.is_multiple_of(5000) {
            w.say(&Utterance::AskToHoldStill);
            w.say(&Utterance::AskToBringBack);
        }
        let r = w.step(&c);
        assert!(
            r.ee_speed.is_finite() && r.dist_to_part.is_finite() && r.contact_force.is_finite()
        );
        let o = w.observe();
        assert!(o.ee_pose.translation.vector.iter().all(|x| x.is_finite()));
        assert!(o.arm.q.iter().chain(o.arm.dq.iter()).all(|x| x.is_finite()));
        assert!(
            o.wrist_force
                .iter()
                .chain(o.tau_measured.iter())
                .all(|x| x.is_finite())
        );
        if let Some(m) = o.part {
            assert!(m.pose.translation.vector.iter().all(|x| x.is_finite()));
        }
        if let Some(d) = o.insertion_estimate {
            assert!((0.0..=1.0).contains(&d));
        }
    }
}

#[test]
fn bad_configurations_are_rejected_with_the_field_named() {
    let cfg = WorldConfig {
        dt: -1.0,
        ..Default::default()
    };
    let e = World::new(cfg, QUIET, UserParams::default(), Faults::default(), 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("dt"), "{e}");
    let mut cfg = WorldConfig::default();
    cfg.perception.latency_ticks = 10_000;
    let e = World::new(cfg, QUIET, UserParams::default(), Faults::default(), 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("latency"), "{e}");
    let e = World::new(
        WorldConfig::default(),
        QUIET,
        UserParams {
            pull_off_delay: [2.0, 1.0],
            ..Default::default()
        },
        Faults::default(),
        0,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("pull_off_delay"), "{e}");
    let mut cfg = WorldConfig::default();
    cfg.scene.part_rest.translation.vector.x = f64::NAN;
    assert!(World::new(cfg, QUIET, UserParams::default(), Faults::default(), 0).is_err());
}
