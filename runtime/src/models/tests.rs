//! Model formulas against hand-derived values and against brute force over the input boxes.

use super::*;
use reachtab_tables::Role;

const TOL: f64 = 1e-12;

fn air() -> Air3d<f64> {
    Air3d { evader_speed: 5.0, pursuer_speed: 4.0, evader_turn_rate: 1.0, pursuer_turn_rate: 0.5 }
}

/// Brute force over a fine lattice of each box: the Hamiltonian is the optimum of p · f.
fn brute_force_h(x: &[f64; 3], p: &[f64; 3], c: Role, d: Role) -> f64 {
    let m = air();
    let grid = |r: f64| (0..=40).map(move |i| -r + 2.0 * r * i as f64 / 40.0);
    let pick = |role: Role, a: f64, b: f64| if role == Role::Maximize { a.max(b) } else { a.min(b) };
    // An absent player holds the middle of its box (0 in both symmetric boxes).
    let inputs = |role: Role, r: f64| -> std::vec::Vec<f64> {
        if role == Role::Absent { std::vec![0.0] } else { grid(r).collect() }
    };
    let mut best_u: Option<f64> = None;
    for u in inputs(c, 1.0) {
        let mut best_d: Option<f64> = None;
        for dd in inputs(d, 0.5) {
            let f = dynamics(&m, x, &[u], &[dd]);
            let v: f64 = f.iter().zip(p).map(|(a, b)| a * b).sum();
            best_d = Some(best_d.map_or(v, |b| pick(d, b, v)));
        }
        let v = best_d.unwrap();
        best_u = Some(best_u.map_or(v, |b| pick(c, b, v)));
    }
    best_u.unwrap()
}

#[test]
fn air3d_hamiltonian_matches_brute_force_over_the_input_boxes() {
    let states = [[1.0, 2.0, 0.3], [-3.0, 0.5, 2.0], [0.0, -1.0, 4.0]];
    let grads = [[0.5, -1.0, 0.25], [-2.0, 0.1, 1.0], [0.0, 0.0, -1.0]];
    for x in &states {
        for p in &grads {
            for (c, d) in [
                (Role::Maximize, Role::Minimize),
                (Role::Minimize, Role::Maximize),
                (Role::Maximize, Role::Absent),
                (Role::Absent, Role::Minimize),
                (Role::Absent, Role::Absent),
            ] {
                let h = hamiltonian(&air(), x, p, c, d);
                let b = brute_force_h(x, p, c, d);
                assert!((h - b).abs() < 1e-9, "x={x:?} p={p:?}: closed form {h}, brute force {b}");
            }
        }
    }
}

#[test]
fn air3d_evader_control_is_the_documented_sign_rule() {
    // ue = we sign(p1 x2 - p2 x1 - p3) when the evader maximizes.
    let m = air();
    let x = [1.0, 2.0, 0.3];
    for p in [[0.5, -1.0, 0.25], [-2.0, 0.1, 1.0], [0.1, 0.3, 5.0]] {
        let s: f64 = p[0] * x[1] - p[1] * x[0] - p[2];
        let u = optimal_control(&m, &x, &p, Role::Maximize)[0];
        assert!((u - 1.0 * s.signum()).abs() < TOL, "p={p:?}: u={u}, sign rule {}", s.signum());
        // The pursuer minimizes: up = -wp sign(p3).
        let d = optimal_disturbance(&m, &x, &p, Role::Minimize)[0];
        assert!((d + 0.5 * p[2].signum()).abs() < TOL);
    }
}

#[test]
fn zero_coefficient_gives_the_midpoint() {
    let b = Bounds { lo: [-1.0f64, 0.0], hi: [3.0, 2.0] };
    assert_eq!(bang_bang(&[0.0, 1.0], &b, Role::Maximize), [1.0, 2.0]);
    assert_eq!(bang_bang(&[-1.0, 0.0], &b, Role::Minimize), [3.0, 1.0]);
}

