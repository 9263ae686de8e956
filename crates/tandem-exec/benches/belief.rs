//! A belief update plus the next action choice of the adaptive planner (issue 12: ≤ 50 µs): the
//! evidence of an approach whose foot was withdrawn, with a "too fast!" heard, then the action
//! for the observed state, for each way of acting on the belief, with the hand-set model and with
//! the learned reaction table (`table+...`), and with preference questions (`...+ask`: the value
//! of asking is computed too, from the state's regret matrix); `build_planner`: the six profiles
//! solved, with and without the regret matrices questions need; `question_for_a_new_person`: the
//! question check at the uniform prior, its costliest case.
//!
//! Run: `cargo bench -p tandem-exec --bench belief`.

use tandem_exec::abstraction::Predicates;
use tandem_exec::belief::{AdaptConfig, AdaptivePlanner, Choice, Evidence, UserBelief};
use tandem_exec::symbolic::{FactMap, Memory};
use tandem_exec::user::Speed;
use tandem_ppddl::State;
use tandem_sim::UserRemark;

fn main() {
    divan::main();
}

struct Case {
    planner: AdaptivePlanner,
    action: usize,
    before: State,
    after: State,
}

fn case(choice: Choice, table: bool, ask: bool) -> Case {
    let cfg = AdaptConfig {
        choice,
        ask: ask.then(tandem_exec::belief::AskPolicy::default),
        reactions: if table {
            tandem_exec::belief::embedded_reactions()
        } else {
            None
        },
        ..AdaptConfig::default()
    };
    let mut planner = AdaptivePlanner::new(UserBelief::uniform(), cfg, 1).expect("planner");
    let task = planner.task().clone();
    let fm = FactMap::new(&task, &tandem_exec::task::TaskPackage::embedded()).expect("facts");
    let action = task
        .actions
        .iter()
        .position(|a| a.name == "approach_foot quick")
        .expect("approach_foot quick");
    let informed = Memory {
        informed: true,
        ..Memory::default()
    };
    let failed = Memory {
        failed: true,
        ..Memory::default()
    };
    let held = Predicates::with(
        &tandem_exec::task::TaskPackage::embedded(),
        &["shoe-grasped"],
    );
    let away = Predicates::with(
        &tandem_exec::task::TaskPackage::embedded(),
        &["shoe-grasped", "foot-away"],
    );
    let before = fm.to_state(&held, &informed);
    let after = fm.to_state(&away, &failed);
    // Warm the values and Q-rows of the states the bench visits (the executive's first visit
    // pays for them once per episode).
    planner.best_action(&after);
    planner.question(&after);
    Case {
        planner,
        action,
        before,
        after,
    }
}

/// `table+C`: with the embedded reaction table (`--reactions embedded`); `kg` needs it.
#[divan::bench(args = ["qmdp", "top", "thompson", "table+qmdp", "table+kg", "qmdp+ask"])]
fn update_and_choose(bencher: divan::Bencher, choice: &str) {
    let (table, choice) = match choice.strip_prefix("table+") {
        Some(c) => (true, c),
        None => (false, choice),
    };
    let (ask, choice) = match choice.strip_suffix("+ask") {
        Some(c) => (true, c),
        None => (false, choice),
    };
    let mut c = case(Choice::parse(choice).expect("choice"), table, ask);
    bencher.bench_local(|| {
        let ev = Evidence {
            action: c.action,
            before: &c.before,
            after: &c.after,
            motion: true,
            inform: false,
            speed: Some(Speed::Quick),
            near_user: true,
            heard: &[UserRemark::TooFast],
        };
        let note = c.planner.learn(&ev);
        divan::black_box(note);
        if ask {
            divan::black_box(c.planner.question(&c.after));
        }
        divan::black_box(c.planner.best_action(&c.after))
    });
}

/// Building the adaptive planner: the six profiles solved, and with questions on (`true`) the
/// regret matrices of every state they reach (36 policy evaluations), so that no question check
/// in a known state pays for one.
#[divan::bench(args = [false, true])]
fn build_planner(ask: bool) -> AdaptivePlanner {
    let cfg = AdaptConfig {
        ask: ask.then(tandem_exec::belief::AskPolicy::default),
        ..AdaptConfig::default()
    };
    AdaptivePlanner::new(UserBelief::uniform(), cfg, 1).expect("planner")
}

/// The question check where it costs most: a new person (the uniform prior) in the start state,
/// where every lookahead of k ≤ 6 answers is weighed for both questions
/// (`AdaptivePlanner::question`; the `update_and_choose` cases above reach a firm belief, where
/// the larger k are pruned).
#[divan::bench]
fn question_for_a_new_person(bencher: divan::Bencher) {
    let cfg = AdaptConfig {
        ask: Some(tandem_exec::belief::AskPolicy::default()),
        ..AdaptConfig::default()
    };
    let mut planner = AdaptivePlanner::new(UserBelief::uniform(), cfg, 1).expect("planner");
    let told = tandem_exec::planner::solve(tandem_exec::user::UserModel::default()).expect("solve");
    let start = told.store().state(told.init_id()).clone();
    planner.question(&start);
    bencher.bench_local(|| divan::black_box(planner.question(&start)));
}
