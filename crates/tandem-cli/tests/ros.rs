//! `tandem ros exec` and `tandem ros sim` as two processes over loopback DDS, on the real binary:
//! a whole episode in lockstep; the robot killed in the middle of the insertion (the executive's
//! watchdog halts it, exit 3, log and bag complete); bad input refused with the file named; and
//! the bag of an in-process `tandem run --bag` read back by the independent `rosbags` library
//! and compared with the episode's log.
//!
//! Every child process is killed and reaped on every path ([`Proc`]'s drop) and every wait has
//! a limit. Each test that talks DDS has a domain of its own (`tandem_testkit::dds_domain`,
//! slots 0..=3 of this binary).

mod common;

use common::TempDir;
use serde_json::Value;
use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};
use tandem_ros::msg::Time;
use tandem_ros::sim_node::SimOutcome;

/// The episodes of this file run one at a time: the machine may have two cores, and the
/// real-time episode's 1 kHz loops (and its 50 ms watchdog) must not compete with a lockstep
/// episode's two processes or an in-process run.
static EPISODES: Mutex<()> = Mutex::new(());

fn one_episode_at_a_time() -> MutexGuard<'static, ()> {
    EPISODES.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A line on the test process's standard error handle (shown with or without `--nocapture`):
/// the measured figures.
fn note(text: &str) {
    let _ = writeln!(std::io::stderr(), "{text}");
}

/// A child process whose stdout and stderr go to files in the test's directory; killed (SIGKILL)
/// and reaped on drop, whatever path the test takes.
struct Proc {
    name: String,
    child: Child,
    out: PathBuf,
    err: PathBuf,
}

impl Proc {
    fn spawn(program: &Path, name: &str, dir: &Path, args: &[&str]) -> Proc {
        let out = dir.join(format!("{name}.stdout"));
        let err = dir.join(format!("{name}.stderr"));
        let child = Command::new(program)
            .args(args)
            .current_dir(dir)
            .stdin(Stdio::null())
            .stdout(File::create(&out).unwrap())
            .stderr(File::create(&err).unwrap())
            .spawn()
            .unwrap_or_else(|e| panic!("{name}: cannot start {}: {e}", program.display()));
        Proc {
            name: name.into(),
            child,
            out,
            err,
        }
    }

    /// The `tandem` binary with `args`.
    fn tandem(name: &str, dir: &Path, args: &[&str]) -> Proc {
        Proc::spawn(Path::new(env!("CARGO_BIN_EXE_tandem")), name, dir, args)
    }

    /// The exit status, or `None` while it runs.
    fn exited(&mut self) -> Option<ExitStatus> {
        self.child.try_wait().expect("try_wait")
    }

    /// Waits at most `limit` for the exit.
    fn wait_for(&mut self, limit: Duration) -> Option<ExitStatus> {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.exited() {
                return Some(s);
            }
            if t0.elapsed() >= limit {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Waits at most `limit` for the exit; fails the test (killing the process) after it.
    fn finish(&mut self, limit: Duration) -> ExitStatus {
        match self.wait_for(limit) {
            Some(s) => {
                let err = self.stderr();
                assert!(!err.contains("panicked"), "{} panicked:\n{err}", self.name);
                s
            }
            None => {
                self.kill();
                panic!(
                    "{} still running after {limit:?} (killed); stderr:\n{}",
                    self.name,
                    self.stderr()
                )
            }
        }
    }

    fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    fn stdout(&self) -> String {
        String::from_utf8_lossy(&std::fs::read(&self.out).unwrap_or_default()).into_owned()
    }

    fn stderr(&self) -> String {
        String::from_utf8_lossy(&std::fs::read(&self.err).unwrap_or_default()).into_owned()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Runs `tandem args` in `dir` for at most `limit`: (exit code, stdout, stderr); fails the test
/// on a panic or a timeout.
fn tandem(dir: &Path, args: &[&str], limit: Duration) -> (Option<i32>, String, String) {
    let mut p = Proc::tandem(&format!("tandem-{}", args.join("-")), dir, args);
    let s = p.finish(limit);
    (s.code(), p.stdout(), p.stderr())
}

/// Every line of an episode log, parsed (the test fails on one that does not parse).
fn read_log(path: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l)
                .unwrap_or_else(|e| panic!("{} line {}: {e}: {l:?}", path.display(), i + 1))
        })
        .collect()
}

fn kind(line: &Value) -> &str {
    line["kind"].as_str().unwrap_or_default()
}

/// `tandem bag info`: the rows of its topic table (topic, type, count), after checking exit 0
/// and that the header line counts messages.
fn bag_topics(dir: &Path, bag: &str) -> Vec<(String, String, u64)> {
    let (code, out, err) = tandem(dir, &["bag", "info", bag], Duration::from_secs(60));
    assert_eq!(code, Some(0), "bag info {bag}:\n{err}");
    assert!(out.contains(" messages"), "{out}");
    out.lines()
        .skip(2)
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f.len() == 3).then(|| (f[0].into(), f[1].into(), f[2].parse().unwrap_or(0)))
        })
        .collect()
}

