//! The second shipped task, a hat put on a seated person's head (tasks/hat), runs end to end
//! through the same executive as the shoe: its own domain, primitives learned from the teacher in
//! its own world (the head and the hat of tasks/hat/world.toml), the paper's recovery with
//! replanning against the fixed plan, and no safety violation.

use std::path::PathBuf;
use std::sync::Arc;
use tandem_exec::experiments::{ExperimentKind, conditions};
use tandem_exec::system::{LibraryOptions, PrimitiveLibrary, Scenario, run_scenario};
use tandem_exec::task::TaskPackage;

fn hat_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tasks/hat")
}

fn hat() -> Arc<TaskPackage> {
    TaskPackage::embedded_named("hat").expect("the hat package is embedded")
}

/// The hat's primitives as `tandem run --task hat` learns them (the default options).
fn lib() -> &'static PrimitiveLibrary {
    static LIB: std::sync::OnceLock<PrimitiveLibrary> = std::sync::OnceLock::new();
    LIB.get_or_init(|| {
        let opts = LibraryOptions {
            cache: false,
            ..LibraryOptions::default()
        }
        .for_task(&hat());
        PrimitiveLibrary::learn(&opts).expect("learning the hat's primitives")
    })
}

#[test]
fn the_embedded_hat_is_the_folder_and_names_its_own_models() {
    let disk = TaskPackage::load(&hat_dir()).expect("tasks/hat");
    assert_eq!(disk.describe().lines().skip(1).collect::<Vec<_>>(), {
        let e = hat().describe();
        e.lines().skip(1).map(str::to_string).collect::<Vec<_>>()
    });
    let w = disk.world.as_ref().expect("the hat has a simulated world");
    assert_eq!((w.body_part.as_str(), w.object.as_str()), ("head", "hat"));
    // The world file changed the simulation: the head's crown is above the foot's height (0.22 m),
    // the hat is shallower than a shoe.
    assert!(w.config.scene.part_rest.translation.z > 0.25);
    assert!(w.config.garment.length < 0.15);
    let names = tandem_exec::skills::ModelNames::of_task(&disk);
    assert_eq!(
        names.frames,
        ["base".to_string(), "head".into(), "hat".into()]
    );
    assert_eq!(lib().to_set().names().len(), 5);
    assert!(lib().to_set().names().contains(&"lower_hat"));
}

#[test]
fn the_hat_goes_on_with_the_default_seed() {
    let sc = Scenario {
        task: hat(),
        ..Scenario::default()
    };
    let s = run_scenario(lib(), &sc, 1, None).unwrap().summary;
    assert!(s.ground_truth && s.fitted, "{s:?}");
    assert_eq!(s.violations, 0, "{s:?}");
    assert!(s.motions >= 4, "grasp, bring over, lower, let go: {s:?}");
}

#[test]
fn replanning_recovers_the_hat_and_the_fixed_plan_does_not() {
    // The recovery experiment's two conditions (the person takes the hat off after the release
    // with probability 0.4), on 12 seeded random scenes.
    let rows = conditions(ExperimentKind::Recovery);
    let (mut fitted, mut violations) = ([0usize; 2], 0usize);
    for (c, row) in rows.iter().take(2).enumerate() {
        let sc = Scenario {
            task: hat(),
            ..row.clone()
        };
        for seed in 1..=12 {
            let s = run_scenario(lib(), &sc, seed, None).unwrap().summary;
            fitted[c] += usize::from(s.fitted);
            violations += s.violations;
        }
    }
    eprintln!(
        "hat recovery, 12 seeds: replanning {} fitted, fixed plan {}",
        fitted[0], fitted[1]
    );
    assert!(fitted[0] >= 11, "replanning: {} of 12", fitted[0]);
    assert!(fitted[1] <= 7, "the fixed plan: {} of 12", fitted[1]);
    assert_eq!(violations, 0);
}
