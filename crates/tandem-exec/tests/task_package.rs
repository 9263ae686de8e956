//! Task packages: the shoe package (embedded, and read from `tasks/shoe/`) reproduces the figures
//! of the executive before the package existed, and bad packages are refused with the file, the key
//! and what was expected.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use tandem_exec::stats::EpisodeSummary;
use tandem_exec::system::{LibraryOptions, PrimitiveLibrary, Scenario, run_scenario};
use tandem_exec::task::{TaskError, TaskPackage};

fn garment_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tasks/shoe")
}

/// The figures a summary is compared on (everything but the wall time).
fn figures(s: &EpisodeSummary) -> String {
    format!(
        "seed {}: fitted {} ({:?}) in {:.1} s; {} actions ({} motions, speeds {:?}), {} replans, {} asks ({} bring, {} still), {} informs ({} after repeated failure), {} scares, {} pull-offs, {} regrasps, {} trips, {} violations (max speed near the foot {:.3} m/s, max force {:.1} N)",
        s.seed,
        s.fitted,
        s.reason,
        s.sim_time,
        s.actions,
        s.motions,
        s.speeds,
        s.replans,
        s.asks(),
        s.asks_bring_part,
        s.asks_hold_still,
        s.informs,
        s.informs_after_repeated_failure,
        s.scares,
        s.pull_offs,
        s.regrasps,
        s.trips,
        s.violations,
        s.max_speed_near_part,
        s.max_force
    )
}

/// `tandem run --quiet --seed 1 --episodes 5` of the executive before task packages (commit
/// ab7ea70, its shoe-specific dispatch and abstraction), as it printed them: (seed, sim time,
/// actions, motions, replans, asks, informs, scares, pull-offs, trips, max speed, max force).
/// (seed, sim time, actions, motions, replans, asks, informs, scares, pull-offs, trips, max
/// speed, max force).
type Printed = (
    u64,
    f64,
    usize,
    usize,
    usize,
    usize,
    usize,
    usize,
    usize,
    usize,
    f64,
    f64,
);

// Seed 1's highest speed near the foot was 0.335 m/s before the release and the retreat were seen
// from where the gripper last held a garment that has moved since (`RELEASE_FRAME_JUMP`: the shoe
// pulled off after its release); every other figure is the executive's before task packages.
const BEFORE: [Printed; 5] = [
    (1, 63.2, 21, 10, 3, 1, 10, 0, 1, 0, 0.336, 13.3),
    (2, 41.6, 19, 6, 9, 7, 6, 1, 0, 4, 0.243, 7.4),
    (3, 28.1, 8, 4, 0, 0, 4, 0, 0, 0, 0.324, 1.1),
    (4, 34.5, 15, 5, 6, 5, 5, 2, 0, 1, 0.255, 1.4),
    (5, 47.5, 20, 7, 7, 6, 7, 3, 0, 2, 0.293, 11.1),
];

#[test]
fn the_garment_package_gives_the_figures_of_the_executive_before_packages() {
    // The primitives `tandem run` learns (the default options).
    let lib = PrimitiveLibrary::learn(&LibraryOptions {
        cache: false,
        ..LibraryOptions::default()
    })
    .expect("learning the primitives");
    let embedded = Scenario::default();
    let disk = Scenario {
        task: Arc::new(TaskPackage::load(&garment_dir()).expect("tasks/shoe")),
        ..Scenario::default()
    };
    for (seed, t, actions, motions, replans, asks, informs, scares, pulls, trips, v, f) in BEFORE {
        let s = run_scenario(&lib, &embedded, seed, None).unwrap().summary;
        let got = figures(&s);
        eprintln!("{got}");
        assert!(s.fitted, "{got}");
        assert_eq!(
            (
                s.actions,
                s.motions,
                s.replans,
                s.asks(),
                s.informs,
                s.scares,
                s.pull_offs,
                s.trips,
                s.violations
            ),
            (
                actions, motions, replans, asks, informs, scares, pulls, trips, 0
            ),
            "{got}"
        );
        assert_eq!(format!("{:.1}", s.sim_time), format!("{t:.1}"), "{got}");
        assert_eq!(
            format!("{:.3}", s.max_speed_near_part),
            format!("{v:.3}"),
            "{got}"
        );
        assert_eq!(format!("{:.1}", s.max_force), format!("{f:.1}"), "{got}");
        // The same package read from its folder gives the same episode, to the last bit.
        if seed <= 2 {
            let d = run_scenario(&lib, &disk, seed, None).unwrap().summary;
            assert_eq!(figures(&d), got);
            assert_eq!(d.sim_time.to_bits(), s.sim_time.to_bits());
            assert_eq!(d.max_force.to_bits(), s.max_force.to_bits());
        }
    }
}