fn assert_lists(topics: &[(String, String, u64)], topic: &str, ty: &str) -> u64 {
    let row = topics
        .iter()
        .find(|(t, _, _)| t == topic)
        .unwrap_or_else(|| panic!("{topic} not in the bag: {topics:?}"));
    assert_eq!(row.1, ty, "{topic}");
    row.2
}

/// Both nodes in lockstep for seed 1 to the end of the episode (about 60 s of wall time in a
/// debug build): the robot's verdict, the executive's exit code, log and bag agree.
///
/// The executive's watchdog is raised to 2 s (`--config`): in lockstep its floor is 200 ms, and
/// a debug build on a loaded two-core machine was measured to leave a 208 ms gap between two
/// joint states, which halts the episode (exit 3). The watchdog has a test of its own
/// ([`killing_the_robot_mid_insertion_halts_the_executive`]); this one is about the episode.
#[test]
fn two_processes_run_an_episode_to_its_end() {
    let d = TempDir::new("ros_two_processes");
    let domain = tandem_testkit::dds_domain(0).to_string();
    d.write(
        "slack.toml",
        "[watchdog]\njoint_states_ms = 2000.0\nwrench_ms = 2000.0\n",
    );
    let common = ["--seed", "1", "--domain", &domain, "--lockstep"];
    let _one = one_episode_at_a_time();
    let t0 = Instant::now();
    let mut sim = Proc::tandem(
        "sim",
        &d.0,
        &[&["ros", "sim"][..], &common, &["--log", "sim.jsonl"]].concat(),
    );
    let mut exec = Proc::tandem(
        "exec",
        &d.0,
        &[
            &["ros", "exec"][..],
            &common,
            &["--config", "slack.toml"],
            &["--log", "exec.jsonl", "--bag", "ep.mcap", "--quiet"],
        ]
        .concat(),
    );
    let exec_status = exec.finish(Duration::from_secs(400));
    // The robot ends on the executive's final status (or 3 s after the executive fell silent).
    let sim_status = sim.finish(Duration::from_secs(30));
    note(&format!(
        "two_processes_run_an_episode_to_its_end: both nodes took {:.1} s; exec {exec_status}, \
         sim {sim_status}; exec: {}",
        t0.elapsed().as_secs_f64(),
        exec.stdout().trim()
    ));

    let text = sim.stdout();
    let line = text.lines().last().unwrap_or_default();
    let outcome: SimOutcome = serde_json::from_str(line).unwrap_or_else(|e| {
        panic!(
            "the robot node printed {line:?} ({e}); stderr:\n{}",
            sim.stderr()
        )
    });
    assert_eq!(outcome.seed, 1);
    assert!(
        outcome.ended_by.starts_with("the executive finished"),
        "{outcome:?}\nexec stderr:\n{}",
        exec.stderr()
    );
    assert_eq!(outcome.evaluation.violations, 0, "{outcome:?}");
    assert_eq!(
        sim_status.code(),
        Some(if outcome.evaluation.fitted { 0 } else { 1 })
    );

    let log = read_log(&d.path("exec.jsonl"));
    assert_eq!(kind(&log[0]), "episode_start", "{:?}", log[0]);
    assert_eq!(log[0]["seed"], 1);
    let end = log.last().unwrap();
    assert_eq!(kind(end), "episode_end", "{end:?}");
    let fitted = end["fitted"].as_bool().unwrap();
    assert_eq!(
        exec_status.code(),
        Some(if fitted { 0 } else { 1 }),
        "the executive's exit code and its log's end {end}\n{}",
        exec.stderr()
    );
    assert_eq!(
        fitted, outcome.evaluation.fitted,
        "what the executive saw ({end}) and the robot's evaluator ({outcome:?})"
    );
    assert!(
        exec.stdout().contains("summary: seed 1: "),
        "{}",
        exec.stdout()
    );

    let topics = bag_topics(&d.0, "ep.mcap");
    let js = assert_lists(&topics, "/joint_states", "sensor_msgs/msg/JointState");
    let say = assert_lists(&topics, "/tts/say", "std_msgs/msg/String");
    let status = assert_lists(&topics, "/tandem/status", "std_msgs/msg/String");
    let span = end["t_sim"].as_f64().unwrap() - log[0]["t_sim"].as_f64().unwrap();
    assert!(
        (js as f64 - span * 100.0).abs() <= 3.0,
        "{js} joint states over {span:.3} s (100 Hz in the bag)"
    );
    let utterances = log.iter().filter(|l| kind(l) == "utterance").count() as u64;
    assert_eq!(say, utterances, "one /tts/say per utterance of the log");
    assert!(status >= 2, "{status} status messages");
}