#[test]
fn air3d_dynamics_are_the_relative_kinematics() {
    // Pursuer straight ahead and pointing back at the evader (x3 = pi), evader turning left at
    // rate 1: closing speed ve + vp along x1, and the turn makes the pursuer appear to swing to
    // the evader's right (x2' = -ue x1).
    let m = air();
    let f = dynamics(&m, &[10.0, 0.0, core::f64::consts::PI], &[1.0], &[0.0]);
    assert!((f[0] - (-9.0)).abs() < 1e-12);
    assert!((f[1] - (-10.0)).abs() < 1e-9);
    assert!((f[2] - (-1.0)).abs() < 1e-12);
}

#[test]
fn double_integrator_partials_bound_the_hamiltonian_slope() {
    let m = PlanarPointMass { max_accel: 2.0f64, max_disturbance: 0.5 };
    let x = [0.3, -1.5, 2.0, 0.7];
    let a = max_abs_partials(&m, &x);
    assert_eq!(a, [1.5, 2.5, 0.7, 2.5]);
    // |H(p + h e_i) - H(p)| <= a_i h.
    let p = [0.2, -0.4, 1.0, 0.05];
    for i in 0..4 {
        let mut q = p;
        q[i] += 1e-3;
        let dh = hamiltonian(&m, &x, &q, Role::Minimize, Role::Maximize)
            - hamiltonian(&m, &x, &p, Role::Minimize, Role::Maximize);
        assert!(dh.abs() <= a[i] * 1e-3 + 1e-12, "axis {i}: {dh}");
    }
}

#[test]
fn registry_rebuilds_models_and_rejects_bad_parameters() {
    let m = Model::from_params(2, &[5.0, 5.0, 1.0, 1.0]).unwrap();
    assert_eq!(m.id(), ModelId::Air3d);
    assert_eq!(m.state_dim(), 3);
    assert_eq!(Model::from_params(99, &[]), Err(ModelError::UnknownModel { id: 99 }));
    assert_eq!(
        Model::from_params(2, &[5.0, 5.0, 1.0]),
        Err(ModelError::ParamCount { model: "air3d", expected: 4, found: 3 })
    );
    assert_eq!(Model::from_params(2, &[5.0, -5.0, 1.0, 1.0]), Err(ModelError::BadParam { name: "pursuer_speed" }));
    assert_eq!(Model::from_params(1, &[0.0, 0.0]), Err(ModelError::BadParam { name: "max_accel" }));
    for id in ModelId::ALL {
        assert_eq!(ModelId::from_u32(id as u32), Some(id));
        assert_eq!(ModelId::from_name(id.name()), Some(id));
    }
    // Slice dispatch checks lengths instead of panicking.
    assert_eq!(
        m.optimal_control(&[1.0, 2.0], &[0.0; 3], Role::Maximize),
        Err(ModelError::StateDim { expected: 3, found: 2 })
    );
}

#[test]
fn f32_and_f64_models_agree() {
    let m64 = air();
    let m32 = Air3d { evader_speed: 5.0f32, pursuer_speed: 4.0, evader_turn_rate: 1.0, pursuer_turn_rate: 0.5 };
    let h64 = hamiltonian(&m64, &[1.0, 2.0, 0.3], &[0.5, -1.0, 0.25], Role::Maximize, Role::Minimize);
    let h32 = hamiltonian(&m32, &[1.0, 2.0, 0.3], &[0.5, -1.0, 0.25], Role::Maximize, Role::Minimize);
    assert!((h64 - f64::from(h32)).abs() < 1e-5);
}

#[test]
fn planar_tracking_integrator_matches_brute_force_over_the_input_vertices() {
    // Linear in the inputs: the optimum over boxes sits at a vertex; enumerate all 2^2 x 2^4.
    let m = PlanarTrackingIntegrator { max_accel: 2.0, max_rate_disturbance: 0.3, max_accel_disturbance: 0.1 };
    let x = [0.4, -0.2, -1.0, 0.7];
    for p in [[1.0, -0.5, 0.25, 2.0], [-0.3, 0.8, -1.5, -0.1], [0.0, 1.0, 0.0, -1.0]] {
        let (mut best, mut worst_for_best) = (f64::INFINITY, 0.0);
        for ui in 0..4 {
            let u = [if ui & 1 == 0 { -2.0 } else { 2.0 }, if ui & 2 == 0 { -2.0 } else { 2.0 }];
            let mut w = f64::NEG_INFINITY;
            for di in 0..16 {
                let d: [f64; 4] = core::array::from_fn(|q| {
                    let b = if q % 2 == 0 { 0.3 } else { 0.1 };
                    if di >> q & 1 == 0 { -b } else { b }
                });
                let f = dynamics(&m, &x, &u, &d);
                w = w.max(f.iter().zip(&p).map(|(a, b)| a * b).sum());
            }
            if w < best {
                (best, worst_for_best) = (w, w);
            }
        }
        let h = hamiltonian(&m, &x, &p, Role::Minimize, Role::Maximize);
        assert!((h - worst_for_best).abs() < TOL, "p = {p:?}: {h} vs {best}");
        // r' = v + d_r, v' = u + d_v on each axis.
        let f = dynamics(&m, &x, &[1.0, -1.0], &[0.1, 0.02, -0.2, 0.05]);
        assert_eq!(f, [-0.2 + 0.1, 1.02, 0.7 - 0.2, -0.95]);
    }
}