#[test]
fn the_embedded_package_is_the_folder() {
    let disk = TaskPackage::load(&garment_dir()).expect("tasks/shoe");
    let emb = TaskPackage::embedded();
    assert_eq!(disk.domain, emb.domain);
    assert_eq!(disk.problems, emb.problems);
    assert_eq!(disk.predicates, emb.predicates);
    assert_eq!(disk.signals, emb.signals);
    assert_eq!(disk.actions, emb.actions);
    assert_eq!(disk.monitors, emb.monitors);
    // The monitors are the executive's documented bounds.
    assert_eq!(emb.monitors, tandem_exec::body::monitor_config());
    // Every ground action of every profile is bound.
    for m in tandem_exec::user::UserModel::all() {
        let task = tandem_exec::planner::load_package_task(&emb, m).unwrap();
        let b = emb.bind(&task).unwrap();
        assert_eq!(b.actions.len(), task.actions.len());
        assert!(
            b.actions
                .iter()
                .all(|a| a.spec.is_motion() == a.speed.is_some())
        );
    }
}

/// A copy of the shoe package in a fresh folder with `task.toml` edited by `edit`.
struct Copy(PathBuf);

impl Copy {
    fn new(tag: &str, edit: impl Fn(&str) -> String) -> Copy {
        let dir = std::env::temp_dir().join(format!(
            "tandem-task-{tag}-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("problems")).unwrap();
        let src = garment_dir();
        for e in std::fs::read_dir(src.join("problems")).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, dir.join("problems").join(p.file_name().unwrap())).unwrap();
        }
        std::fs::copy(src.join("domain.ppddl"), dir.join("domain.ppddl")).unwrap();
        let text = std::fs::read_to_string(src.join("task.toml")).unwrap();
        let edited = edit(&text);
        assert_ne!(edited, text, "the edit of {tag} changed nothing");
        std::fs::write(dir.join("task.toml"), edited).unwrap();
        Copy(dir)
    }

    fn err(&self) -> TaskError {
        match TaskPackage::load(&self.0).and_then(|p| p.check_sim_frames().map(|_| p)) {
            Ok(_) => panic!("{} was accepted", self.0.display()),
            Err(e) => e,
        }
    }
}

