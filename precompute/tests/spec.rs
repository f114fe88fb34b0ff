//! Spec errors name the key and the line; shapes are exact signed distances where they claim
//! to be; the initial value written to a table is l(x) at the nodes.

use reachtab_precompute::{Problem, Shape, SolveOptions, solve};
use reachtab_tables::Role;

const AIR3D: &str = r#"
name = "t"
[grid]
lo = [-6.0, -10.0, 0.0]
hi = [20.0, 10.0, 6.283185307179586]
n = [27, 21, 16]
periodic = [false, false, true]

[model]
type = "air3d"
evader_speed = 5.0
pursuer_speed = 5.0
evader_turn_rate = 1.0
pursuer_turn_rate = 1.0

[game]
control = "maximize"

[target]
type = "cylinder"
axes = [0, 1]
center = [0.0, 0.0]
radius = 5.0
"#;

fn err(text: &str) -> reachtab_precompute::SpecError {
    Problem::from_str(text, None).expect_err("spec must be refused")
}

/// 1-based line of the first line containing `needle`.
fn line(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).expect("needle in text") + 1
}

#[test]
fn the_reference_spec_is_accepted_with_default_disturbance_role() {
    let p = Problem::from_str(AIR3D, None).unwrap();
    assert_eq!(p.grid.ndim(), 3);
    assert_eq!(p.control_role, Role::Maximize);
    assert_eq!(p.disturbance_role, Role::Minimize, "disturbance defaults to the opposite of control");
    assert_eq!(p.model.as_ref().unwrap().params, vec![5.0, 5.0, 1.0, 1.0]);
}

#[test]
fn unknown_key_is_named_with_its_line() {
    let text = AIR3D.replace("radius = 5.0", "radius = 5.0\nradiuss = 4.0");
    let e = err(&text);
    assert!(e.message.contains("unknown field `radiuss`"), "{e}");
    assert_eq!(e.line, Some(line(&text, "radiuss")), "{e}");
    let text = AIR3D.replace("[grid]", "[grid]\nspacing = 1.0");
    let e = err(&text);
    assert!(e.message.contains("unknown field `spacing`"), "{e}");
    assert_eq!(e.line, Some(line(&text, "spacing")), "{e}");
}

#[test]
fn unknown_model_parameter_is_named_with_its_line() {
    let text = AIR3D.replace("evader_speed = 5.0", "evader_speed = 5.0\nevader_sped = 1.0");
    let e = err(&text);
    assert_eq!(e.key, "model.evader_sped");
    assert_eq!(e.line, Some(line(&text, "evader_sped")));
    assert!(e.message.contains("expected: evader_speed"), "{e}");
}

#[test]
fn wrong_type_is_named_with_its_line() {
    let text = AIR3D.replace("n = [27, 21, 16]", "n = [27, \"many\", 16]");
    let e = err(&text);
    assert_eq!(e.line, Some(line(&text, "many")), "{e}");
    assert!(e.message.contains("invalid type") || e.message.contains("expected"), "{e}");
    let text = AIR3D.replace("pursuer_speed = 5.0", "pursuer_speed = \"fast\"");
    let e = err(&text);
    assert_eq!(e.key, "model.pursuer_speed");
    assert_eq!(e.line, Some(line(&text, "fast")));
}

#[test]
fn inconsistent_dimensions_are_named_with_their_line() {
    let text = AIR3D.replace("n = [27, 21, 16]", "n = [27, 21]");
    let e = err(&text);
    assert_eq!((e.key.as_str(), e.line), ("grid.n", Some(line(&text, "n = [27, 21]"))));
    assert!(e.message.contains("2 entries, but grid.lo has 3"), "{e}");

    let text = AIR3D.replace("center = [0.0, 0.0]", "center = [0.0, 0.0, 1.0]");
    let e = err(&text);
    assert_eq!((e.key.as_str(), e.line), ("target.center", Some(line(&text, "center = [0.0, 0.0, 1.0]"))));

    let text = AIR3D.replace("axes = [0, 1]", "axes = [0, 3]");
    let e = err(&text);
    assert_eq!(e.key, "target.axes[1]");
    assert!(e.message.contains("axis 3 does not exist"), "{e}");

    // A 2-state model on a 3-axis grid.
    let text = AIR3D
        .replace("type = \"air3d\"", "type = \"double_integrator\"\nmax_accel = 1.0\nmax_disturbance = 0.0")
        .replace("evader_speed = 5.0\npursuer_speed = 5.0\nevader_turn_rate = 1.0\npursuer_turn_rate = 1.0\n", "");
    let e = err(&text);
    assert_eq!(e.key, "model.type");
    assert!(e.message.contains("2 states but the grid has 3 axes"), "{e}");
}

