//! Prints the shape of a grounded task's conditions (which h_max evaluation applies):
//! `cargo run -p tandem-mdp --example conds -- DOMAIN [PROBLEM]`.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let Some(d) = a.first() else {
        eprintln!("usage: conds DOMAIN [PROBLEM]");
        std::process::exit(2);
    };
    let t = tandem_ppddl::load_files(d.as_ref(), a.get(1).map(|p| p.as_ref()))?;
    let obj = tandem_mdp::Objective::new(
        &t,
        tandem_mdp::Criterion::Reward,
        tandem_mdp::DeadEnds::Lexicographic,
    )?;
    let h = tandem_mdp::heuristic::HMax::new(&t, &obj);
    println!("conjunctive: {}", h.is_conjunctive());
    for act in &t.actions {
        if !matches!(
            act.pre,
            tandem_ppddl::Condition::Lits { .. } | tandem_ppddl::Condition::True
        ) {
            println!("{}: pre {:?}", act.name, act.pre);
        }
        for o in &act.outcomes {
            for e in &o.effects {
                if !matches!(
                    e.cond,
                    tandem_ppddl::Condition::Lits { .. } | tandem_ppddl::Condition::True
                ) {
                    println!("{}: effect cond {:?}", act.name, e.cond);
                }
            }
        }
    }
    println!("goal {:?}", t.goal);
    Ok(())
}