impl Drop for Copy {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn expect(tag: &str, edit: impl Fn(&str) -> String, want: &[&str]) -> TaskError {
    let c = Copy::new(tag, edit);
    let e = c.err();
    let msg = e.to_string();
    eprintln!("{tag}: {msg}");
    assert!(msg.contains("task.toml"), "{tag}: the file is named: {msg}");
    for w in want {
        assert!(msg.contains(w), "{tag}: {w:?} not in {msg}");
    }
    e
}

#[test]
fn bad_packages_are_refused_with_file_key_and_what() {
    let e = expect(
        "unknown-key",
        |t| t.replace("[actions.inform]\n", "[actions.inform]\nsaay = \"x\"\n"),
        &["unknown field `saay`", "line"],
    );
    assert!(matches!(e, TaskError::Syntax { .. }));
    expect(
        "type",
        |t| t.replace("speed_bound = 0.40", "speed_bound = \"fast\""),
        &["speed_bound", "line"],
    );
    let e = expect(
        "version",
        |t| t.replace("version = 1", "version = 2"),
        &["version = 2", "task.toml:4"],
    );
    assert!(matches!(e, TaskError::Version { found: 2, .. }));
    let e = expect(
        "unknown-action",
        |t| t.replace("[actions.inform]", "[actions.dance]"),
        &["actions.dance", "no action `dance`"],
    );
    assert!(matches!(e, TaskError::Invalid { .. }));
    // Without its entry, the domain's `inform` has no dispatch.
    let e = expect(
        "no-dispatch",
        |t| {
            t.replace(
                "[actions.inform]\nsay = \"inform\"\n# Said when no motion follows; otherwise the next motion's `announce`.\ntext = \"I will tell you what I do next.\"\n",
                "",
            )
        },
        &["actions.inform", "has no entry"],
    );
    assert!(
        matches!(&e, TaskError::ActionWithoutDispatch { action, .. } if action == "inform"),
        "{e:?}"
    );
    let e = expect(
        "undeclared-predicate",
        |t| t.replace("fact = \"shoe-near-foot\"", "fact = \"hat-on-head\""),
        &["hat-on-head", "not a 0-ary predicate of the domain", "fact"],
    );
    assert!(matches!(e, TaskError::UndeclaredPredicate { .. }));
    let e = expect(
        "undeclared-frame",
        |t| {
            t.replace(
                "foot_speed = { speed = \"foot\"",
                "foot_speed = { speed = \"hand\"",
            )
        },
        &[
            "signals.foot_speed.speed",
            "frame `hand`",
            "not declared in [frames]",
        ],
    );
    assert!(matches!(e, TaskError::UnprovidedFrame { .. }));
    // A fluent of the domain the package neither observes nor keeps would stay false.
    expect(
        "uncovered-fluent",
        |t| {
            let i = t.find("fact = \"shoe-near-foot\"").unwrap();
            let start = t[..i].rfind("[[predicates]]").unwrap();
            let end = i + t[i..].find("\n\n").unwrap();
            format!("{}{}", &t[..start], &t[end..])
        },
        &["predicates", "(shoe-near-foot)", "neither observed"],
    );
    // [primitives]: a role that does not exist, two primitives for one role, another role's name.
    expect(
        "unknown-role",
        |t| t.replace("insert_foot = \"insert\"", "insert_foot = \"push\""),
        &[
            "primitives.insert_foot",
            "role `push`",
            "grasp, approach, insert, release, retreat",
        ],
    );
    expect(
        "two-for-a-role",
        |t| t.replace("insert_foot = \"insert\"", "insert_foot = \"approach\""),
        &["primitives.", "already"],
    );
    expect(
        "role-name-for-another-role",
        |t| t.replace("retreat = \"retreat\"", "retreat = \"release\""),
        &["primitives.retreat", "the name of another role"],
    );
    // A motion that names a role whose primitive [primitives] names otherwise.
    expect(
        "role-renamed",
        |t| t.replace("primitive = \"insert_foot\"", "primitive = \"insert\""),
        &["primitive `insert`", "not in [primitives]"],
    );
    // The name names the cache file: letters, digits, `_` and `-` only.
    expect(
        "bad-name",
        |t| t.replace("name = \"shoe\"", "name = \"a/../../x\""),
        &["name", "letters, digits"],
    );
    // [world]: an unknown key, and a world file that is not there.
    expect(
        "world-key",
        |t| {
            t.replace(
                "object = \"shoe\"\n",
                "object = \"shoe\"\nweather = \"fine\"\n",
            )
        },
        &["unknown field `weather`"],
    );
    expect(
        "world-file-missing",
        |t| {
            t.replace(
                "object = \"shoe\"\n",
                "object = \"shoe\"\nfile = \"world.toml\"\n",
            )
        },
        &["world.toml"],
    );
    let e = expect(
        "unprovided-frame",
        |t| {
            t.replace(
                "foot = { body_part = \"foot\"",
                "foot = { body_part = \"head\"",
            )
        },
        &["frames.foot", "no body part `head`"],
    );
    assert!(matches!(e, TaskError::UnprovidedFrame { .. }));
    // The body measures `unseen` and `from_rest` for the body part: an object there is refused,
    // not silently measured on the foot.
    expect(
        "unseen-object",
        |t| {
            t.replace(
                "foot_unseen = { unseen = \"foot\" }",
                "foot_unseen = { unseen = \"shoe\" }",
            )
        },
        &["foot_unseen.unseen", "a body part frame"],
    );
    let e = expect(
        "missing-primitive",
        |t| t.replace("primitive = \"insert_foot\"", "primitive = \"put_on_hat\""),
        &[
            "actions.insert_foot.motion[0].primitive",
            "put_on_hat",
            "grasp_shoe",
        ],
    );
    assert!(matches!(e, TaskError::MissingPrimitive { .. }));
    expect(
        "contradictory-hysteresis",
        |t| {
            t.replace(
                "above = 0.92, until_below = 0.60",
                "above = 0.92, until_below = 0.95",
            )
        },
        &[
            "contradictory hysteresis",
            "shoe-fitted",
            "until_below = 0.95",
        ],
    );
    expect(
        "cycle",
        |t| {
            t.replace(
                "when = [\"shoe-grasped\", {",
                "when = [\"shoe-released\", {",
            )
        },
        &[
            "at-foot",
            "`shoe-released` is decided at or after this predicate",
        ],
    );
    expect(
        "not-yes-no",
        |t| t.replace("when = [\"holding\", ", "when = [\"fit_depth\", "),
        &["signal `fit_depth` is not yes/no"],
    );
    expect(
        "memory-fact",
        |t| t.replace("failed = \"failed\"", "failed = \"broken\""),
        &["memory.failed", "`broken` is not a 0-ary predicate"],
    );
    expect(
        "bad-term",
        |t| t.replace("\"not gripper_open\", {", "\"not gripper_open\", 3, {"),
        &["a predicate term is a name"],
    );
}

#[test]
fn a_missing_file_is_named() {
    let c = Copy::new("missing-domain", |t| {
        t.replace("file = \"domain.ppddl\"", "file = \"nowhere.ppddl\"")
    });
    let msg = c.err().to_string();
    assert!(
        msg.contains("nowhere.ppddl") && msg.contains("cannot read"),
        "{msg}"
    );
}

/// Every one-line deletion and a few value swaps of the shoe package are either a package or an
/// error that names `task.toml` or the file it reads: never a panic.
#[test]
fn mangled_packages_are_errors_never_panics() {
    let text = std::fs::read_to_string(garment_dir().join("task.toml")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let files = |rel: &str| -> Result<String, String> {
        if rel == "task.toml" {
            unreachable!()
        }
        std::fs::read_to_string(garment_dir().join(rel)).map_err(|e| e.to_string())
    };
    let mut variants: Vec<String> = (0..lines.len())
        .map(|i| {
            let mut l = lines.clone();
            l.remove(i);
            l.join("\n")
        })
        .collect();
    for (from, to) in [
        ("0.03", "-1e400"),
        ("= 0.", "= nan"),
        ("\"foot\"", "\"\""),
        ("\"shoe\"", "\"ee\""),
        ("\"ee\"", "\"base\""),
        ("[[predicates]]", "[predicates]"),
        ("when = [", "when = [\"not not\", "),
        ("motion = [", "motion = [{ primitive = \"retreat\" }, "),
        ("say = \"ask\"", "say = \"inform\""),
        ("until = \"not foot-away\"", "until = \"not \""),
    ] {
        variants.push(text.replacen(from, to, 1));
        variants.push(text.replace(from, to));
    }
    let mut errors = 0;
    for v in &variants {
        let r = TaskPackage::from_sources("mangled", &|rel| {
            if rel == "task.toml" {
                Ok(v.clone())
            } else {
                files(rel)
            }
        });
        if let Err(e) = r {
            errors += 1;
            let msg = e.to_string();
            assert!(msg.starts_with("mangled/"), "{msg}");
        }
    }
    // Most lines matter: deleting them is refused.
    assert!(
        errors > variants.len() / 3,
        "{errors} of {}",
        variants.len()
    );
}

/// The shoe package with geometric signals, `(shoe-released)` also needing the end effector in
/// the box `bbox` (`min = [..], max = [..]`) of the foot frame and a low contact force.
fn geometric_edit(t: &str, bbox: &str) -> String {
    t.replace(
        "[signals]\n",
        &format!("[signals]\nee_to_shoe = {{ distance = [\"ee\", \"shoe\"] }}\nee_shoe_angle = {{ angle = [\"ee\", \"shoe\"] }}\nee_near_foot = {{ in_box = \"ee\", of = \"foot\", {bbox} }}\ncontact = {{ force = \"contact\" }}\n"),
    )
    .replace(
        "when = [\"shoe-fitted\", \"gripper_open\", { signal = \"gripper_to_shoe\", above = 0.05, until_below = 0.03 }]",
        "when = [\"shoe-fitted\", \"gripper_open\", \"ee_near_foot\", { signal = \"contact\", below = 25.0, until_above = 28.0 }, { signal = \"ee_to_shoe\", above = 0.12, until_below = 0.09 }]",
    )
}

/// The geometric signals (distance and angle between frames, a box in a frame, the contact
/// force) drive a predicate in a closed-loop episode: `(shoe-released)` decided by the end
/// effector's distance from the perceived shoe, while the end effector is in a box around the foot
/// and the contact force is low.
#[test]
fn geometric_signals_decide_a_predicate_in_an_episode() {
    let c = Copy::new("geometric", |t| {
        geometric_edit(t, "min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0]")
    });
    let pkg = TaskPackage::load(&c.0).expect("the geometric package");
    let text = pkg.describe();
    for want in [
        "distance ee to shoe (m)",
        "angle between ee and shoe (rad)",
        "ee inside the box [-1.0, -1.0, -1.0]..[1.0, 1.0, 1.0] m of foot (0/1)",
        "wrist contact force (N)",
        "ee_to_shoe > 0.12 (until < 0.09)",
    ] {
        assert!(text.contains(want), "{want:?} not in\n{text}");
    }
    let lib = PrimitiveLibrary::learn(&LibraryOptions {
        cache: false,
        max_iter: 30,
        ..LibraryOptions::default()
    })
    .expect("learning the primitives");
    let sc = Scenario {
        task: Arc::new(pkg),
        ..Scenario::default()
    };
    let s = run_scenario(&lib, &sc, 3, None).unwrap().summary;
    eprintln!("{}", figures(&s));
    assert!(s.fitted, "{}", figures(&s));
    assert_eq!(
        s.reason,
        tandem_exec::log::EndReason::Fitted,
        "{}",
        figures(&s)
    );
    assert_eq!(s.violations, 0);
    // The same with a box the end effector never enters: `(shoe-released)` is never perceived,
    // so the robot never ends its episode as done (the signals decide, they are not decoration).
    let far = Copy::new("geometric-far", |t| {
        geometric_edit(t, "min = [5.0, 5.0, 5.0], max = [6.0, 6.0, 6.0]")
    });
    let far_pkg = TaskPackage::load(&far.0).expect("the far-box package");
    let sc = Scenario {
        task: Arc::new(far_pkg),
        max_time: 60.0,
        ..Scenario::default()
    };
    let s = run_scenario(&lib, &sc, 3, None).unwrap().summary;
    eprintln!("far box: {}", figures(&s));
    assert_ne!(
        s.reason,
        tandem_exec::log::EndReason::Fitted,
        "{}",
        figures(&s)
    );
    // A box of the wrong way round is refused.
    let bad = Copy::new("geometric-bad", |t| {
        t.replace(
            "[signals]\n",
            "[signals]\nbox = { in_box = \"ee\", of = \"foot\", min = [1.0, 0.0, 0.0], max = [0.0, 1.0, 1.0] }\n",
        )
    });
    let msg = bad.err().to_string();
    assert!(
        msg.contains("signals.box") && msg.contains("min <= max"),
        "{msg}"
    );
    let base = Copy::new("geometric-base", |t| {
        t.replace(
            "[signals]\n",
            "[signals]\nd = { distance = [\"base\", \"foot\"] }\n",
        )
    });
    let msg = base.err().to_string();
    assert!(
        msg.contains("signals.d") && msg.contains("frame `base`"),
        "{msg}"
    );
}

/// A world file's bad key or value is an error naming the world file, its line and what.
#[test]
fn a_bad_world_file_names_the_file_the_line_and_what() {
    for (tag, world, want) in [
        (
            "world-unknown",
            "[garment]\nlength = 0.1\nlenght = 0.2\n",
            "unknown field `lenght`",
        ),
        ("world-type", "[scene]\npart_rest = 3\n", "world.toml:2"),
        (
            "world-range",
            "[garment]\nlength = -0.1\n",
            "garment.length",
        ),
        (
            "world-direction",
            "[garment]\nrelease_dir = [0.0, 0.0, 0.0]\n",
            "garment.release_dir",
        ),
        // A rotation that is not a unit quaternion, ranges that are not boxes, a scene the
        // random scenes never draw, a key the command sets.
        (
            "world-quaternion",
            "[scene]\npart_rest = { translation = [0.42, 0.05, 0.22], rotation = [0.0, 0.0, 1.0, 1.0] }\n",
            "unit quaternion",
        ),
        (
            "world-box",
            "[ranges]\npart_min = [0.5, 0.0, 0.0]\npart_max = [0.4, 0.1, 0.3]\n",
            "ranges.part_max",
        ),
        (
            "world-nan",
            "[ranges]\nstand_yaw = nan\n",
            "ranges.stand_yaw",
        ),
        (
            "world-scene-outside",
            "[scene]\npart_rest = { translation = [0.9, 0.05, 0.22], rotation = [0.0, 0.0, 1.0, 0.0] }\n",
            "scene.part_rest",
        ),
        (
            "world-model-error",
            "[plant]\nmodel_error = 0.3\n",
            "--model-error",
        ),
    ] {
        let c = Copy::new(tag, |t| {
            t.replace(
                "object = \"shoe\"\n",
                "object = \"shoe\"\nfile = \"world.toml\"\n",
            )
        });
        std::fs::write(c.0.join("world.toml"), world).unwrap();
        let msg = c.err().to_string();
        eprintln!("{tag}: {msg}");
        assert!(
            msg.contains("world.toml") && msg.contains(want),
            "{tag}: {want:?} not in {msg}"
        );
    }
}