#[test]
fn empty_and_degenerate_grids_are_refused() {
    let text = AIR3D
        .replace("lo = [-6.0, -10.0, 0.0]", "lo = []")
        .replace("hi = [20.0, 10.0, 6.283185307179586]", "hi = []")
        .replace("n = [27, 21, 16]", "n = []")
        .replace("periodic = [false, false, true]", "");
    let e = err(&text);
    assert_eq!(e.key, "grid.lo");
    assert!(e.message.contains("empty grid"), "{e}");
    let e = err(&AIR3D.replace("n = [27, 21, 16]", "n = [27, 1, 16]"));
    assert_eq!(e.key, "grid.n[1]");
    let e = err(&AIR3D.replace("hi = [20.0,", "hi = [-7.0,"));
    assert_eq!(e.key, "grid.hi[0]");
    assert!(e.message.contains("not above"), "{e}");
    let e = err(&AIR3D.replace("n = [27, 21, 16]", "n = [100000, 100000, 100000]"));
    assert_eq!(e.key, "grid.n");
}

#[test]
fn bad_model_parameters_and_missing_pieces_are_named() {
    let e = err(&AIR3D.replace("evader_turn_rate = 1.0", "evader_turn_rate = -1.0"));
    assert_eq!(e.key, "model.evader_turn_rate");
    let e = err(&AIR3D.replace("type = \"air3d\"", "type = \"air4d\""));
    assert_eq!(e.key, "model.type");
    assert!(e.message.contains("unknown model `air4d`") && e.message.contains("double_integrator"), "{e}");
    let e = err(&AIR3D.replace("pursuer_speed = 5.0\n", ""));
    assert!(e.message.contains("missing parameter `pursuer_speed`"), "{e}");
    let e = err(&AIR3D.replace("[game]\ncontrol = \"maximize\"\n", ""));
    assert!(e.message.contains("[game]"), "{e}");
    let e = err(&AIR3D.replace("control = \"maximize\"", "control = \"maximise\""));
    assert!(e.message.contains("unknown variant `maximise`"), "{e}");
}

#[test]
fn solve_settings_are_checked() {
    let e = err(&format!("{AIR3D}\n[solve]\ncfl = 1.5\n"));
    assert_eq!(e.key, "solve.cfl");
    let e = err(&format!("{AIR3D}\n[solve]\nhorizon = -1.0\n"));
    assert_eq!(e.key, "solve.horizon");
    let e = err(&format!("{AIR3D}\n[solve]\nhorizon = 0.0\nsave_times = [0.5]\n"));
    assert_eq!(e.key, "solve.save_times[0]");
    let e = err(&format!("{AIR3D}\n[solve]\nscheme = \"eno3\"\nintegrator = \"rk2\"\n"));
    assert_eq!(e.key, "solve.integrator");
    assert!(e.message.contains("order 3"), "{e}");
    assert!(
        Problem::from_str(&format!("{AIR3D}\n[solve]\nscheme = \"upwind1\"\nintegrator = \"rk1\"\n"), None).is_ok()
    );
    let text = format!("{AIR3D}\n[solve]\nhorizon = 0.5\nschem = \"weno5\"\n");
    let e = err(&text);
    assert!(e.message.contains("unknown field `schem`"), "{e}");
    assert_eq!(e.line, Some(line(&text, "schem =")), "{e}");
    let e = err(&format!("{AIR3D}\n[solve]\ncheckpoint_every = 0.0\n"));
    assert_eq!(e.key, "solve.checkpoint_every");
    let e = err(&format!("{AIR3D}\n[solve]\ncfl = \"fast\"\n"));
    assert!(e.message.contains("invalid type"), "{e}");
    let p = Problem::from_str(&format!("{AIR3D}\n[solve]\nthreads = 3\ncheckpoint_every = 5.0\n"), None).unwrap();
    assert_eq!((p.settings.threads, p.settings.checkpoint_every), (3, 5.0));
}

