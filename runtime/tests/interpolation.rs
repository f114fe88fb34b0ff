//! Interpolation is exact on multilinear functions (value and gradient), wraps periodic axes,
//! and follows the out-of-domain policy at and beyond the edges.
#![allow(clippy::needless_range_loop)] // index loops read clearer in these tests

use proptest::prelude::*;
use reachtab_runtime::models::{Model, ModelId};
use reachtab_runtime::*;
use reachtab_tables::{AlignedBytes, TableBuilder};

/// f32 storage of values of size ~10 rounds at ~1e-6; interpolation adds a few roundings.
const VALUE_TOL: f32 = 2e-4;
/// Gradients divide by dx ~ 0.1..1, so allow ten times more.
const GRAD_TOL: f32 = 2e-3;

fn nodes(axes: &[Axis]) -> Vec<Vec<f64>> {
    axes.iter().map(|a| (0..a.n).map(|i| a.node(i)).collect()).collect()
}

/// Tabulates `f` on the grid, row-major.
fn tabulate(axes: &[Axis], f: &dyn Fn(&[f64]) -> f64) -> Vec<f32> {
    let coords = nodes(axes);
    let total: usize = axes.iter().map(|a| a.n as usize).product();
    let mut out = Vec::with_capacity(total);
    let mut idx = vec![0usize; axes.len()];
    for _ in 0..total {
        let x: Vec<f64> = idx.iter().zip(&coords).map(|(&i, c)| c[i]).collect();
        out.push(f(&x) as f32);
        for k in (0..axes.len()).rev() {
            idx[k] += 1;
            if idx[k] < axes[k].n as usize {
                break;
            }
            idx[k] = 0;
        }
    }
    out
}

fn build(axes: &[Axis], values: &[f32], model: Option<(u32, &[f64])>, control: Role) -> AlignedBytes {
    let shape: Vec<u64> = axes.iter().map(|a| a.n).collect();
    let mut b = TableBuilder::new(TableKind::ValueFunction, axes).section_f32(SectionKind::Value, &shape, values);
    if let Some((id, p)) = model {
        b = b.model(id, p).roles(control, Role::Minimize);
    }
    b.build().unwrap()
}

/// A multilinear function of 3 variables: every monomial in at most one power of each.
fn multilinear3(c: &[f64; 8], x: &[f64]) -> f64 {
    let (a, b, d) = (x[0], x[1], x[2]);
    c[0] + c[1] * a + c[2] * b + c[3] * d + c[4] * a * b + c[5] * a * d + c[6] * b * d + c[7] * a * b * d
}
fn multilinear3_grad(c: &[f64; 8], x: &[f64]) -> [f64; 3] {
    let (a, b, d) = (x[0], x[1], x[2]);
    [
        c[1] + c[4] * b + c[5] * d + c[7] * b * d,
        c[2] + c[4] * a + c[6] * d + c[7] * a * d,
        c[3] + c[5] * a + c[6] * b + c[7] * a * b,
    ]
}

