//! Generator of the IPPC 2008 triangle-tireworld family (Little & Thiébaux, "Probabilistic
//! planning vs. replanning", ICAPS 2007 workshop), written from the structure of the competition's
//! problem files: problem n has a (2n+1) x (2n+1) grid of locations l-i-j of which the triangle
//! i + j <= 2n + 2 is used. The car starts at l-1-1 and must reach l-1-(2n+1) along roads where each
//! move gets a flat tyre with probability 1/2; spares lie at every location of the even rows and at
//! the ends of the odd rows, none on the short road along row 1, so the only plan that never gets
//! stuck takes the long way round.

use std::fmt::Write as _;

/// The domain part of the triangle-tireworld files (identical for every problem).
pub const DOMAIN: &str = "(define (domain triangle-tire)
  (:requirements :typing :strips :equality :probabilistic-effects :rewards)
  (:types location)
  (:predicates (vehicle-at ?loc - location)
\t       (spare-in ?loc - location)
\t       (road ?from - location ?to - location)
\t       (not-flattire) (hasspare))
  (:action move-car
    :parameters (?from - location ?to - location)
    :precondition (and (vehicle-at ?from) (road ?from ?to) (not-flattire))
    :effect (and (vehicle-at ?to) (not (vehicle-at ?from))
\t\t (probabilistic 0.5 (not (not-flattire)))))
  (:action loadtire
    :parameters (?loc - location)
    :precondition (and (vehicle-at ?loc) (spare-in ?loc))
    :effect (and (hasspare) (not (spare-in ?loc))))
  (:action changetire
    :precondition (hasspare)
    :effect (and (not (hasspare)) (not-flattire)))

)
";

/// PPDDL text (domain and problem) of triangle-tireworld problem `n` (n >= 1), `pNN`.
pub fn triangle_tireworld(n: usize) -> String {
    let n = n.max(1);
    let m = 2 * n + 1;
    let l = |i: usize, j: usize| format!("l-{i}-{j}");
    let mut objects = Vec::new();
    for i in 1..=m {
        for j in 1..=m {
            objects.push(l(i, j));
        }
    }
    let mut init = String::from("(vehicle-at l-1-1)");
    let road = |s: &mut String, a: String, b: String| {
        let _ = write!(s, "(road {a} {b})");
    };
    let spare = |s: &mut String, a: String| {
        let _ = write!(s, "(spare-in {a})");
    };
    for i in (1..=m).step_by(2) {
        // Roads along odd row i.
        for j in 1..=(m - i) {
            road(&mut init, l(i, j), l(i, j + 1));
        }
        // Between even row i-1 and odd row i: only at odd columns.
        if i >= 3 {
            let w = m - i + 1;
            for j in (1..=w).step_by(2) {
                road(&mut init, l(i - 1, j), l(i, j));
            }
            for j in (1..=w).step_by(2) {
                road(&mut init, l(i, j), l(i - 1, j + 1));
            }
            for j in (1..=w).step_by(2) {
                if j == 1 {
                    spare(&mut init, l(i, j));
                }
                if j == w {
                    spare(&mut init, l(i, j));
                }
            }
        }
        // Between odd row i and even row i+1.
        if i < m {
            for j in 1..=(m - i) {
                road(&mut init, l(i, j), l(i + 1, j));
            }
            for j in 1..=(m - i) {
                road(&mut init, l(i + 1, j), l(i, j + 1));
            }
            for j in 1..=(m - i) {
                spare(&mut init, l(i + 1, j));
            }
        }
    }
    init.push_str("(not-flattire)");
    format!(
        "{DOMAIN}\n(define (problem p{n:02})\n                   (:domain triangle-tire)\n                   \
         (:objects {} - location)\n                   (:init {init})\n                   \
         (:goal (vehicle-at l-1-{m})) (:goal-reward 100) (:metric maximize (reward)))\n",
        objects.join(" ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p01_matches_the_competition_layout() {
        let t = triangle_tireworld(1);
        let init = "(:init (vehicle-at l-1-1)(road l-1-1 l-1-2)(road l-1-2 l-1-3)(road l-1-1 l-2-1)\
                    (road l-1-2 l-2-2)(road l-2-1 l-1-2)(road l-2-2 l-1-3)(spare-in l-2-1)\
                    (spare-in l-2-2)(road l-2-1 l-3-1)(road l-3-1 l-2-2)(spare-in l-3-1)\
                    (spare-in l-3-1)(not-flattire))";
        assert!(t.contains(init), "{t}");
    }
}
