//! Writes the PPDDL text of triangle-tireworld problem N to stdout:
//! `cargo run --release -p tandem-mdp --example tireworld -- N > p0N.pddl`.

fn main() {
    let n = std::env::args()
        .nth(1)
        .and_then(|a| a.parse::<usize>().ok())
        .unwrap_or(0);
    if n == 0 {
        eprintln!("usage: tireworld N (N >= 1)");
        std::process::exit(2);
    }
    print!("{}", tandem_mdp::tireworld::triangle_tireworld(n));
}
