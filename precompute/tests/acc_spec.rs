//! Safe-distance specs: every refusal names its key and line; `solve` writes a table whose
//! every node is at or above the closed form and whose checks are recorded.

use reachtab_precompute::acc_spec::{self, SafeDistanceProblem};
use reachtab_precompute::problem::AnyProblem;
use reachtab_tables::Table;

const SPEC: &str = "name = \"acc\"\n[safe_distance]\nprofile = \"mixed\"\nlead_min_accel = -10.0\nhost_min_accel = -8.0\nreaction_time = 0.3\nhost_max_accel = 1.5\nmargin = 2.0\nnodes = [121, 61]\n";

#[test]
fn bad_specs_name_the_key_and_its_line() {
    let cases = [
        ("profile = \"mixed\"", "profile = \"soft\"", "safe_distance.profile", 3),
        ("lead_min_accel = -10.0", "lead_min_accel = 10.0", "safe_distance.lead_min_accel", 4),
        ("host_min_accel = -8.0", "host_min_accel = -800.0", "safe_distance.host_min_accel", 5),
        ("reaction_time = 0.3", "reaction_time = -0.3", "safe_distance.reaction_time", 6),
        ("host_max_accel = 1.5", "host_max_accel = -1.5", "safe_distance.host_max_accel", 7),
        ("margin = 2.0", "margin = -2.0", "safe_distance.margin", 8),
        ("nodes = [121, 61]", "nodes = [121, 1]", "safe_distance.nodes[1]", 9),
        ("nodes = [121, 61]", "nodes = [121, 61]\nspeed = [10.0, 5.0]", "safe_distance.speed", 10),
        ("nodes = [121, 61]", "nodes = [121, 61]\nexp_base = 1.0", "safe_distance.exp_base", 10),
        ("nodes = [121, 61]", "nodes = [121, 61]\ncheck_every = 0", "safe_distance.check_every", 10),
        ("name = \"acc\"", "name = \"acc\"\n[estimator]\nwindow = 5", "estimator", 2),
    ];
    for (from, to, key, line) in cases {
        let text = SPEC.replacen(from, to, 1);
        let e = SafeDistanceProblem::from_str(&text, None).unwrap_err();
        assert_eq!((e.key.as_str(), e.line), (key, Some(line)), "{to}: {e}");
    }
    // An unknown key and a missing one are refused by the parse, at their line.
    let e = SafeDistanceProblem::from_str(&SPEC.replace("margin", "margins"), None).unwrap_err();
    assert!(e.to_string().contains("margins") && e.line == Some(8), "{e}");
    let e = SafeDistanceProblem::from_str(&SPEC.replace("host_min_accel = -8.0\n", ""), None).unwrap_err();
    assert!(e.to_string().contains("host_min_accel"), "{e}");
    // One parse tells the kind; a grid solve refuses [safe_distance].
    assert!(matches!(AnyProblem::from_str(SPEC, None).unwrap(), AnyProblem::SafeDistance(_)));
}

#[test]
fn solve_checks_and_writes_a_conservative_table() {
    let p = SafeDistanceProblem::from_str(SPEC, None).unwrap();
    let s = acc_spec::solve(&p);
    assert!(s.ok(), "{s:?}");
    assert_eq!(s.monotone_violations, 0);
    // Every 10th node per axis and the last: 13 x 7.
    assert_eq!(s.sim_checked, 13 * 7);
    assert!(s.sim_max_error < acc_spec::SIM_TOLERANCE, "{}", s.sim_max_error);
    let bytes = acc_spec::table_builder(&p, &s).unwrap().build().unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    let t = reachtab_runtime::acc::SafeDistanceTable::from_table(&table).unwrap();
    assert_eq!(t.check(), Ok(()));
    assert_eq!(t.model(), &p.model);
    assert_eq!(table.scalar("margin"), Some(2.0));
    assert_eq!(table.scalar("exp_base"), Some(acc_spec::DEFAULT_EXP_BASE));
    // The margin alone where the host is at rest and its reaction cannot close on the leader.
    assert_eq!(t.node(0, 60), Some(2.0));
}
