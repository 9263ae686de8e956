//! Measures the simulated user's reactions when the teacher's demonstrations are replayed at the
//! three speeds (duration factors 1.6 / 1.0 / 0.6, as the executive uses), for every speed
//! preference: the share of episodes in which the foot was withdrawn during approach_foot and
//! during insert_foot, fidgets/drops, fits, pull-offs. Compare with the planner's model in
//! tasks/shoe/domain.ppddl.
//!
//! `cargo run --release -p tandem-sim --example reaction_table [episodes]`

use rand::SeedableRng;
use rand::rngs::SmallRng;
use tandem_sim::scripted::DemoReplay;
use tandem_sim::*;

const FACTORS: [(&str, f64); 3] = [("slow", 1.6), ("medium", 1.0), ("quick", 0.6)];

#[derive(Default, Clone, Copy)]
struct Tally {
    away_approach: u32,
    away_insert: u32,
    tired: u32,
    fitted: u32,
    pulled: u32,
}

fn episode(pref: Speed, informative: bool, factor: f64, seed: u64) -> Tally {
    let cfg = WorldConfig::with_random_scene(seed);
    let profile = UserProfile {
        speed: pref,
        informative,
    };
    let mut w = World::new(cfg, profile, UserParams::default(), Faults::default(), seed).unwrap();
    let teacher = Teacher::new(TeacherConfig::default(), cfg.garment, home_pose()).unwrap();
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut tally = Tally::default();
    for prim in Primitive::ALL {
        let mut demo = teacher.demonstrate(prim, &cfg.scene, &mut rng).unwrap();
        // The demonstration starts where the arm is (the teacher starts from the nominal home).
        let off = w.ee_pose().translation.vector - demo.pos[0];
        for (k, p) in demo.pos.iter_mut().enumerate() {
            let fade = 1.0 - k as f64 / (demo.t.len() - 1) as f64;
            *p += off * fade;
        }
        if informative {
            w.say(&Utterance::Inform {
                text: prim.name().into(),
            });
        }
        let scares_before = w.stats().scares;
        let r = DemoReplay {
            demo: &demo,
            t0: w.time(),
            factor,
        };
        let mut gripper = GripperCommand::Keep;
        if prim == Primitive::Release {
            gripper = GripperCommand::Open;
        }
        while !r.done(w.time()) {
            let c = Command::cartesian(r.command(w.time())).with_gripper(gripper);
            gripper = GripperCommand::Keep;
            w.step(&c);
        }
        for _ in 0..300 {
            let c = Command::cartesian(r.command(w.time()));
            let g = if prim == Primitive::Grasp {
                GripperCommand::Close
            } else {
                GripperCommand::Keep
            };
            w.step(&c.with_gripper(g));
        }
        let scared = w.stats().scares > scares_before;
        if std::env::var("DEBUG").is_ok() {
            eprintln!(
                "{seed} {}: place {:?} fitted {} ins {:?} foot {:?} force {:.1}",
                prim.name(),
                w.garment_place(),
                w.is_fitted(),
                w.insertion(),
                w.part_mode(),
                w.contact_force()
            );
        }
        match prim {
            Primitive::Approach => tally.away_approach += scared as u32,
            Primitive::Insert => tally.away_insert += scared as u32,
            _ => {}
        }
        if prim == Primitive::Release {
            tally.fitted += (w.garment_place() == GarmentPlace::OnPart && w.is_fitted()) as u32;
        }
    }
    for _ in 0..3000 {
        w.step(&Command::hold());
    }
    tally.pulled += (w.stats().pull_offs > 0) as u32;
    tally.tired += (w.stats().fidgets + w.stats().drops > 0) as u32;
    tally
}

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100);
    println!(
        "{n} episodes per cell (informative user, informed before each motion); shares of episodes"
    );
    println!(
        "{:<8} {:<8} {:>10} {:>10} {:>8} {:>8} {:>8}",
        "user", "robot", "away@appr", "away@ins", "tired", "fitted", "pulled"
    );
    for pref in [Speed::Slow, Speed::Medium, Speed::Quick] {
        for (name, f) in FACTORS {
            let mut t = Tally::default();
            for s in 0..n {
                let e = episode(pref, true, f, s);
                t.away_approach += e.away_approach;
                t.away_insert += e.away_insert;
                t.tired += e.tired;
                t.fitted += e.fitted;
                t.pulled += e.pulled;
            }
            let r = |x: u32| x as f64 / n as f64;
            println!(
                "{:<8} {:<8} {:>10.2} {:>10.2} {:>8.2} {:>8.2} {:>8.2}",
                format!("{pref:?}").to_lowercase(),
                name,
                r(t.away_approach),
                r(t.away_insert),
                r(t.tired),
                r(t.fitted),
                r(t.pulled)
            );
        }
    }
}