fn axes3() -> [Axis; 3] {
    [Axis::bounded(-2.0, 3.0, 11), Axis::bounded(0.0, 1.0, 5), Axis::bounded(-1.0, 1.0, 7)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn exact_on_multilinear_functions(
        c in prop::array::uniform8(-2.0f64..2.0),
        u in prop::array::uniform3(0.0f64..=1.0),
    ) {
        let axes = axes3();
        let bytes = build(&axes, &tabulate(&axes, &|x| multilinear3(&c, x)), None, Role::Absent);
        let table = Table::from_bytes(&bytes).unwrap();
        let v = ValueTable::<3>::new(&table).unwrap();
        let x: Vec<f64> = axes.iter().zip(&u).map(|(a, t)| a.lo + t * (a.hi - a.lo)).collect();
        let xf = [x[0] as f32, x[1] as f32, x[2] as f32];
        let s = v.value_and_gradient(&xf).unwrap();
        let want = multilinear3(&c, &x) as f32;
        prop_assert!((s.value - want).abs() <= VALUE_TOL, "value {} want {}", s.value, want);
        prop_assert_eq!(s.value, v.value(&xf).unwrap());
        let g = multilinear3_grad(&c, &x);
        for k in 0..3 {
            prop_assert!((s.gradient[k] - g[k] as f32).abs() <= GRAD_TOL, "axis {}: {} want {}", k, s.gradient[k], g[k]);
        }
        prop_assert!(s.in_domain);
    }

    #[test]
    fn periodic_axis_wraps(theta in -20.0f32..20.0, turns in -3i32..3) {
        // 1 x periodic: the value is exact for f linear in y and sin-sampled in theta, and the
        // interpolant is the same one full period away.
        let axes = [Axis::bounded(0.0, 1.0, 3), Axis::periodic(0.0, std::f64::consts::TAU, 16)];
        let bytes = build(&axes, &tabulate(&axes, &|x| x[0] + x[1].sin()), None, Role::Absent);
        let table = Table::from_bytes(&bytes).unwrap();
        let v = ValueTable::<2>::new(&table).unwrap();
        let a = v.value(&[0.5, theta]).unwrap();
        let b = v.value(&[0.5, theta + turns as f32 * std::f32::consts::TAU]).unwrap();
        prop_assert!((a - b).abs() <= 1e-3, "{} vs {} (turns {})", a, b, turns);
        // Linear interpolation of sin on 16 nodes is within dx^2/8 of sin.
        let dx = std::f32::consts::TAU / 16.0;
        prop_assert!((a - (0.5 + theta.sin())).abs() <= dx * dx / 8.0 + 1e-3);
    }
}

/// `prod_k (a_k + b_k x_k) + sum_k c_k x_k`: multilinear in any dimension.
fn product_form(a: &[f64], b: &[f64], c: &[f64], x: &[f64]) -> (f64, Vec<f64>) {
    let factors: Vec<f64> = (0..x.len()).map(|k| a[k] + b[k] * x[k]).collect();
    let prod: f64 = factors.iter().product();
    let value = prod + (0..x.len()).map(|k| c[k] * x[k]).sum::<f64>();
    let grad = (0..x.len())
        .map(|k| b[k] * (0..x.len()).filter(|&j| j != k).map(|j| factors[j]).product::<f64>() + c[k])
        .collect();
    (value, grad)
}

fn check_product_form<const D: usize>(axes: &[Axis]) {
    let a: Vec<f64> = (0..D).map(|k| 0.5 + 0.1 * k as f64).collect();
    let b: Vec<f64> = (0..D).map(|k| if k % 2 == 0 { 0.8 } else { -0.6 }).collect();
    let c: Vec<f64> = (0..D).map(|k| 0.2 * k as f64 - 0.3).collect();
    let bytes = build(axes, &tabulate(axes, &|x| product_form(&a, &b, &c, x).0), None, Role::Absent);
    let table = Table::from_bytes(&bytes).unwrap();
    let v = ValueTable::<D>::new(&table).unwrap();
    let mut s: u64 = 12345;
    for _ in 0..500 {
        let x: Vec<f64> = axes
            .iter()
            .map(|ax| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ax.lo + (s >> 11) as f64 / (1u64 << 53) as f64 * (ax.hi - ax.lo)
            })
            .collect();
        let xf: [f32; D] = std::array::from_fn(|k| x[k] as f32);
        let (want, grad) = product_form(&a, &b, &c, &x);
        let got = v.value_and_gradient(&xf).unwrap();
        assert!((got.value - want as f32).abs() <= VALUE_TOL, "D={D} value {} want {want}", got.value);
        assert!((v.value(&xf).unwrap() - got.value).abs() <= 1e-6);
        for k in 0..D {
            assert!(
                (got.gradient[k] - grad[k] as f32).abs() <= GRAD_TOL,
                "D={D} axis {k}: {} want {}",
                got.gradient[k],
                grad[k]
            );
        }
    }
}