#[test]
fn syntax_errors_carry_the_line() {
    let text = AIR3D.replace("[game]", "[game");
    let e = err(&text);
    assert_eq!(e.line, Some(line(&text, "[game")), "{e}");
}

#[test]
fn messages_read_as_path_line_key_message() {
    let e = Problem::from_str(&AIR3D.replace("n = [27, 21, 16]", "n = [27, 1, 16]"), Some("specs/x.toml".as_ref()))
        .unwrap_err();
    let l = line(AIR3D, "n = [27, 21, 16]");
    assert_eq!(e.to_string(), format!("specs/x.toml:{l}: `grid.n[1]`: 1 nodes; at least 2 are needed"));
}

const TOL: f64 = 1e-12;

#[test]
fn shape_signed_distances_are_exact_where_claimed() {
    let none = [None, None, None];
    let ball = Shape::Ball { axes: vec![0, 1], center: vec![1.0, -1.0], radius: 2.0 };
    assert!((ball.signed_distance(&[4.0, 3.0, 9.0], &none) - 3.0).abs() < TOL);
    assert!((ball.signed_distance(&[1.0, -1.0, 0.0], &none) + 2.0).abs() < TOL);
    let bx = Shape::Box { axes: vec![0, 2], lo: vec![-1.0, 0.0], hi: vec![1.0, 2.0] };
    // Outside a corner: Euclidean distance to the corner (1, 2).
    assert!((bx.signed_distance(&[4.0, 0.0, 6.0], &none) - 5.0).abs() < TOL);
    // Inside: minus the distance to the nearest face.
    assert!((bx.signed_distance(&[0.5, 7.0, 1.0], &none) + 0.5).abs() < TOL);
    let hs = Shape::HalfSpace { normal: vec![0.6, 0.8, 0.0], offset: 1.0 };
    assert!((hs.signed_distance(&[3.0, 4.0, 0.0], &none) - 4.0).abs() < TOL);
    let u = Shape::Union(vec![ball.clone(), bx.clone()]);
    assert!((u.signed_distance(&[4.0, 0.0, 6.0], &none) - 5.0f64.min(10f64.sqrt() - 2.0)).abs() < TOL);
    let i = Shape::Intersection(vec![ball.clone(), bx.clone()]);
    assert!((i.signed_distance(&[0.5, 0.0, 1.0], &none) - (-0.5f64).max(-2.0 + (0.25f64 + 1.0).sqrt())).abs() < TOL);
    let c = Shape::Complement(Box::new(ball.clone()));
    assert!((c.signed_distance(&[4.0, 3.0, 9.0], &none) + 3.0).abs() < TOL);
    // A ball across a periodic axis wraps: 0.1 and 2 pi - 0.1 are 0.2 apart.
    let tau = std::f64::consts::TAU;
    let pb = Shape::Ball { axes: vec![2], center: vec![0.1], radius: 0.5 };
    assert!((pb.signed_distance(&[0.0, 0.0, tau - 0.1], &[None, None, Some(tau)]) - (0.2 - 0.5)).abs() < 1e-12);
}

#[test]
fn union_and_intersection_specs_nest_and_name_nested_keys() {
    let text = AIR3D.replace(
        "[target]\ntype = \"cylinder\"\naxes = [0, 1]\ncenter = [0.0, 0.0]\nradius = 5.0\n",
        "[target]\ntype = \"union\"\n[[target.of]]\ntype = \"box\"\naxes = [0]\nlo = [0.0]\nhi = [1.0]\n[[target.of]]\ntype = \"ball\"\naxes = [1]\ncenter = [2.0]\nradius = -3.0\n",
    );
    let e = err(&text);
    assert_eq!(e.key, "target.of[1].radius");
    assert_eq!(e.line, Some(line(&text, "radius = -3.0")));
    let ok = Problem::from_str(&text.replace("radius = -3.0", "radius = 3.0"), None).unwrap();
    assert!(matches!(ok.target, Shape::Union(ref v) if v.len() == 2));
}

