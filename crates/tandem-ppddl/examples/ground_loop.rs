//! Grounds a file repeatedly (for profiling): `cargo run --release --example ground_loop -- FILE N`.
fn main() {
    let mut args = std::env::args().skip(1);
    let (Some(f), n) = (
        args.next(),
        args.next()
            .and_then(|n| n.parse::<usize>().ok())
            .unwrap_or(1000),
    ) else {
        eprintln!("usage: ground_loop FILE [N]");
        std::process::exit(2);
    };
    let text = match std::fs::read_to_string(&f) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{f}: {e}");
            std::process::exit(2);
        }
    };
    let t0 = std::time::Instant::now();
    let mut facts = 0;
    for _ in 0..n {
        match tandem_ppddl::load_str(&text, &f, None) {
            Ok(t) => facts += t.facts.len(),
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        }
    }
    println!(
        "{:.1} us per load ({facts} facts in total)",
        t0.elapsed().as_secs_f64() * 1e6 / n as f64
    );
}