/// The watchdog (joint states, ms) of the fallback attempt of
/// [`killing_the_robot_mid_insertion_halts_the_executive`].
const FALLBACK_WATCHDOG_MS: f64 = 250.0;

/// How one real-time attempt of [`killing_the_robot_mid_insertion_halts_the_executive`] ended.
enum KillAttempt {
    /// The robot was killed during an insertion and the executive exited: what the test checks.
    Killed {
        exec: Proc,
        status: ExitStatus,
        took: Duration,
        insert: Value,
    },
    /// The executive's watchdog halted the episode before any insertion while the robot was
    /// alive: this machine did not keep the real-time loop within the watchdog's limit.
    TooSlow(String),
}

/// Both nodes in real time on `domain` (the executive with `config`, if any); kills the robot
/// 300 ms into the first insertion and waits for the executive.
fn kill_mid_insertion(dir: &Path, domain: &str, tag: &str, config: Option<&str>) -> KillAttempt {
    let common = ["--seed", "1", "--domain", domain];
    let (sim_log, exec_log, bag) = (
        format!("sim-{tag}.jsonl"),
        format!("exec-{tag}.jsonl"),
        format!("ep-{tag}.mcap"),
    );
    let mut sim = Proc::tandem(
        &format!("sim-{tag}"),
        dir,
        &[&["ros", "sim"][..], &common, &["--log", &sim_log]].concat(),
    );
    let cfg: &[&str] = match config {
        Some(c) => &["--config", c],
        None => &[],
    };
    let mut exec = Proc::tandem(
        &format!("exec-{tag}"),
        dir,
        &[
            &["ros", "exec"][..],
            &common,
            cfg,
            &["--log", &exec_log, "--bag", &bag, "--quiet"],
        ]
        .concat(),
    );
    // The first insertion starts about 13 s into the episode (after the executive has learned).
    let log_path = dir.join(&exec_log);
    let t0 = Instant::now();
    let insert = loop {
        let text = std::fs::read_to_string(&log_path).unwrap_or_default();
        let lines: Vec<Value> = text
            .lines()
            .filter_map(|l| serde_json::from_str::<Value>(l).ok())
            .collect();
        if let Some(a) = lines.iter().find(|l| {
            kind(l) == "action" && l["action"].as_str().is_some_and(|a| a.contains("insert"))
        }) {
            break a.clone();
        }
        // Nothing has been killed yet. The robot may end first, on the executive's final
        // status: then the executive's end is read from its log.
        if exec.exited().is_some() || sim.exited().is_some() {
            let s = exec.finish(Duration::from_secs(30));
            let lines = read_log(&log_path);
            let detail = lines.last().map(|l| l["detail"].to_string());
            let robot_ok = sim.exited().is_none_or(|r| matches!(r.code(), Some(0 | 1)));
            if s.code() == Some(3)
                && robot_ok
                && detail
                    .as_deref()
                    .is_some_and(|d| d.contains("robot silent"))
            {
                return KillAttempt::TooSlow(format!(
                    "{} at t_sim {}; {}",
                    detail.unwrap_or_default(),
                    lines.last().map(|l| l["t_sim"].clone()).unwrap_or_default(),
                    exec.stdout().trim()
                ));
            }
            panic!(
                "an episode ended before an insertion: the executive ({s}):\n{}\nthe robot: \
                 {}{}\nlog:\n{text}",
                exec.stderr(),
                sim.stdout(),
                sim.stderr()
            );
        }
        assert!(
            t0.elapsed() < Duration::from_secs(240),
            "no insertion within 240 s; log:\n{text}"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    // Into the motion (an insertion takes seconds), then the robot dies.
    std::thread::sleep(Duration::from_millis(300));
    if exec.exited().is_some() {
        return KillAttempt::TooSlow(format!(
            "the executive ended during the insertion, before the kill: {}",
            exec.stdout().trim()
        ));
    }
    sim.kill();
    let killed = Instant::now();
    let status = exec.finish(Duration::from_secs(30));
    KillAttempt::Killed {
        took: killed.elapsed(),
        exec,
        status,
        insert,
    }
}

/// In real time: the robot node is killed (SIGKILL) in the middle of the insertion; the
/// executive halts with exit 3 within half a second of the kill (the watchdog's 50 ms and the
/// shutdown), says why, and leaves a complete log and bag.
///
/// A debug build on a loaded two-core machine does not always keep the 1 kHz loop of both
/// processes within 50 ms (the executive then halts by itself before the insertion: measured
/// gaps of 45–150 ms with other builds running). That first attempt is then reported and the
/// test is repeated with a watchdog of [`FALLBACK_WATCHDOG_MS`] (from a `--config` file), the
/// bound on the exit raised by as much.
#[test]
fn killing_the_robot_mid_insertion_halts_the_executive() {
    let d = TempDir::new("ros_kill_robot");
    let domain = tandem_testkit::dds_domain(1).to_string();
    let _one = one_episode_at_a_time();
    let fallback = d.write(
        "watchdog.toml",
        format!(
            "[watchdog]\njoint_states_ms = {FALLBACK_WATCHDOG_MS:.1}\nwrench_ms = {:.1}\n",
            2.0 * FALLBACK_WATCHDOG_MS
        ),
    );
    let name = "killing_the_robot_mid_insertion_halts_the_executive";
    let (attempt, watchdog_ms) = match kill_mid_insertion(&d.0, &domain, "default", None) {
        KillAttempt::TooSlow(why) => {
            note(&format!(
                "{name}: with the default 50 ms watchdog the executive halted before the kill \
                 (this machine did not keep real time): {why}; again with a watchdog of \
                 {FALLBACK_WATCHDOG_MS} ms"
            ));
            let cfg = fallback.to_str().unwrap();
            match kill_mid_insertion(&d.0, &domain, "fallback", Some(cfg)) {
                KillAttempt::TooSlow(why) => panic!(
                    "even with a {FALLBACK_WATCHDOG_MS} ms watchdog the executive halted \
                     before the kill: {why}"
                ),
                k => (k, FALLBACK_WATCHDOG_MS),
            }
        }
        k => (k, 50.0),
    };
    let KillAttempt::Killed {
        exec,
        status,
        took,
        insert,
    } = attempt
    else {
        unreachable!()
    };
    let bound = Duration::from_secs_f64((watchdog_ms + 450.0) / 1e3);
    note(&format!(
        "{name}: {} at t_sim {}; watchdog {watchdog_ms} ms; the executive exited ({status}) \
         {:.0} ms after the robot was killed (bound {:.0} ms); {}",
        insert["action"],
        insert["t_sim"],
        took.as_secs_f64() * 1e3,
        bound.as_secs_f64() * 1e3,
        exec.stdout().trim()
    ));
    assert_eq!(status.code(), Some(3), "{}", exec.stderr());
    assert!(
        took < bound,
        "the executive took {:.0} ms after the robot was killed to exit (watchdog \
         {watchdog_ms} ms, bound {:.0} ms)",
        took.as_secs_f64() * 1e3,
        bound.as_secs_f64() * 1e3
    );

    let tag = if watchdog_ms == 50.0 {
        "default"
    } else {
        "fallback"
    };
    let log = read_log(&d.path(&format!("exec-{tag}.jsonl")));
    let end = log.last().unwrap();
    assert_eq!(kind(end), "episode_end", "{end}");
    assert_eq!(end["fitted"], false);
    let detail = end["detail"].as_str().unwrap_or_default();
    let stderr = exec.stderr();
    for text in [detail, stderr.as_str()] {
        let at = text.find("robot silent for ").unwrap_or_else(|| {
            panic!("no \"robot silent for\" in {text:?} (log end {end}, stderr {stderr})")
        });
        let rest = &text[at + "robot silent for ".len()..];
        let ms: f64 = rest
            .split(' ')
            .next()
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("a duration after \"robot silent for\": {rest:?}"));
        assert!(rest.starts_with(&format!("{ms} ms")), "{rest:?}");
        assert!(
            ms >= watchdog_ms && ms < watchdog_ms + 450.0,
            "silent for {ms} ms: {text}"
        );
    }
    let inserts = log
        .iter()
        .filter(|l| kind(l) == "action" && l["step"] == insert["step"])
        .count();
    assert_eq!(inserts, 1, "the insertion is in the log");

    let bag = format!("ep-{tag}.mcap");
    let topics = bag_topics(&d.0, &bag);
    let js = assert_lists(&topics, "/joint_states", "sensor_msgs/msg/JointState");
    let t_end = end["t_sim"].as_f64().unwrap();
    assert!(
        js as f64 >= (t_end - 1.0) * 100.0 - 3.0,
        "{js} joint states in the bag for {t_end} s"
    );
    let (code, info, _) = tandem(&d.0, &["bag", "info", &bag], Duration::from_secs(60));
    assert_eq!(code, Some(0));
    assert!(
        info.lines().next().unwrap_or_default().contains("indexed"),
        "finished with its summary and index: {info}"
    );
}

/// Bad configurations, a robot with nobody to serve and an existing bag: exit 2, the file and
/// the fault named, no panic, nothing overwritten or left behind.
#[test]
fn bad_input_to_the_nodes_is_refused_with_the_file_named() {
    let d = TempDir::new("ros_bad_input");
    let domain = tandem_testkit::dds_domain(2).to_string();
    let limit = Duration::from_secs(60);
    for (name, toml, needles) in [
        (
            "malformed.toml",
            "[watchdog\njoint_states_ms = 50\n",
            &["line 1"][..],
        ),
        (
            "unknown.toml",
            "[watchdog]\njoint_state_ms = 80.0\n",
            &["unknown field", "joint_state_ms"][..],
        ),
        (
            "type.toml",
            "[rates]\njoint_states = \"fast\"\n",
            &["invalid type", "line 2"][..],
        ),
        (
            "watchdog.toml",
            "[watchdog]\njoint_states_ms = -5.0\n",
            &["watchdog.joint_states_ms", "1 ..= 600000 ms"][..],
        ),
        (
            "rate.toml",
            "[rates]\njoint_states = -100.0\n",
            &["rates.joint_states", "a rate in (0, 10000] Hz"][..],
        ),
        (
            "guard.toml",
            "[limits]\nguard_speed = 5.0\n",
            &["limits.guard_speed", "a speed in (0, 2] m/s"][..],
        ),
        (
            "distance.toml",
            "[limits]\nguard_distance = -1.0\n",
            &["limits.guard_distance", "a distance in [0, 2] m"][..],
        ),
    ] {
        d.write(name, toml);
        for node in ["exec", "sim"] {
            let (code, _, err) = tandem(
                &d.0,
                &["ros", node, "--config", name, "--domain", &domain],
                limit,
            );
            assert_eq!(code, Some(2), "ros {node} --config {name}: {err}");
            assert!(err.contains(name), "ros {node}: {name} not named in {err}");
            for n in needles {
                assert!(
                    err.contains(n),
                    "ros {node} --config {name}: {n:?} not in {err}"
                );
            }
        }
    }

    // A real-time priority out of SCHED_FIFO's range.
    for node in ["exec", "sim"] {
        for p in ["0", "100", "high"] {
            let (code, _, err) = tandem(
                &d.0,
                &["ros", node, "--rt-priority", p, "--domain", &domain],
                limit,
            );
            assert_eq!(code, Some(2), "ros {node} --rt-priority {p}: {err}");
            assert!(err.contains("--rt-priority"), "{err}");
        }
    }

    // A robot whose executive never comes.
    let t0 = Instant::now();
    let (code, out, err) = tandem(
        &d.0,
        &["ros", "sim", "--wait", "0.5", "--domain", &domain],
        limit,
    );
    let took = t0.elapsed();
    note(&format!(
        "bad_input_to_the_nodes_is_refused_with_the_file_named: ros sim --wait 0.5 alone \
         failed after {:.2} s",
        took.as_secs_f64()
    ));
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(
        err.contains(&format!(
            "no executive subscribed to /joint_states within 0.5 s (domain {domain})"
        )),
        "{err}"
    );
    assert!(took < Duration::from_secs(15), "{took:?}");
    assert!(out.is_empty(), "no verdict without an episode: {out}");

    // An existing bag is refused before anything is learned or written, by both commands.
    let bag = d.write("keep.mcap", b"precious, not a bag");
    for args in [
        &[
            "run",
            "--seed",
            "1",
            "--bag",
            "keep.mcap",
            "--log",
            "k.jsonl",
            "--quiet",
        ][..],
        &[
            "ros",
            "exec",
            "--domain",
            &domain,
            "--bag",
            "keep.mcap",
            "--log",
            "k.jsonl",
        ][..],
    ] {
        let t0 = Instant::now();
        let (code, _, err) = tandem(&d.0, args, limit);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        for n in ["--bag keep.mcap", "already exists", "--force"] {
            assert!(err.contains(n), "{args:?}: {n:?} not in {err}");
        }
        assert_eq!(std::fs::read(&bag).unwrap(), b"precious, not a bag");
        assert!(
            !d.path("k.jsonl").exists(),
            "{args:?}: the refusal left the --log file behind"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(15),
            "{args:?}: refused late"
        );
    }
}

/// The adaptive planner's flags of `tandem ros exec` are `tandem run`'s, checked by the same
/// code: without --adapt, out of range or naming a missing file they are refused (exit 2, the
/// flag or the file named) before any node is opened, anything learned or any log created.
#[test]
fn the_adaptive_flags_of_ros_exec_are_checked_before_anything_runs() {
    let d = TempDir::new("ros_adapt_flags");
    // Refused before the node: the domain is only there should one be opened after all.
    let domain = tandem_testkit::dds_domain(3).to_string();
    let limit = Duration::from_secs(60);
    // (A name in the test's directory: the helper names its output files after the arguments.)
    let missing = "nonexistent-reactions.json";
    for (args, needles) in [
        (
            &["--choice", "thompson"][..],
            &["--choice thompson", "--adapt"][..],
        ),
        (
            &["--learn-outcomes"],
            &["--learn-outcomes", "add --user-file"],
        ),
        (&["--reactions", "embedded"], &["--reactions", "--adapt"]),
        (&["--visits-to-come", "2"], &["--visits-to-come", "--adapt"]),
        (
            &["--adapt", "--no-ask", "--visits-to-come", "2"],
            &["--visits-to-come", "--no-ask"],
        ),
        (
            &["--adapt", "--visits-to-come", "-1"],
            &["--visits-to-come -1", "not a number of visits"],
        ),
        (
            &["--adapt", "--visits-to-come=NaN"],
            &["--visits-to-come NaN"],
        ),
        (
            &["--adapt", "--reactions", missing],
            &["--reactions", missing],
        ),
        (
            &["--adapt", "--choice", "kg"],
            &["--choice kg", "--reactions"],
        ),
        // One episode: the transitions to calibrate by are those of the --user-file.
        (
            &["--adapt", "--learn-outcomes"],
            &["--learn-outcomes", "--user-file"],
        ),
    ] {
        let mut all = vec!["ros", "exec", "--domain", &domain, "--log", "x.jsonl"];
        all.extend_from_slice(args);
        let t0 = Instant::now();
        let (code, out, err) = tandem(&d.0, &all, limit);
        assert_eq!(code, Some(2), "{args:?}: {out}{err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: {n:?} not in {err}");
        }
        assert!(
            !d.path("x.jsonl").exists() && !d.path("out").exists(),
            "{args:?}: a log or the primitives were written before the refusal"
        );
        assert!(
            !err.contains("tandem_exec: domain"),
            "{args:?}: a node was opened: {err}"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(15),
            "{args:?}: refused late"
        );
    }
}