#[test]
fn horizon_zero_solution_is_l_at_the_nodes_on_any_thread_count() {
    let p = Problem::from_str(AIR3D, None).unwrap();
    let one = solve(&p, &SolveOptions { threads: Some(1) }).unwrap();
    let two = solve(&p, &SolveOptions { threads: Some(2) }).unwrap();
    assert_eq!(one.values(), two.values());
    let mut x = [0.0; 3];
    for (i, v) in one.values().iter().enumerate() {
        p.grid.coords(i, &mut x);
        let want = (x[0] * x[0] + x[1] * x[1]).sqrt() - 5.0;
        assert!((f64::from(*v) - want).abs() < 1e-5, "node {i} at {x:?}: {v} vs {want}");
    }
}

#[test]
fn a_radius_zero_cylinder_is_the_distance_to_its_axis_line() {
    // The error function of tracking problems: l = |(x1, x2)|.
    let text = AIR3D.replace("radius = 5.0", "radius = 0.0");
    let p = Problem::from_str(&text, None).unwrap();
    let none = [None, None, None];
    assert!((p.target.signed_distance(&[3.0, -4.0, 1.0], &none) - 5.0).abs() < 1e-12);
    assert_eq!(p.target.signed_distance(&[0.0, 0.0, 2.0], &none), 0.0);
    let e = err(&AIR3D.replace("radius = 5.0", "radius = -0.1"));
    assert_eq!(e.key, "target.radius");
    assert!(e.message.contains("non-negative"), "{}", e.message);
}

#[test]
fn one_parse_tells_a_grid_solve_from_a_capture_set_spec() {
    use reachtab_precompute::problem::AnyProblem;
    let capture = include_str!("../../specs/intersection.toml");
    assert!(matches!(AnyProblem::from_str(AIR3D, None), Ok(AnyProblem::Grid(_))));
    let p = AnyProblem::from_str(capture, None).unwrap();
    assert!(matches!(p, AnyProblem::Capture(_)));
    assert_eq!(p.name(), "intersection");
    // Tables of the other kind are refused at their key, either way round.
    let e = AnyProblem::from_str(&format!("{AIR3D}\n[check]\ncell = 5.0\n"), None).unwrap_err();
    assert_eq!(e.key, "check", "{e}");
    let mixed = format!("{capture}\n{}", AIR3D.replace("name = \"t\"", ""));
    let e = AnyProblem::from_str(&mixed, None).unwrap_err();
    assert_eq!(e.key, "grid", "{e}");
    assert_eq!(e.line, Some(line(&mixed, "[grid]")), "{e}");
    let e = Problem::from_str(capture, None).unwrap_err();
    assert_eq!(e.key, "intersection", "{e}");
    let e = err(&AIR3D.replace("[grid]", "[grud]"));
    assert!(e.message.contains("unknown field `grud`"), "{e}");
}

#[test]
fn axis_labels_come_from_the_model_or_the_spec() {
    let p = Problem::from_str(AIR3D, None).unwrap();
    let want: Vec<(String, String)> =
        [("x_rel", "m"), ("y_rel", "m"), ("heading_rel", "rad")].map(|(n, u)| (n.into(), u.into())).to_vec();
    assert_eq!(p.axis_labels, want);
    // Written into the table.
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    let bytes = reachtab_precompute::table_builder(&p, &sol).unwrap().build().unwrap();
    let t = reachtab_tables::Table::from_bytes(&bytes).unwrap();
    let got: Vec<(String, String)> = t.axis_labels().iter().map(|l| (l.name().into(), l.unit().into())).collect();
    assert_eq!(got, want);
    let text = AIR3D.replace(
        "periodic = [false, false, true]",
        "periodic = [false, false, true]\nunits = [\"ft\", \"ft\", \"rad\"]",
    );
    let p = Problem::from_str(&text, None).unwrap();
    assert_eq!((p.axis_labels[0].0.as_str(), p.axis_labels[0].1.as_str()), ("x_rel", "ft"));
    let text =
        AIR3D.replace("periodic = [false, false, true]", "periodic = [false, false, true]\nnames = [\"a\", \"b\"]");
    let e = err(&text);
    assert_eq!(e.key, "grid.names", "{e}");
    assert!(e.message.contains("2 entries for 3 axes"), "{e}");
    let long = "x".repeat(25);
    let text = AIR3D.replace(
        "periodic = [false, false, true]",
        &format!("periodic = [false, false, true]\nnames = [\"a\", \"{long}\", \"c\"]"),
    );
    let e = err(&text);
    assert_eq!(e.key, "grid.names[1]", "{e}");
}
