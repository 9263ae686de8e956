//! Comparing an observed outcome with the outcomes the planner predicted.
//!
//! For a ground action `a` applied in state `s`, the model predicts the successor distribution
//! P(s' | s, a) = sum of the probabilities of the outcomes of `a` that lead to `s'` (distinct outcomes
//! may lead to the same successor, so they are merged). The observed successor is *expected* if it
//! is the most probable one, *predicted* if it is another successor with non-zero probability, and
//! *unpredicted* otherwise. The executive replans whenever the outcome is not the expected one.

use tandem_ppddl::{State, Task};

/// One predicted successor of an action.
#[derive(Clone, Debug, PartialEq)]
pub struct Successor {
    /// The successor state.
    pub state: State,
    /// Its probability P(s' | s, a) (outcomes leading to the same state merged).
    pub prob: f64,
}

/// The verdict of comparing an observed outcome with the prediction.
#[derive(Clone, Debug, PartialEq)]
pub enum OutcomeMatch {
    /// The observed successor is the most probable predicted one.
    Expected {
        /// Its probability.
        prob: f64,
    },
    /// The observed successor was predicted, but is not the most probable one.
    Predicted {
        /// Its probability.
        prob: f64,
    },
    /// The observed successor was not predicted at all.
    Unpredicted,
}

impl OutcomeMatch {
    /// Whether the outcome is the expected one (no replanning needed).
    pub fn is_expected(&self) -> bool {
        matches!(self, OutcomeMatch::Expected { .. })
    }

    /// The probability the model gave to the observed successor (0 if unpredicted).
    pub fn prob(&self) -> f64 {
        match self {
            OutcomeMatch::Expected { prob } | OutcomeMatch::Predicted { prob } => *prob,
            OutcomeMatch::Unpredicted => 0.0,
        }
    }

    /// `expected`, `predicted` or `unpredicted`.
    pub fn label(&self) -> &'static str {
        match self {
            OutcomeMatch::Expected { .. } => "expected",
            OutcomeMatch::Predicted { .. } => "predicted",
            OutcomeMatch::Unpredicted => "unpredicted",
        }
    }
}

/// The successor distribution of action `action` (index into `task.actions`) in `s`, most probable
/// first (ties keep outcome order). Zero-probability outcomes are dropped.
pub fn successors(task: &Task, action: usize, s: &State) -> Vec<Successor> {
    let mut out: Vec<Successor> = Vec::new();
    let Some(a) = task.actions.get(action) else {
        return out;
    };
    for o in a.outcomes.iter().filter(|o| o.prob > 0.0) {
        let (next, _) = o.apply(s);
        match out.iter_mut().find(|x| x.state == next) {
            Some(x) => x.prob += o.prob,
            None => out.push(Successor {
                state: next,
                prob: o.prob,
            }),
        }
    }
    // Stable sort keeps the first-listed outcome ahead on ties.
    out.sort_by(|x, y| y.prob.total_cmp(&x.prob));
    out
}

/// Compares the observed successor with the predicted distribution (see the module doc).
pub fn compare(predicted: &[Successor], observed: &State) -> OutcomeMatch {
    match predicted.iter().position(|x| &x.state == observed) {
        Some(0) => OutcomeMatch::Expected {
            prob: predicted[0].prob,
        },
        Some(i) => {
            // A tie with the most probable successor also counts as expected.
            if (predicted[i].prob - predicted[0].prob).abs() < 1e-12 {
                OutcomeMatch::Expected {
                    prob: predicted[i].prob,
                }
            } else {
                OutcomeMatch::Predicted {
                    prob: predicted[i].prob,
                }
            }
        }
        None => OutcomeMatch::Unpredicted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_ppddl::{Condition, Effect, GroundAction, Metric, Outcome};

    fn eff(add: Vec<u32>, del: Vec<u32>) -> Effect {
        Effect {
            cond: Condition::True,
            add,
            del,
            reward: -1.0,
        }
    }

    fn task() -> Task {
        // facts: 0 = grasped, 1 = failed
        let a = GroundAction {
            name: "grasp_shoe slow".into(),
            schema: 0,
            args: vec!["slow".into()],
            pre: Condition::True,
            outcomes: vec![
                Outcome {
                    prob: 0.7,
                    effects: vec![eff(vec![0], vec![])],
                },
                Outcome {
                    prob: 0.2,
                    effects: vec![eff(vec![1], vec![])],
                },
                Outcome {
                    prob: 0.1,
                    effects: vec![eff(vec![1], vec![0])],
                },
            ],
        };
        Task {
            domain: "d".into(),
            problem: "p".into(),
            facts: vec!["(shoe-grasped)".into(), "(failed)".into()],
            actions: vec![a],
            init: State::empty(2),
            goal: Condition::True,
            goal_reward: 0.0,
            metric: Metric::MaximizeReward,
            has_rewards: true,
        }
    }

    #[test]
    fn merges_outcomes_with_the_same_successor_and_sorts() {
        let t = task();
        let s = State::empty(2);
        let succ = successors(&t, 0, &s);
        // Outcomes 2 and 3 both lead to {failed} from the empty state: merged to 0.3.
        assert_eq!(succ.len(), 2);
        assert!((succ[0].prob - 0.7).abs() < 1e-12 && succ[0].state.get(0));
        assert!((succ[1].prob - 0.3).abs() < 1e-12 && succ[1].state.get(1));
        assert!((succ.iter().map(|x| x.prob).sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn classifies_expected_predicted_unpredicted() {
        let t = task();
        let s = State::empty(2);
        let succ = successors(&t, 0, &s);
        let mut grasped = State::empty(2);
        grasped.set(0, true);
        let mut failed = State::empty(2);
        failed.set(1, true);
        let mut both = grasped.clone();
        both.set(1, true);
        assert!(compare(&succ, &grasped).is_expected());
        assert_eq!(compare(&succ, &failed).label(), "predicted");
        assert!((compare(&succ, &failed).prob() - 0.3).abs() < 1e-12);
        assert_eq!(compare(&succ, &both), OutcomeMatch::Unpredicted);
        assert_eq!(compare(&succ, &both).prob(), 0.0);
        // Unknown action index: no prediction, everything unpredicted.
        assert!(successors(&t, 9, &s).is_empty());
    }
}