/// `H` over one control and one disturbance by enumerating both boxes' vertices (the model
/// is affine in each, so the optimum sits at one).
fn vertex_h<S: ControlAffine<f64, N, 1, 1>, const N: usize>(m: &S, x: &[f64; N], p: &[f64; N]) -> f64 {
    let (ub, db) = (m.control_bounds(), m.disturbance_bounds());
    let mut best = f64::INFINITY;
    for u in [ub.lo[0], ub.hi[0]] {
        let mut worst = f64::NEG_INFINITY;
        for d in [db.lo[0], db.hi[0]] {
            let f = dynamics(m, x, &[u], &[d]);
            worst = worst.max(f.iter().zip(p).map(|(a, b)| a * b).sum());
        }
        best = best.min(worst);
    }
    best
}

#[test]
fn quadrotor_chains_are_the_near_hover_dynamics_and_match_vertex_enumeration() {
    let lat = QuadrotorLateral {
        gravity: 9.81f64,
        d0: 10.0,
        d1: 8.0,
        n0: 10.0,
        max_angle: 20f64.to_radians(),
        max_rate_disturbance: 0.6,
    };
    let x = [0.3, -0.5, 0.1, 1.2];
    let f = dynamics(&lat, &x, &[0.2], &[-0.4]);
    let want = [-0.5 - 0.4, 9.81 * 0.1f64.tan(), -8.0 * 0.1 + 1.2, -10.0 * 0.1 + 10.0 * 0.2];
    for (a, b) in f.iter().zip(&want) {
        assert!((a - b).abs() < 1e-12, "{f:?} vs {want:?}");
    }
    let ver =
        QuadrotorVertical { gravity: 9.81f64, thrust_gain: 0.91, max_thrust: 1.5 * 9.81, max_rate_disturbance: 0.6 };
    let f = dynamics(&ver, &[0.2, 0.4], &[9.81], &[0.1]);
    assert!((f[0] - 0.5).abs() < 1e-12 && (f[1] - (0.91 * 9.81 - 9.81)).abs() < 1e-12, "{f:?}");
    for p in [[1.0, -0.5, 0.25, 2.0], [-0.3, 0.8, -1.5, -0.1], [0.0, 0.0, 0.0, -1.0]] {
        let h = hamiltonian(&lat, &x, &p, Role::Minimize, Role::Maximize);
        assert!((h - vertex_h(&lat, &x, &p)).abs() < TOL, "lateral p = {p:?}");
        let q = [p[0], p[1]];
        let h = hamiltonian(&ver, &[0.2, 0.4], &q, Role::Minimize, Role::Maximize);
        assert!((h - vertex_h(&ver, &[0.2, 0.4], &q)).abs() < TOL, "vertical p = {q:?}");
    }
    // The thrust box is [0, T_max]: a tracker that wants to climb (p_v < 0 when minimizing)
    // takes full thrust, one that wants to sink takes none.
    assert_eq!(optimal_control(&ver, &[0.0, 0.0], &[0.0, -1.0], Role::Minimize), [1.5 * 9.81]);
    assert_eq!(optimal_control(&ver, &[0.0, 0.0], &[0.0, 1.0], Role::Minimize), [0.0]);
    // tan is finite only below pi/2.
    assert_eq!(
        Model::from_params(8, &[9.81, 10.0, 8.0, 10.0, 1.6, 0.6]),
        Err(ModelError::BadParam { name: "max_angle" })
    );
    assert!(Model::from_params(8, &lat.to_params()).is_ok());
    assert_eq!(Model::from_params(9, &ver.to_params()).map(|m| m.id()), Ok(ModelId::QuadrotorVertical));
}

