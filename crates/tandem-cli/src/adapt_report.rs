//! Printing `tandem experiment adapt`: one table per robot (per episode index), the per-profile
//! shares, the mismatch condition and the checks; `--json` prints the whole report on stdout.

use anyhow::Result;
use std::io::Write;
use std::process::ExitCode;
use tandem_exec::adapt::{AdaptReport, Condition};
use tandem_exec::user::UserModel;

fn print_condition(out: &mut dyn Write, c: &Condition) -> std::io::Result<()> {
    writeln!(out, "\n-- {} ({} people) --", c.name, c.visits.len())?;
    writeln!(
        out,
        "{:>7} {:>10} {:>7} {:>9} {:>7} {:>8} {:>7} {:>9}",
        "episode", "preferred", "scares", "unwanted", "asked", "success", "dur[s]", "top=true"
    )?;
    for r in &c.per_index {
        writeln!(
            out,
            "{:>7} {:>9.0}% {:>7.2} {:>9.2} {:>7.2} {:>7.0}% {:>7.1} {:>9}",
            r.episode,
            100.0 * r.preferred_share,
            r.scares,
            r.unwanted_informs,
            r.questions,
            100.0 * r.success,
            r.duration,
            r.top_correct
                .map(|x| format!("{:.0}%", 100.0 * x))
                .unwrap_or_else(|| "-".into())
        )?;
    }
    Ok(())
}

fn print_report(out: &mut dyn Write, rep: &AdaptReport) -> std::io::Result<()> {
    writeln!(
        out,
        "\n== Experiment adapt: learning the user (adaptive robot: {}, {}{}) ==",
        rep.choice,
        if rep.asking {
            format!(
                "asking; people answer truly {:.2}, vaguely {:.2}",
                rep.answers.0, rep.answers.1
            )
        } else {
            "not asking".to_string()
        },
        if rep.learn_outcomes {
            "; outcomes learned per person"
        } else {
            ""
        }
    )?;
    writeln!(
        out,
        "preferred = share of motions at the person's preferred speed; unwanted = informs to a non-informative person (not after repeated failures); asked = preference questions per visit (none with --no-ask); top=true = the belief's most probable profile is the person's at the episode's end"
    )?;
    for c in &rep.conditions {
        print_condition(out, c)?;
    }
    let adaptive = rep.conditions.first();
    let third = 2.min(adaptive.map_or(0, |c| c.per_index.len().saturating_sub(1)));
    writeln!(
        out,
        "\n-- per profile, episodes {} and later (adaptive / told / wrong) --",
        third + 1
    )?;
    writeln!(
        out,
        "{:<26} {:>22} {:>22} {:>20}",
        "profile",
        "preferred a/t/w",
        "scares a/t/w",
        format!("adaptive: off at {}", third + 1)
    )?;
    for m in UserModel::all() {
        let n = m.to_string();
        let r: Vec<_> = rep
            .conditions
            .iter()
            .map(|c| c.mean_from(third.min(c.per_index.len().saturating_sub(1)), Some(&n)))
            .collect();
        let (off, people) = adaptive.map_or((0, 0), |c| c.people_off(third, Some(&n)));
        let col = |f: &dyn Fn(&tandem_exec::adapt::IndexRow) -> String| {
            r.iter().map(f).collect::<Vec<_>>().join("/")
        };
        writeln!(
            out,
            "{:<26} {:>22} {:>22} {:>20}",
            n,
            col(&|x| format!("{:.0}%", 100.0 * x.preferred_share)),
            col(&|x| format!("{:.2}", x.scares)),
            format!("{off} of {people}")
        )?;
    }
    print_condition(out, &rep.mismatch)?;
    crate::experiment::print_checks(out, &rep.checks)
}

/// Prints the report (and JSON with `json`); exit 0 when every check holds, 1 otherwise.
pub fn finish(rep: &AdaptReport, json: bool, t0: std::time::Instant) -> Result<ExitCode> {
    let stdout = std::io::stdout();
    let stderr = std::io::stderr();
    if json {
        print_report(&mut stderr.lock(), rep)?;
        writeln!(stdout.lock(), "{}", serde_json::to_string_pretty(rep)?)?;
    } else {
        print_report(&mut stdout.lock(), rep)?;
    }
    let failed = rep.checks.iter().filter(|c| !c.passed).count();
    let mut e = stderr.lock();
    writeln!(e, "\ntotal wall time {:.1} s", t0.elapsed().as_secs_f64())?;
    if failed > 0 {
        writeln!(e, "{failed} check(s) failed")?;
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(crate::files::EXIT_VERDICT)
    })
}