#[test]
fn exact_on_multilinear_functions_in_1_2_4_5_6_and_8_dimensions() {
    check_product_form::<1>(&[Axis::bounded(-1.0, 2.0, 7)]);
    check_product_form::<2>(&[Axis::bounded(-1.0, 2.0, 7), Axis::bounded(0.0, 1.0, 4)]);
    check_product_form::<4>(&[Axis::bounded(-1.0, 1.0, 5); 4]);
    check_product_form::<5>(&[Axis::bounded(-1.0, 1.0, 4); 5]);
    check_product_form::<6>(&[
        Axis::bounded(-1.0, 1.0, 4),
        Axis::bounded(0.0, 2.0, 3),
        Axis::bounded(-1.0, 1.0, 4),
        Axis::bounded(-1.0, 1.0, 3),
        Axis::bounded(-1.0, 0.5, 4),
        Axis::bounded(-1.0, 1.0, 3),
    ]);
    check_product_form::<8>(&[Axis::bounded(-1.0, 1.0, 3); 8]);
}

#[test]
fn last_periodic_cell_interpolates_between_the_last_node_and_the_first() {
    let axes = [Axis::periodic(0.0, 4.0, 4)];
    let values = [10.0f32, 20.0, 30.0, 50.0];
    let bytes = build(&axes, &values, None, Role::Absent);
    let table = Table::from_bytes(&bytes).unwrap();
    let v = ValueTable::<1>::new(&table).unwrap();
    // Between node 3 (x = 3, 50) and node 0 again (x = 4, 10).
    assert_eq!(v.value(&[3.25]).unwrap(), 40.0);
    assert_eq!(v.gradient(&[3.5]).unwrap(), [-40.0]);
    assert_eq!(v.value(&[-0.75]).unwrap(), 40.0);
    assert_eq!(v.value(&[4.0]).unwrap(), 10.0);
    assert!((v.value(&[103.25]).unwrap() - 40.0).abs() < 1e-3);
}

#[test]
fn edges_are_in_the_domain_and_beyond_them_the_policy_decides() {
    let axes = axes3();
    let c = [1.0, 0.5, -0.25, 2.0, 0.1, -0.3, 0.2, 0.05];
    let values = tabulate(&axes, &|x| multilinear3(&c, x));
    for (role, conservative) in [(Role::Maximize, -f32::MAX), (Role::Minimize, f32::MAX)] {
        let bytes = build(&axes, &values, Some((ModelId::Air3d as u32, &[5.0, 5.0, 1.0, 1.0])), role);
        let table = Table::from_bytes(&bytes).unwrap();
        let v = ValueTable::<3>::new(&table).unwrap();
        assert_eq!(v.policy(), DomainPolicy::Reject);
        // Exactly at the corners: the node values.
        let lo = [-2.0f32, 0.0, -1.0];
        let hi = [3.0f32, 1.0, 1.0];
        assert!((v.value(&lo).unwrap() - values[0]).abs() < 1e-6);
        assert!((v.value(&hi).unwrap() - values[values.len() - 1]).abs() < 1e-5);
        // Just outside each axis, both sides.
        for axis in 0..3 {
            for (base, delta) in [(lo, -1e-3f32), (hi, 1e-3)] {
                let mut x = [0.5f32, 0.5, 0.0];
                x[axis] = base[axis] + delta;
                assert_eq!(v.value(&x), Err(QueryError::OutOfDomain { axis }));
                assert_eq!(v.value_and_gradient(&x), Err(QueryError::OutOfDomain { axis }));
                assert_eq!(v.optimal_control(&x), Err(QueryError::OutOfDomain { axis }));
                let cv = v.with_policy(DomainPolicy::Conservative);
                let s = cv.value_and_gradient(&x).unwrap();
                assert_eq!(s.value, conservative);
                assert_eq!(cv.value(&x).unwrap(), conservative);
                assert!(!s.in_domain);
                // The gradient is the one at the nearest grid point.
                let mut clamped = x;
                clamped[axis] = base[axis];
                assert_eq!(s.gradient, v.gradient(&clamped).unwrap());
                assert_eq!(s.inside(), role == Role::Maximize);
            }
        }
    }
}

#[test]
fn non_finite_states_are_errors_under_every_policy() {
    let axes = axes3();
    let bytes = build(&axes, &vec![1.0; 11 * 5 * 7], None, Role::Absent);
    let table = Table::from_bytes(&bytes).unwrap();
    for policy in [DomainPolicy::Reject, DomainPolicy::Conservative] {
        let v = ValueTable::<3>::new(&table).unwrap().with_policy(policy);
        assert_eq!(v.value(&[f32::NAN, 0.5, 0.0]), Err(QueryError::NonFiniteState { axis: 0 }));
        assert_eq!(v.value_and_gradient(&[0.0, 0.5, f32::INFINITY]), Err(QueryError::NonFiniteState { axis: 2 }));
        assert_eq!(v.is_inside(&[0.0, f32::NEG_INFINITY, 0.0]), Err(QueryError::NonFiniteState { axis: 1 }));
    }
}

