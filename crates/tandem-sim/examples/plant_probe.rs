//! Probe: how still the world's own controller holds the arm, at a given model error.
use tandem_sim::*;
fn main() {
    for x in [0.0, 0.15] {
        let mut cfg = WorldConfig::default();
        cfg.plant.model_error = x;
        let mut w = World::new(
            cfg,
            UserProfile::default(),
            UserParams::calm(),
            Faults::default(),
            1,
        )
        .unwrap();
        let p0 = w.ee_pose().translation.vector;
        let mut vmax: f64 = 0.0;
        for k in 0..2000 {
            w.step(&Command::hold());
            if k > 200 {
                vmax = vmax.max(w.ee_velocity().norm());
            }
        }
        let d = (w.ee_pose().translation.vector - p0).norm();
        println!(
            "x={x}: drift {d:.4} m, max speed after 0.2 s {vmax:.4} m/s, truth latency {}",
            w.plant_truth().latency_ticks
        );
    }
}