/// `tandem run --bag` (in process), read back by `rosbags` (`tests/py/episode_bag.py`): the
/// speech, the status sequence and the joint states are those of the episode's log.
#[test]
fn the_bag_of_an_in_process_run_matches_its_log() {
    let Some(python) = tandem_testkit::python("the_bag_of_an_in_process_run_matches_its_log")
    else {
        return;
    };
    let d = TempDir::new("ros_bag_matches_log");
    let (code, out, err) = {
        let _one = one_episode_at_a_time();
        let t0 = Instant::now();
        let r = tandem(
            &d.0,
            &[
                "run", "--seed", "1", "--bag", "ep.mcap", "--log", "ep.jsonl", "--quiet",
            ],
            Duration::from_secs(300),
        );
        note(&format!(
            "the_bag_of_an_in_process_run_matches_its_log: tandem run took {:.1} s",
            t0.elapsed().as_secs_f64()
        ));
        r
    };
    assert!(matches!(code, Some(0 | 1)), "{out}{err}");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py/episode_bag.py");
    let bag = d.path("ep.mcap");
    let mut py = Proc::spawn(
        &python,
        "episode_bag",
        &d.0,
        &[script.to_str().unwrap(), bag.to_str().unwrap()],
    );
    let s = py.finish(Duration::from_secs(120));
    assert!(s.success(), "episode_bag.py: {s}\n{}", py.stderr());
    let got: Value = serde_json::from_str(&py.stdout()).expect("episode_bag.py prints JSON");

    let topics = got["topics"].as_object().unwrap();
    for (topic, ty) in [
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/tts/say", "std_msgs/msg/String"),
        ("/tandem/status", "std_msgs/msg/String"),
    ] {
        assert_eq!(topics[topic][0], ty, "{topic}");
    }

    let log = read_log(&d.path("ep.jsonl"));
    let ns = |l: &Value| Time::from_secs(l["t_sim"].as_f64().unwrap()).nanos();
    let said: Vec<(u64, String)> = log
        .iter()
        .filter(|l| kind(l) == "utterance")
        .map(|l| (ns(l), l["text"].as_str().unwrap().to_string()))
        .collect();
    let in_bag: Vec<(u64, String)> = got["say"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (m[0].as_u64().unwrap(), m[1].as_str().unwrap().to_string()))
        .collect();
    assert!(!said.is_empty());
    assert_eq!(in_bag, said, "/tts/say against the log's utterances");

    // The status carries each action as it starts (and again on a replan or the clock).
    let actions: Vec<(u64, String)> = log
        .iter()
        .filter(|l| kind(l) == "action")
        .map(|l| {
            (
                l["step"].as_u64().unwrap(),
                l["action"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let statuses = got["status"].as_array().unwrap();
    let mut seen: Vec<(u64, String)> = Vec::new();
    for s in statuses {
        let st = &s[1];
        if let Some(a) = st["action"].as_str() {
            let item = (st["index"].as_u64().unwrap(), a.to_string());
            if seen.last() != Some(&item) {
                seen.push(item);
            }
        }
    }
    assert_eq!(seen, actions, "the status's actions against the log's");
    let last = &statuses.last().unwrap()[1];
    let end = log.last().unwrap();
    assert_eq!(kind(end), "episode_end");
    assert_eq!(last["state"], "finished", "{last}");
    assert_eq!(last["fitted"], end["fitted"], "{last} vs {end}");
    assert_eq!(statuses.last().unwrap()[0].as_u64(), Some(ns(end)));

    // 100 Hz of joint states from the first tick to the last.
    let js = &got["joint_states"];
    let n = js[0].as_u64().unwrap();
    let span = end["t_sim"].as_f64().unwrap() - log[0]["t_sim"].as_f64().unwrap();
    assert!(
        (n as f64 - span * 100.0).abs() <= 3.0,
        "{n} joint states over {span:.3} s"
    );
    assert_eq!(topics["/joint_states"][1].as_u64(), Some(n));
}