#[test]
fn dynamic_car_relative_is_the_planner_frame_kinematics_and_matches_vertex_enumeration() {
    let m = DynamicCarRelative {
        planner_speed: 0.1f64,
        max_accel: 0.5,
        max_angular_accel: 6.0,
        planner_max_turn_rate: 1.5,
        max_position_disturbance: 0.02,
        max_accel_disturbance: 0.2,
        max_angular_disturbance: 0.02,
    };
    // Independent check of the frame: move both vehicles in the world for a short time and
    // difference the relative states.
    let (car, planner) = ([0.3f64, -0.2, 0.7, 0.15, 0.4], [0.1f64, 0.05, 0.3]);
    let (u, w, d) = ([0.2, -1.0], 0.8, [0.01, -0.015, 0.05, 0.01]);
    let f = dynamics(&m, &DynamicCarRelative::relative_state(&car, &planner), &u, &[w, d[0], d[1], d[2], d[3]]);
    let h = 1e-6;
    let (s, c) = planner[2].sin_cos();
    // The disturbance is given in the planner's frame: in the world it is rotated.
    let (dxw, dyw) = (c * d[0] - s * d[1], s * d[0] + c * d[1]);
    let car2 = [
        car[0] + h * (car[3] * car[2].cos() + dxw),
        car[1] + h * (car[3] * car[2].sin() + dyw),
        car[2] + h * car[4],
        car[3] + h * (u[0] + d[2]),
        car[4] + h * (u[1] + d[3]),
    ];
    let planner2 = [planner[0] + h * 0.1 * c, planner[1] + h * 0.1 * s, planner[2] + h * w];
    let (r1, r2) =
        (DynamicCarRelative::relative_state(&car, &planner), DynamicCarRelative::relative_state(&car2, &planner2));
    for k in 0..5 {
        let fd = (r2[k] - r1[k]) / h;
        assert!((fd - f[k]).abs() < 1e-5, "axis {k}: finite difference {fd} vs model {}", f[k]);
    }
    // H against enumeration of the input boxes' vertices (control 2, adversary 5).
    let x = [0.2, -0.1, 2.5, 0.12, -0.3];
    for p in [[1.0, -0.5, 0.25, 2.0, -0.1], [-0.3, 0.8, -1.5, -0.1, 0.7], [0.0, 0.0, 0.0, 0.0, -1.0]] {
        let ub = m.control_bounds();
        let db = m.disturbance_bounds();
        let mut best_u = f64::INFINITY;
        for iu in 0..4 {
            let u = [if iu & 1 == 0 { ub.lo[0] } else { ub.hi[0] }, if iu & 2 == 0 { ub.lo[1] } else { ub.hi[1] }];
            let mut best_d = f64::NEG_INFINITY;
            for id in 0..32 {
                let d: [f64; 5] = core::array::from_fn(|k| if id >> k & 1 == 0 { db.lo[k] } else { db.hi[k] });
                let v: f64 = dynamics(&m, &x, &u, &d).iter().zip(&p).map(|(a, b)| a * b).sum();
                best_d = best_d.max(v);
            }
            best_u = best_u.min(best_d);
        }
        let hh = hamiltonian(&m, &x, &p, Role::Minimize, Role::Maximize);
        assert!((hh - best_u).abs() < TOL, "p = {p:?}: closed form {hh}, vertices {best_u}");
    }
    assert_eq!(Model::from_params(10, &m.to_params()).map(|m| m.id()), Ok(ModelId::DynamicCarRelative));
    let mut bad = m.to_params();
    bad[1] = 0.0;
    assert_eq!(Model::from_params(10, &bad), Err(ModelError::BadParam { name: "max_accel" }));
}