#[test]
fn views_check_kind_dimension_and_model() {
    let axes = axes3();
    let values = vec![0.0f32; 11 * 5 * 7];
    let bytes = build(&axes, &values, None, Role::Absent);
    let table = Table::from_bytes(&bytes).unwrap();
    assert_eq!(ValueTable::<2>::new(&table).unwrap_err(), ViewError::Dimension { table: 3, view: 2 });
    let v = ValueTable::<3>::new(&table).unwrap();
    assert!(v.model().is_none());
    assert_eq!(v.optimal_control(&[0.0, 0.5, 0.0]), Err(QueryError::NoModel));
    // A 2-state model on a 3-axis grid.
    let bytes = build(&axes, &values, Some((ModelId::DoubleIntegrator as u32, &[1.0, 0.0])), Role::Minimize);
    let table = Table::from_bytes(&bytes).unwrap();
    assert_eq!(ValueTable::<3>::new(&table).unwrap_err(), ViewError::ModelDimension { model: 2, grid: 3 });
    // Bad parameters are caught when the view is made, not at the first query.
    let bytes = build(&axes, &values, Some((ModelId::Air3d as u32, &[5.0, 5.0, -1.0, 1.0])), Role::Maximize);
    let table = Table::from_bytes(&bytes).unwrap();
    assert!(matches!(ValueTable::<3>::new(&table).unwrap_err(), ViewError::Model(_)));
    // Other kinds have no value function.
    let bytes = TableBuilder::new(TableKind::CaptureSet, &axes).build().unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    assert_eq!(ValueTable::<3>::new(&table).unwrap_err(), ViewError::WrongKind { found: "capture_set" });
    // f64 values are refused by name.
    let bytes = TableBuilder::new(TableKind::ValueFunction, &axes)
        .section_f64(SectionKind::Value, &[11, 5, 7], &vec![0.0; 385])
        .build()
        .unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    assert_eq!(ValueTable::<3>::new(&table).unwrap_err(), ViewError::ValueDtype);
}

#[test]
fn optimal_control_is_the_models_answer_for_the_interpolated_gradient() {
    let axes =
        [Axis::bounded(-6.0, 20.0, 27), Axis::bounded(-10.0, 10.0, 21), Axis::periodic(0.0, std::f64::consts::TAU, 24)];
    let f = |x: &[f64]| (x[0] * x[0] + x[1] * x[1]).sqrt() - 5.0 + 0.3 * x[2].sin() * x[1];
    let params = [5.0, 5.0, 1.0, 1.0];
    let bytes = build(&axes, &tabulate(&axes, &f), Some((ModelId::Air3d as u32, &params)), Role::Maximize);
    let table = Table::from_bytes(&bytes).unwrap();
    let v = ValueTable::<3>::new(&table).unwrap();
    let model = Model::from_params(2, &params).unwrap();
    let mut agree = 0;
    for i in 0..200 {
        let t = i as f32 / 200.0;
        let x = [-5.0 + 24.0 * t, 9.0 - 17.0 * t, 13.0 * t];
        let s = v.value_and_gradient(&x).unwrap();
        let u = v.optimal_control(&x).unwrap();
        let want = model.optimal_control(&x, &s.gradient, Role::Maximize).unwrap();
        assert_eq!(u, want);
        // The documented sign rule for the evader.
        let sw = s.gradient[0] * x[1] - s.gradient[1] * x[0] - s.gradient[2];
        if sw != 0.0 {
            assert_eq!(u.as_slice(), &[sw.signum()]);
            agree += 1;
        }
        let d = v.optimal_disturbance(&x).unwrap();
        assert_eq!(
            d.as_slice(),
            &[if s.gradient[2] > 0.0 {
                -1.0
            } else if s.gradient[2] < 0.0 {
                1.0
            } else {
                0.0
            }]
        );
    }
    assert!(agree > 190);
}

