//! The intersection's closed loop (1000 seeded trials per case): the exact, delay-aware
//! override never lets the vehicles overlap in continuous time against drivers inside their
//! bands (held band edges, switching between them, constant draws, and adversarial drivers
//! that aim for vehicle 1), with delays of 0 to 3 samples, and the estimator never rules out a
//! driver's true mode. The paper's sample-time sets and its K-step prediction do not have
//! these guarantees, and the last two tests pin down where they fail.

use reachtab_runtime::capture::{Rule, Timing};
use reachtab_studies::intersection::{Driver, Report, StudyConfig, run_study};

fn study(timing: Timing, rule: Rule, delay: usize, driver: Driver) -> Report {
    let cfg = StudyConfig { timing, rule, delay, driver, ..StudyConfig::paper(1000, 1) };
    run_study(&cfg).unwrap()
}

#[test]
fn the_exact_override_never_overlaps_with_delays_of_0_to_3_samples() {
    for driver in [Driver::Constant, Driver::Edge, Driver::Switching, Driver::Adversarial, Driver::Mix] {
        for delay in 0..=3 {
            let r = study(Timing::Swept, Rule::Exact, delay, driver);
            let what = format!("{driver:?}, delay {delay}: {r:?}");
            assert_eq!(r.trials, 1000, "{what}");
            assert_eq!(r.collisions, 0, "{what}");
            assert_eq!(r.sample_collisions, 0, "{what}");
            assert_eq!(r.capture_entries, 0, "{what}");
            assert!(r.min_clearance > 0.0, "{what}");
            // The estimator: never the wrong mode, never a fault, for drivers inside their bands
            // (the edge drivers sit exactly on a band's end).
            assert_eq!(r.wrong_estimates, 0, "{what}");
            assert_eq!(r.faults, 0, "{what}");
            assert_eq!(r.estimated_a + r.estimated_b + r.estimated_ab, r.trials, "{what}");
            // Not vacuous: the trials are conflicts the override had to resolve, and the
            // estimator narrowed in many of them.
            assert!(r.trials_overridden >= 300, "{what}");
            assert!(r.estimated_a + r.estimated_b >= 250, "{what}");
        }
    }
}

#[test]
fn sample_time_sets_let_the_vehicles_overlap_between_samples() {
    // The paper's sets with the exact override: never in the bad set at a sample, yet the
    // vehicles overlap between samples in a large share of the conflicts.
    let r = study(Timing::Sampled, Rule::Exact, 0, Driver::Mix);
    assert_eq!(r.sample_collisions, 0, "{r:?}");
    assert!(r.collisions >= 100, "{r:?}");
    // Real overlaps, not touching: both vehicles well inside the area at once.
    assert!(r.min_clearance < -20.0, "{r:?}");
}

#[test]
fn k_step_prediction_stops_working_as_the_delay_grows() {
    // The paper's rule on the swept sets: with K = 3 it absorbs a delay of 0 or 1 samples on
    // these trials, not 3; the delay-aware sets do (previous test).
    for delay in [0, 1] {
        let r = study(Timing::Swept, Rule::Predict { steps: 3 }, delay, Driver::Adversarial);
        assert_eq!(r.collisions, 0, "delay {delay}: {r:?}");
    }
    let r = study(Timing::Swept, Rule::Predict { steps: 3 }, 3, Driver::Adversarial);
    assert!(r.collisions >= 50, "{r:?}");
    let r = study(Timing::Swept, Rule::Predict { steps: 1 }, 1, Driver::Adversarial);
    assert!(r.collisions >= 50, "{r:?}");
}