#[test]
fn bounds_contain_their_faces_and_nothing_beyond() {
    let b = Bounds { lo: [-1.0, 0.5], hi: [2.0, 0.75] };
    for v in [[-1.0, 0.5], [2.0, 0.75], [0.0, 0.6]] {
        assert!(b.contains(&v), "{v:?}");
    }
    for v in
        [[-1.0 - 1e-12, 0.6], [2.0 + 1e-12, 0.6], [0.0, 0.5 - 1e-12], [0.0, 0.76], [f64::NAN, 0.6], [0.0, f64::NAN]]
    {
        assert!(!b.contains(&v), "{v:?}");
    }
    assert!(Bounds::symmetric(0.5).contains(&[0.5, -0.5]) && !Bounds::symmetric(0.5).contains(&[0.0, 0.51]));
}

#[test]
fn box_partial_bounds_cover_every_gradient_in_the_box_and_are_exact_where_inputs_are_fixed() {
    // Over a box of gradients, |∂H/∂p_i| = |f_i(x, u*(p), d*(p))| with the optimal inputs at
    // p. The box bound must cover it at every p in the box, be at most the global bound, and
    // equal it on a one-point box (each input then fixed, its coefficient being non-zero).
    // Input bounds other than 1, so that a bound and its inverse differ.
    let m = Air3d { evader_turn_rate: 1.5, ..air() };
    let roles = (Role::Maximize, Role::Minimize);
    let (cb, db) = (m.control_bounds(), m.disturbance_bounds());
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = |lo: f64, hi: f64| {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        lo + (hi - lo) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
    };
    let (mut checked, mut exact) = (0, 0);
    for trial in 0..3000 {
        let x = [uniform(-5.0, 5.0), uniform(-5.0, 5.0), uniform(-3.2, 3.2)];
        let c = [uniform(-2.0, 2.0), uniform(-2.0, 2.0), uniform(-2.0, 2.0)];
        let r = [0.0, 0.01, 0.5, 3.0][trial % 4];
        let (lo, hi) = (c.map(|v| v - r), c.map(|v| v + r));
        let parts = Parts::of(&m, &x);
        let b = partial_bounds_over_box(&parts, (&cb, &db), roles, &lo, &hi);
        let g = max_abs_partials_from_parts(&parts, (&cb, &db));
        let slope = |p: &[f64; 3]| {
            let u = optimal_control(&m, &x, p, roles.0);
            let d = optimal_disturbance(&m, &x, p, roles.1);
            dynamics(&m, &x, &u, &d)
        };
        for i in 0..3 {
            assert!(b[i] <= g[i] + TOL, "box bound {b:?} above the global {g:?}");
        }
        for s in 0..12 {
            let p: [f64; 3] =
                core::array::from_fn(|i| if s < 8 { [lo[i], hi[i]][(s >> i) & 1] } else { uniform(lo[i], hi[i]) });
            let f = slope(&p);
            for i in 0..3 {
                assert!(
                    f[i].abs() <= b[i] + TOL,
                    "x={x:?} p={p:?}: |f_{i}| = {} above the box bound {}",
                    f[i].abs(),
                    b[i]
                );
            }
            checked += 1;
        }
        if r == 0.0 {
            let f = slope(&c);
            for i in 0..3 {
                assert!(
                    (f[i].abs() - b[i]).abs() < TOL,
                    "x={x:?} p={c:?}: one-point box bound {} is not |f_{i}| = {}",
                    b[i],
                    f[i].abs()
                );
            }
            exact += 1;
        }
    }
    assert!(checked == 36_000 && exact == 750);
}