/// The periodic reduction the wrap must match: `lo + ((x - lo) mod period)` in f64.
fn reduced(x: f32, lo: f64, period: f64) -> f32 {
    (lo + (f64::from(x) - lo).rem_euclid(period)) as f32
}

#[test]
fn the_periodic_wrap_is_exact_for_every_finite_angle() {
    use std::f64::consts::PI;
    // Heading on [-pi, pi) with 16 nodes, air3D's layout; V varies in both axes.
    let axes = [Axis::bounded(0.0, 1.0, 3), Axis::periodic(-PI, PI, 16)];
    let bytes = build(&axes, &tabulate(&axes, &|x| x[0] + (2.0 * x[1]).sin() + 0.3 * x[1].cos()), None, Role::Absent);
    let table = Table::from_bytes(&bytes).unwrap();
    let v = ValueTable::<2>::new(&table).unwrap();
    let period = 2.0 * PI;
    let mut angles =
        vec![1e38f32, -1e38, f32::MAX, -f32::MAX, 4e37, -4e37, 1e-45, -1e-45, f32::MIN_POSITIVE, -0.0, 0.0];
    for k in [1i64, 2, 3, 100, 12_345, 1 << 20, 1 << 40] {
        for sign in [1.0, -1.0] {
            let m = sign * k as f64 * period;
            angles.extend([m as f32, (m - PI) as f32, (m + 0.3) as f32, (m + PI - 1e-3) as f32]);
        }
    }
    for x in angles {
        let want_angle = reduced(x, -PI, period);
        assert!((-PI as f32..=PI as f32).contains(&want_angle), "{x}: reduced to {want_angle}");
        let got = v.value_and_gradient(&[0.5, x]).unwrap_or_else(|e| panic!("{x}: {e}"));
        let want = v.value_and_gradient(&[0.5, want_angle]).unwrap();
        // The reduced angle is rounded to f32 once more before it is read: a few 1e-7 rad,
        // times slopes of about 2.3, plus the lerps' rounding.
        assert!(
            got.value.is_finite() && (got.value - want.value).abs() <= 2e-5,
            "{x}: {} against {}",
            got.value,
            want.value
        );
        // The gradient is piecewise constant: equal unless the rounding crossed a node.
        let cell = period / 16.0;
        let r = (f64::from(want_angle) + PI).rem_euclid(cell);
        let at_node = r.min(cell - r) < 1e-5;
        for (g, w) in got.gradient.iter().zip(&want.gradient) {
            assert!((g - w).abs() <= 1e-4 || at_node, "{x}: {g} vs {w}");
        }
        assert!(got.in_domain);
    }
    // Multiples of the period land on node 0 exactly when they are exact in f32: 2^k periods
    // of a period that is a power of two.
    let axes = [Axis::periodic(0.0, 4.0, 4)];
    let bytes = build(&axes, &[10.0, 20.0, 30.0, 50.0], None, Role::Absent);
    let table = Table::from_bytes(&bytes).unwrap();
    let v = ValueTable::<1>::new(&table).unwrap();
    for k in [1.0f32, 2.0, 1024.0, 2f32.powi(100), 2f32.powi(125), -2f32.powi(125)] {
        assert_eq!(v.value(&[4.0 * k]).unwrap(), 10.0, "{k} periods");
        if 4.0 * k + 3.25 - 4.0 * k == 3.25 {
            assert_eq!(v.value(&[4.0 * k + 3.25]).unwrap(), 40.0, "{k} periods + 3.25");
        }
    }
    assert_eq!(v.value(&[f32::MAX]).unwrap(), 10.0, "f32::MAX is a multiple of 4");
}

