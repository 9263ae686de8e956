//! Prints fact, action and outcome counts of PPDDL files: `cargo run --example ground_stats -- FILE...`.
fn main() {
    for f in std::env::args().skip(1) {
        let t0 = std::time::Instant::now();
        match tandem_ppddl::load_files(std::path::Path::new(&f), None) {
            Ok(t) => {
                if std::env::var_os("DESCRIBE").is_some() {
                    print!("{}", t.describe());
                }
                let outcomes: usize = t.actions.iter().map(|a| a.outcomes.len()).sum();
                println!(
                    "{f}: {} facts, {} actions, {} outcomes, goal_reward {}, has_rewards {}, {:?} ({:.3} ms)",
                    t.facts.len(),
                    t.actions.len(),
                    outcomes,
                    t.goal_reward,
                    t.has_rewards,
                    t.metric,
                    t0.elapsed().as_secs_f64() * 1e3
                );
            }
            Err(e) => println!("{e}"),
        }
    }
}
