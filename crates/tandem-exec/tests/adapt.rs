//! Learning the user, end to end in the simulated world: the belief moves toward the person's
//! true profile from what the robot perceives, the planner acts on it, and the log says why.

mod common;

use common::lib;
use tandem_exec::belief::{AdaptConfig, AdaptivePlanner, UserBelief, profile_index};
use tandem_exec::log::Record;
use tandem_exec::system::{Scenario, run_scenario_with};
use tandem_exec::user::{Speed, UserModel};

#[test]
fn a_slow_user_told_quick_is_found_out_within_one_episode() {
    // The speed experiment's mismatch: the robot was told "quick", the person likes "slow". With
    // the told profile held at 0.5, one episode is enough to believe "slow" and run it: quick
    // motions near the foot of a slow person draw withdrawals and "too fast!".
    let slow = UserModel {
        speed: Speed::Slow,
        informative: true,
    };
    let quick = UserModel {
        speed: Speed::Quick,
        informative: true,
    };
    let sc = Scenario {
        user_model: quick,
        user_true: slow,
        ..Scenario::default()
    };
    // Reactions alone (no questions: `--no-ask`).
    let cfg = AdaptConfig {
        ask: None,
        ..AdaptConfig::default()
    };
    for seed in [1, 2, 3] {
        let prior = UserBelief::told(quick, 0.5);
        let mut ad = AdaptivePlanner::new(prior, cfg.clone(), seed).unwrap();
        let out = run_scenario_with(lib(), &sc, seed, None, Some(&mut ad)).unwrap();
        let b = ad.belief();
        // The told profile has lost most of its 0.5 and slow is on top.
        let slow_p = b.speed_marginal()[0];
        assert!(
            b.top().0.speed == Speed::Slow && slow_p > 0.5 && b.p[profile_index(quick)] < 0.3,
            "seed {seed}: {}",
            b.describe(6)
        );
        // Every belief change is logged with its reason, and the episode start says it learns.
        let beliefs: Vec<&Record> = out
            .log
            .iter()
            .map(|l| &l.record)
            .filter(|r| matches!(r, Record::Belief { .. }))
            .collect();
        assert!(!beliefs.is_empty(), "seed {seed}: no belief record");
        assert!(
            beliefs
                .iter()
                .any(|r| matches!(r, Record::Belief { why, .. } if !why.is_empty()))
        );
        match &out.log[0].record {
            Record::EpisodeStart { user_model, .. } => {
                assert!(user_model.starts_with("learning"), "{user_model}")
            }
            r => panic!("first record {r:?}"),
        }
    }
}

#[test]
fn a_told_planner_logs_no_belief_but_what_it_hears() {
    // With adaptation off the robot still records what the user said (a sensor channel), but
    // holds no belief and the episode start names the told profile.
    let sc = Scenario {
        user_true: UserModel {
            speed: Speed::Medium,
            informative: false,
        },
        ..Scenario::default()
    };
    let out = tandem_exec::system::run_scenario(lib(), &sc, 5, None).unwrap();
    assert!(
        !out.log
            .iter()
            .any(|l| matches!(l.record, Record::Belief { .. })),
        "a told planner holds no belief"
    );
    match &out.log[0].record {
        Record::EpisodeStart { user_model, .. } => assert_eq!(user_model, "medium,informative"),
        r => panic!("first record {r:?}"),
    }
    // An informative-told robot informs a non-informative person, who says so.
    assert!(
        out.log.iter().any(|l| matches!(&l.record,
            Record::Heard { remark, .. } if remark == "no_need_to_tell")),
        "no remark heard"
    );
}

#[test]
fn an_asking_robot_asks_a_new_person_and_not_a_known_one() {
    // Questions (the default): from the uniform prior the answer is worth more than the question, so the robot
    // asks how fast to move before its first motion, hears the answer and acts on it; once it
    // is sure of the person (a belief near certainty), it asks nothing.
    use tandem_exec::belief::AskPolicy;
    let quick = UserModel {
        speed: Speed::Quick,
        informative: false,
    };
    let sc = Scenario {
        user_true: quick,
        ..Scenario::default()
    };
    let cfg = AdaptConfig {
        ask: Some(AskPolicy::default()),
        ..AdaptConfig::default()
    };
    let mut asked_and_right = 0;
    for seed in [1, 2, 3, 4] {
        let mut ad = AdaptivePlanner::new(UserBelief::uniform(), cfg.clone(), seed).unwrap();
        let out = run_scenario_with(lib(), &sc, seed, None, Some(&mut ad)).unwrap();
        let recs: Vec<&Record> = out.log.iter().map(|l| &l.record).collect();
        let first_q = recs
            .iter()
            .position(|r| matches!(r, Record::Question { question, .. } if question == "speed"));
        let first_motion = recs
            .iter()
            .position(|r| matches!(r, Record::Action { primitives, .. } if !primitives.is_empty()));
        let (Some(q), Some(m)) = (first_q, first_motion) else {
            panic!("seed {seed}: no speed question or no motion");
        };
        assert!(q < m, "seed {seed}: asked after the first motion");
        // The answer is heard and the belief record says what it taught.
        assert!(
            recs[q..m].iter().any(
                |r| matches!(r, Record::Heard { remark, .. } if remark.starts_with("answer_"))
            ),
            "seed {seed}: no answer heard"
        );
        assert!(recs[q..m].iter().any(
            |r| matches!(r, Record::Belief { why, .. } if why.iter().any(|w| w.contains("asked about speed")))
        ));
        assert!(out.summary.questions >= 1 && out.summary.questions <= 4);
        if ad.belief().top().0.speed == Speed::Quick {
            asked_and_right += 1;
        }
    }
    assert!(asked_and_right >= 3, "{asked_and_right} of 4 believe quick");
    // A person the robot is sure of is not asked.
    let mut sure = AdaptivePlanner::new(UserBelief::told(quick, 0.999), cfg, 9).unwrap();
    let out = run_scenario_with(lib(), &sc, 9, None, Some(&mut sure)).unwrap();
    assert_eq!(out.summary.questions, 0);
    assert!(
        !out.log
            .iter()
            .any(|l| matches!(l.record, Record::Question { .. }))
    );
}