#[test]
fn numbers_that_overflow_where_they_are_combined_are_errors_not_answers() {
    // Corners f32::MAX and -f32::MAX in one cell: every finite, but their difference is not.
    let axes = [Axis::bounded(0.0, 1.0, 2)];
    let bytes = build(&axes, &[f32::MAX, -f32::MAX], None, Role::Absent);
    let table = Table::from_bytes(&bytes).unwrap();
    let v = ValueTable::<1>::new(&table).unwrap();
    assert_eq!(v.value(&[0.0]), Err(QueryError::NonFiniteAnswer { what: "value" }));
    assert_eq!(v.value(&[0.5]), Err(QueryError::NonFiniteAnswer { what: "value" }));
    assert!(matches!(v.value_and_gradient(&[0.5]), Err(QueryError::NonFiniteAnswer { .. })));
    assert!(v.is_inside(&[0.5]).is_err());
    // Values of one sign near f32::MAX interpolate finitely, but the slope of a tiny cell
    // does not fit: the value answers, the gradient is refused.
    let axes = [Axis::bounded(0.0, 1e-30, 2)];
    let bytes = build(&axes, &[1e38, 2e38], None, Role::Absent);
    let table = Table::from_bytes(&bytes).unwrap();
    let v = ValueTable::<1>::new(&table).unwrap();
    assert_eq!(v.value(&[0.0]), Ok(1e38));
    assert_eq!(v.value_and_gradient(&[0.0]), Err(QueryError::NonFiniteAnswer { what: "gradient" }));
    let e = v.gradient(&[0.0]).unwrap_err().to_string();
    assert!(e.contains("gradient") && e.contains("not finite"), "{e}");
}

#[test]
fn models_refuse_non_finite_arguments_and_parameters_that_f32_cannot_hold() {
    let dubins = |p: &[f64]| Model::from_params(ModelId::DubinsCar as u32, p);
    assert!(dubins(&[1.0, 1.0, 0.1]).is_ok());
    // Positive in f64, zero in f32: refused, not a zero turn-rate bound.
    for (p, name) in [
        ([1.0, 1e-300, 0.1], "max_turn_rate"),
        ([1.0, 1e-46, 0.1], "max_turn_rate"),
        ([1e39, 1.0, 0.1], "speed"),
        ([1.0, 1.0, f64::MAX], "max_disturbance"),
    ] {
        assert_eq!(dubins(&p), Err(models::ModelError::BadParam { name }), "{p:?}");
    }
    let m = dubins(&[1.0, 1.0, 0.1]).unwrap();
    let nan = models::ModelError::NonFinite { what: "gradient" };
    assert_eq!(m.optimal_control(&[0.0, 0.0, 0.0], &[0.0, 0.0, f32::NAN], Role::Minimize), Err(nan));
    assert_eq!(m.optimal_disturbance(&[0.0, 0.0, 0.0], &[f32::INFINITY, 0.0, 0.0], Role::Maximize), Err(nan));
    let state = models::ModelError::NonFinite { what: "state" };
    assert_eq!(m.optimal_control(&[f32::NAN, 0.0, 0.0], &[0.0, 0.0, 1.0], Role::Minimize), Err(state));
    assert_eq!(m.hamiltonian(&[0.0, 0.0, f32::INFINITY], &[0.0; 3], Role::Minimize, Role::Maximize), Err(state));
    let mut f = [0.0f32; 3];
    assert_eq!(
        m.dynamics(&[0.0; 3], &[f32::NAN], &[0.0, 0.0], &mut f),
        Err(models::ModelError::NonFinite { what: "input" })
    );
    // A state whose rates overflow: the answer is refused, not returned as inf.
    let fast = dubins(&[3e38, 1.0, 3e38]).unwrap();
    let e = fast.dynamics(&[0.0; 3], &[0.0], &[3e38, 0.0], &mut f);
    assert_eq!(e, Err(models::ModelError::NonFinite { what: "answer" }));
    // The midpoint of a box near f32::MAX is finite (halved before it is added).
    let quad = Model::from_params(ModelId::QuadrotorVertical as u32, &[9.8, 1.0, 3e38, 0.0]).unwrap();
    let u = quad.optimal_control(&[0.0, 0.0], &[0.0, 0.0], Role::Minimize).unwrap();
    assert_eq!(u.as_slice(), &[1.5e38]);
}