#[test]
fn every_model_gives_back_its_parameters_and_has_the_registered_dimensions() {
    for id in ModelId::ALL {
        // Distinct, exact in f32, and valid for every model (positive, max_angle < π/2).
        let p: std::vec::Vec<f64> = (0..id.param_names().len()).map(|i| 0.5 + 0.125 * i as f64).collect();
        let m = Model::from_params(id as u32, &p).unwrap_or_else(|e| panic!("{id:?}: {e:?}"));
        assert_eq!(m.id(), id);
        let back: std::vec::Vec<f64> = match &m {
            Model::DoubleIntegrator(m) => m.to_params().to_vec(),
            Model::Air3d(m) => m.to_params().to_vec(),
            Model::PlanarPointMass(m) => m.to_params().to_vec(),
            Model::SpatialPointMass(m) => m.to_params().to_vec(),
            Model::DubinsCar(m) => m.to_params().to_vec(),
            Model::TrackingIntegrator(m) => m.to_params().to_vec(),
            Model::PlanarTrackingIntegrator(m) => m.to_params().to_vec(),
            Model::QuadrotorLateral(m) => m.to_params().to_vec(),
            Model::QuadrotorVertical(m) => m.to_params().to_vec(),
            Model::DynamicCarRelative(m) => m.to_params().to_vec(),
        };
        assert_eq!(back, p, "{id:?}");
        let n = id.state_dim();
        assert_eq!((m.state_dim(), id.state_names().len()), (n, n));
        let (x, g) = (std::vec![0.25f32; n], std::vec![1.0f32; n]);
        let u = m.optimal_control(&x, &g, Role::Maximize).unwrap();
        let d = m.optimal_disturbance(&x, &g, Role::Minimize).unwrap();
        assert_eq!((u.as_slice().len(), d.as_slice().len()), (id.control_dim(), id.disturbance_dim()), "{id:?}");
        let mut out = std::vec![0.0f32; n];
        assert_eq!(m.dynamics(&x, u.as_slice(), d.as_slice(), &mut out), Ok(()), "{id:?}");
        assert!(m.dynamics(&x[..n - 1], u.as_slice(), d.as_slice(), &mut out).is_err(), "{id:?}");
    }
}

#[test]
fn dubins_car_dynamics_are_the_unicycle_with_position_disturbance() {
    let m = DubinsCar { speed: 2.0, max_turn_rate: 1.0, max_disturbance: 0.1 };
    for (th, u, d) in [(0.3, 0.5, [0.05, -0.02]), (2.5, -1.0, [0.0, 0.1]), (-1.2, 0.0, [-0.1, 0.0])] {
        let f = dynamics(&m, &[4.0, -1.0, th], &[u], &d);
        let want = [2.0 * f64::cos(th) + d[0], 2.0 * f64::sin(th) + d[1], u];
        for i in 0..3 {
            assert!((f[i] - want[i]).abs() < TOL, "θ={th}: {f:?} vs {want:?}");
        }
    }
}

#[test]
fn input_vectors_hold_up_to_max_inputs_entries() {
    let full: std::vec::Vec<f32> = (0..MAX_INPUTS).map(|i| i as f32 + 0.5).collect();
    assert_eq!(InputVec::from_slice(&full).map(|v| v.as_slice().to_vec()), Some(full.clone()));
    assert_eq!(InputVec::from_slice(&[]).map(|v| v.as_slice().len()), Some(0));
    let mut long = full.clone();
    long.push(9.0);
    assert!(InputVec::from_slice(&long).is_none());
    assert_eq!(InputVec::new(&[1.0, 2.0]).as_slice(), &[1.0, 2.0]);
}

#[test]
fn model_ids_are_stable() {
    // Ids are stored in tables: a renumbering would make old tables read as another model.
    let want = [
        (1, "double_integrator", (2, 1, 1)),
        (2, "air3d", (3, 1, 1)),
        (3, "planar_point_mass", (4, 2, 2)),
        (4, "spatial_point_mass", (6, 3, 3)),
        (5, "dubins_car", (3, 1, 2)),
        (6, "tracking_integrator", (2, 1, 2)),
        (7, "planar_tracking_integrator", (4, 2, 4)),
        (8, "quadrotor_lateral", (4, 1, 1)),
        (9, "quadrotor_vertical", (2, 1, 1)),
        (10, "dynamic_car_relative", (5, 2, 5)),
    ];
    assert_eq!(ModelId::ALL.len(), want.len());
    for (id, (n, name, dims)) in ModelId::ALL.into_iter().zip(want) {
        assert_eq!((id as u32, id.name()), (n, name));
        assert_eq!((id.state_dim(), id.control_dim(), id.disturbance_dim()), dims, "{name}");
        assert_eq!(id.state_names().len(), id.state_dim(), "{name}");
        // Every state has a unit, and name and unit fit a table's axis label.
        for (state, unit) in id.state_names().iter().zip(id.state_units()) {
            assert!(!unit.is_empty() && reachtab_tables::AxisLabel::new(state, unit).is_some(), "{name}: {state}");
        }
    }
    assert_eq!(ModelId::from_u32(0), None);
    assert_eq!(ModelId::from_u32(11), None);
}
