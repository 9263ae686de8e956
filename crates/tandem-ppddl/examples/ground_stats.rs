//! Prints fact, action and outcome counts of PPDDL files:
//! `cargo run --example ground_stats -- FILE... DOMAIN,PROBLEM...` (`DESCRIBE=1` lists the task).
fn main() {
    for f in std::env::args().skip(1) {
        let t0 = std::time::Instant::now();
        let (d, p) = match f.split_once(',') {
            Some((d, p)) => (d, Some(std::path::Path::new(p))),
            None => (f.as_str(), None),
        };
        match tandem_ppddl::load_files(std::path::Path::new(d), p) {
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