#[test]
fn boundary_min_is_the_smallest_value_on_the_outer_faces_of_the_bounded_axes() {
    // Against a direct scan by multi-index: node (i_0, ..) is on a face when some bounded
    // axis k has i_k = 0 or i_k = n_k - 1. Each table plants its smallest face value on one
    // face in turn (first or last node, each bounded axis), and a smaller value inside.
    let axes = [Axis::bounded(0.0, 1.0, 4), Axis::periodic(0.0, 1.0, 5), Axis::bounded(-1.0, 1.0, 6)];
    let shape = [4usize, 5, 6];
    let total = 4 * 5 * 6;
    let flat = |i: [usize; 3]| (i[0] * 5 + i[1]) * 6 + i[2];
    for (axis, last) in [(0, false), (0, true), (2, false), (2, true)] {
        let mut values: Vec<f32> = (0..total).map(|k| 10.0 + k as f32 * 0.01).collect();
        values[flat([1, 2, 3])] = -5.0; // inside: ignored
        let mut at = [1, 3, 2];
        at[axis] = if last { shape[axis] - 1 } else { 0 };
        values[flat(at)] = 3.0;
        let bytes = build(&axes, &values, None, Role::Maximize);
        let t = Table::from_bytes(&bytes).unwrap();
        let view = ValueTable::<3>::new(&t).unwrap();
        let mut want = f32::MAX;
        for i in 0..4 {
            for j in 0..5 {
                for k in 0..6 {
                    if i == 0 || i == 3 || k == 0 || k == 5 {
                        want = want.min(values[flat([i, j, k])]);
                    }
                }
            }
        }
        assert_eq!(want, 3.0);
        assert_eq!(view.boundary_min(), want, "planted on axis {axis}, last {last}");
    }
    // Every axis periodic: no face.
    let ring = [Axis::periodic(0.0, 1.0, 4), Axis::periodic(0.0, 2.0, 3)];
    let bytes = build(&ring, &[-1.0; 12], None, Role::Maximize);
    let t = Table::from_bytes(&bytes).unwrap();
    assert_eq!(ValueTable::<2>::new(&t).unwrap().boundary_min(), f32::MAX);
}

#[test]
fn a_periodic_axis_before_a_bounded_one_interpolates_across_its_seam() {
    // The periodic axis first (stride 3), against the bilinear blend of the four corners
    // written out by hand, the last cell's upper corner being node 0.
    let axes = [Axis::periodic(0.0, 4.0, 8), Axis::bounded(0.0, 1.0, 3)];
    let f = |i: usize, j: usize| ((i * 7 + j * 3) % 11) as f32 - 4.0;
    let values: Vec<f32> = (0..8).flat_map(|i| (0..3).map(move |j| f(i, j))).collect();
    let bytes = build(&axes, &values, None, Role::Maximize);
    let t = Table::from_bytes(&bytes).unwrap();
    let view = ValueTable::<2>::new(&t).unwrap();
    for &(x0, x1) in &[(0.2f32, 0.3f32), (1.7, 0.9), (3.6, 0.1), (3.99, 0.75), (-0.3, 0.5), (6.1, 0.25)] {
        let r = x0.rem_euclid(4.0) / 0.5;
        let (i, a) = (r.floor() as usize, r - r.floor());
        let (j, b) = (((x1 / 0.5).floor() as usize).min(1), x1 / 0.5 - ((x1 / 0.5).floor()).min(1.0));
        let i1 = (i + 1) % 8;
        let want = (1.0 - a) * (1.0 - b) * f(i, j)
            + a * (1.0 - b) * f(i1, j)
            + (1.0 - a) * b * f(i, j + 1)
            + a * b * f(i1, j + 1);
        let got = view.value(&[x0, x1]).unwrap();
        assert!((got - want).abs() < 1e-5, "({x0}, {x1}): {got}, by hand {want}");
    }
}

#[test]
fn a_view_reports_the_policy_it_was_given() {
    let axes = [Axis::bounded(0.0, 1.0, 2)];
    let bytes = build(&axes, &[0.0, 1.0], None, Role::Maximize);
    let t = Table::from_bytes(&bytes).unwrap();
    let view = ValueTable::<1>::new(&t).unwrap();
    assert_eq!(view.policy(), DomainPolicy::Reject, "the default");
    assert_eq!(view.with_policy(DomainPolicy::Conservative).policy(), DomainPolicy::Conservative);
    assert_eq!(
        view.with_policy(DomainPolicy::Conservative).with_policy(DomainPolicy::Reject).policy(),
        DomainPolicy::Reject
    );
}
