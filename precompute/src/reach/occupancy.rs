//! The road area a vehicle may occupy: a reachable set's positions and headings turned into a
//! convex polygon that holds the body (a `length x width` rectangle centred at `(s_x, s_y)`
//! along `ψ`) for every state of the set.
//!
//! The polygon is the intersection of `K` half-planes `d_k · p <= h(d_k)`, `d_k` at equal
//! angles: `h(d) = h_P(d) + max_{ψ ∈ Ψ} h_B(ψ, d)` bounds the support of the occupancy, with
//! `P` the set's projection on `(s_x, s_y)`, `Ψ` its heading interval and
//! `h_B(ψ, d) = (l/2) |d · (cos ψ, sin ψ)| + (w/2) |d · (-sin ψ, cos ψ)|` the body's support
//! at heading `ψ`. Over `Ψ` the body's support is maximal at an end or, where `Ψ` holds one,
//! at a diagonal (`ψ - θ ≡ ±atan(w/l)` mod π, value the half-diagonal): exact, not sampled.
//! Position and heading are taken apart (a heading is paired with every position), which
//! is where this encloses more than the exact occupancy.
//!
//! Vertices are stored as `f32`: every `h(d_k)` is raised by the largest `f32` rounding of a
//! vertex (times √2) and the rounded vertices' convex hull is taken with strict turns, so the
//! stored polygon holds the set and is accepted by the run time's
//! [`reachtab_runtime::occupancy::ConvexPolygon::new`].

use super::interval::Interval;
use super::vehicle::Vehicle;
use super::zonotope::{SetError, Zonotope};

/// The largest `(l/2) |cos(ψ - θ)| + (w/2) |sin(ψ - θ)|` over `ψ ∈ psi`: the support of a
/// `length x width` rectangle turned by any heading of `psi`, in the direction of angle
/// `theta`. Rounded up.
pub fn body_support(length: f64, width: f64, psi: Interval, theta: f64) -> f64 {
    let (a, b) = (0.5 * length, 0.5 * width);
    let g = |phi: f64| a * phi.cos().abs() + b * phi.sin().abs();
    let (lo, hi) = (psi.lo - theta, psi.hi - theta);
    let diag = a.hypot(b);
    let star = b.atan2(a);
    let pi = core::f64::consts::PI;
    // A critical angle ±star + kπ inside [lo, hi]: the half-diagonal.
    let holds = |c: f64| {
        let k = ((lo - c) / pi).ceil();
        c + k * pi <= hi
    };
    let best = if hi - lo >= pi || holds(star) || holds(-star) { diag } else { g(lo).max(g(hi)) };
    // The library's sin/cos and the sums: a relative 1e-14 covers them.
    (best * (1.0 + 1e-14)).next_up().min(diag * (1.0 + 1e-14))
}

/// The occupancy polygon (counter-clockwise, `f32`) of `set` (the six states
/// `β, ψ, ψ', v, s_x, s_y`) with the vehicle's body, from `directions` (>= 8) support
/// directions.
pub fn occupancy_polygon(set: &Zonotope, vehicle: &Vehicle, directions: usize) -> Result<Vec<[f32; 2]>, SetError> {
    occupancy_polygon_of(core::slice::from_ref(set), vehicle, directions)
}

/// The occupancy polygon of the union of `sets` (a time interval's parts): in each
/// direction the largest of the sets' supports, each with its own heading range.
pub fn occupancy_polygon_of(
    sets: &[Zonotope],
    vehicle: &Vehicle,
    directions: usize,
) -> Result<Vec<[f32; 2]>, SetError> {
    if sets.is_empty() {
        return Err(SetError::Dimension("no set to take the occupancy of".into()));
    }
    let k = directions.max(8);
    let angles: Vec<f64> = (0..k).map(|i| i as f64 * core::f64::consts::TAU / k as f64).collect();
    let units: Vec<[f64; 2]> = angles.iter().map(|a| [a.cos(), a.sin()]).collect();
    let mut h = vec![f64::NEG_INFINITY; k];
    for set in sets {
        if set.dim() != 6 {
            return Err(SetError::Dimension(format!("a {}-set is not a vehicle's state set", set.dim())));
        }
        let psi = set.interval_hull()[1];
        if !psi.is_finite() {
            return Err(SetError::NonFinite("the heading's range"));
        }
        let plane = set.project(&[4, 5])?.supports_planar(&units)?;
        for ((hk, &th), p) in h.iter_mut().zip(&angles).zip(plane) {
            *hk = hk.max(p + body_support(vehicle.length, vehicle.width, psi, th));
        }
    }
    if !h.iter().all(|x| x.is_finite()) {
        return Err(SetError::NonFinite("a support of the occupancy"));
    }
    // Consecutive lines d_i · p = h_i, d_j · p = h_j meet at
    // p = (h_i d_j^⊥ - h_j d_i^⊥) / (d_i × d_j), with d^⊥ = (-d_y, d_x) and d_i × d_j = sin(Δ).
    let vertex = |h: &[f64], i: usize| -> [f64; 2] {
        let j = (i + 1) % k;
        let (ci, si) = (angles[i].cos(), angles[i].sin());
        let (cj, sj) = (angles[j].cos(), angles[j].sin());
        let det = ci * sj - si * cj;
        [(h[i] * sj - h[j] * si) / det, (h[j] * ci - h[i] * cj) / det]
    };
    // Raise every line by δ, a bound on how far a stored vertex lies from the exact vertex
    // of the raised lines: the f32 rounding of each coordinate (relative 2^-24, √2 for the
    // two) and the f64 evaluation above (a few roundings divided by sin(2π/k) >= 1/k: a
    // relative 1e-12 k covers them). The hull of vertices
    // each within δ of a convex polygon's holds that polygon eroded by δ, and the raised
    // polygon eroded by δ is the unraised one.
    let mag = (0..k).map(|i| vertex(&h, i)).map(|v| v[0].abs().max(v[1].abs())).fold(0.0f64, f64::max);
    let mag = mag * 1.01 + 1.0;
    let delta = (2.0f64.sqrt() * mag * 2.0f64.powi(-24) * (1.0 + 1e-6) + mag * 1e-12 * k as f64 + 1e-9).next_up();
    for x in h.iter_mut() {
        *x += delta;
    }
    let pts: Vec<[f32; 2]> = (0..k)
        .map(|i| {
            let v = vertex(&h, i);
            [v[0] as f32, v[1] as f32]
        })
        .collect();
    Ok(strict_hull(&pts))
}

/// The convex hull of `f32` points, counter-clockwise, with collinear and repeated points
/// dropped (Andrew's monotone chain; orientations in `f64`, exact for `f32` inputs of similar
/// magnitude).
pub fn strict_hull(points: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let mut p: Vec<[f32; 2]> = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f32; 2], a: [f32; 2], b: [f32; 2]| {
        let (ox, oy) = (f64::from(o[0]), f64::from(o[1]));
        (f64::from(a[0]) - ox) * (f64::from(b[1]) - oy) - (f64::from(a[1]) - oy) * (f64::from(b[0]) - ox)
    };
    let mut hull: Vec<[f32; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f32; 2]>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use nalgebra::{DMatrix, DVector};
    use reachtab_runtime::occupancy::ConvexPolygon;

    /// Whether `p` lies in the counter-clockwise convex polygon (or on its edge).
    fn inside(poly: &[[f32; 2]], p: [f64; 2]) -> bool {
        (0..poly.len()).all(|i| {
            let a = poly[i].map(f64::from);
            let b = poly[(i + 1) % poly.len()].map(f64::from);
            (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
        })
    }

    fn area(poly: &[[f32; 2]]) -> f64 {
        (0..poly.len())
            .map(|i| {
                let a = poly[i].map(f64::from);
                let b = poly[(i + 1) % poly.len()].map(f64::from);
                a[0] * b[1] - a[1] * b[0]
            })
            .sum::<f64>()
            / 2.0
    }

    /// The body's support over a heading interval: at least every sampled heading's and at
    /// most the densest sample's plus the rounding slack; a whole turn gives the
    /// half-diagonal.
    #[test]
    fn the_body_support_is_the_maximum_over_the_headings() {
        let mut r = SplitMix64::new(4);
        for _ in 0..2000 {
            let (l, w) = (1.0 + 5.0 * r.next_f64(), 0.5 + 2.0 * r.next_f64());
            let c = 8.0 * (r.next_f64() - 0.5);
            let half = 0.6 * r.next_f64() * r.next_f64();
            let psi = Interval { lo: c - half, hi: c + half };
            let th = 7.0 * (r.next_f64() - 0.5);
            let got = body_support(l, w, psi, th);
            let sampled = (0..=4000)
                .map(|i| {
                    let p = psi.lo + (psi.hi - psi.lo) * i as f64 / 4000.0;
                    0.5 * l * (p - th).cos().abs() + 0.5 * w * (p - th).sin().abs()
                })
                .fold(0.0f64, f64::max);
            assert!(got >= sampled, "{got} < {sampled}");
            // Between samples the function moves by at most (l + w) / 2 per radian.
            assert!(got <= sampled + 0.5 * (l + w) * (psi.hi - psi.lo) / 4000.0 + 1e-12, "{got} > {sampled}");
        }
        let whole = body_support(4.0, 2.0, Interval { lo: 0.0, hi: 7.0 }, 0.3);
        assert!((whole - 5.0f64.sqrt()).abs() < 1e-12);
    }

    /// Bodies of states sampled in the set (generators at random signs, half at vertices)
    /// lie in the polygon, corners included; the run time accepts it; a point set's polygon
    /// is the body rectangle itself up to the rounding margin (the axes are among the
    /// directions).
    #[test]
    fn the_polygon_holds_every_body_and_is_tight_for_a_point() {
        let veh = Vehicle::paper();
        let mut r = SplitMix64::new(8);
        for case in 0..40 {
            let c = DVector::from_fn(6, |i, _| if i == 4 { 50.0 * r.next_f64() } else { r.next_f64() - 0.5 });
            let g = DMatrix::from_fn(6, 12, |i, _| (r.next_f64() - 0.5) * if i == 1 { 0.05 } else { 0.3 });
            let z = Zonotope::new(c, g).unwrap();
            let poly = occupancy_polygon(&z, &veh, 32).unwrap();
            ConvexPolygon::new(&poly).unwrap_or_else(|e| panic!("case {case}: {e:?}"));
            for n in 0..400 {
                let beta = DVector::from_fn(12, |_, _| {
                    if n % 2 == 0 { if r.next_f64() < 0.5 { -1.0 } else { 1.0 } } else { 2.0 * r.next_f64() - 1.0 }
                });
                let x = z.center() + z.generators() * beta;
                let (ps, cs) = x[1].sin_cos();
                for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                    let (bx, by) = (a * veh.length / 2.0, b * veh.width / 2.0);
                    let p = [x[4] + cs * bx - ps * by, x[5] + ps * bx + cs * by];
                    assert!(inside(&poly, p), "case {case}: corner {p:?} outside");
                }
            }
        }
        // Single states: the body's exact corners (on the polygon's boundary but for the
        // rounding margin) lie inside the f32 polygon.
        for _ in 0..2000 {
            let (x, y, psi) = (200.0 * r.next_f64(), 10.0 * r.next_f64() - 5.0, 0.6 * r.next_f64() - 0.3);
            let point = Zonotope::point(DVector::from_vec(vec![0.0, psi, 0.0, 15.0, x, y]));
            let poly = occupancy_polygon(&point, &veh, 32).unwrap();
            let (ps, cs) = psi.sin_cos();
            for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                let (bx, by) = (a * veh.length / 2.0, b * veh.width / 2.0);
                let p = [x + cs * bx - ps * by, y + ps * bx + cs * by];
                assert!(inside(&poly, p), "corner {p:?} of a single state outside");
            }
        }
        let point = Zonotope::point(DVector::from_vec(vec![0.0, 0.0, 0.0, 15.0, 10.0, 1.0]));
        let poly = occupancy_polygon(&point, &veh, 32).unwrap();
        ConvexPolygon::new(&poly).unwrap();
        let a = area(&poly);
        assert!(poly.len() <= 32 && (a - veh.length * veh.width).abs() < 1e-4, "{a} {poly:?}");
    }

    /// The polygon of two sets holds the bodies of both (sampled at their vertices and
    /// inside), and is the smallest over each direction: no larger than the polygon of the
    /// sets' convex hull enclosure.
    #[test]
    fn the_polygon_of_parts_holds_every_part() {
        let veh = Vehicle::paper();
        let mut r = SplitMix64::new(21);
        for case in 0..30 {
            let parts: Vec<Zonotope> = (0..2)
                .map(|j| {
                    let c = DVector::from_fn(6, |i, _| {
                        if i == 4 { 3.0 * j as f64 + r.next_f64() } else { 0.3 * (r.next_f64() - 0.5) }
                    });
                    let g = DMatrix::from_fn(6, 8, |i, _| (r.next_f64() - 0.5) * if i == 1 { 0.05 } else { 0.3 });
                    Zonotope::new(c, g).unwrap()
                })
                .collect();
            let poly = occupancy_polygon_of(&parts, &veh, 32).unwrap();
            ConvexPolygon::new(&poly).unwrap_or_else(|e| panic!("case {case}: {e:?}"));
            for z in &parts {
                for n in 0..200 {
                    let beta = DVector::from_fn(8, |_, _| {
                        if n % 2 == 0 { if r.next_f64() < 0.5 { -1.0 } else { 1.0 } } else { 2.0 * r.next_f64() - 1.0 }
                    });
                    let x = z.center() + z.generators() * beta;
                    let (ps, cs) = x[1].sin_cos();
                    for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                        let (bx, by) = (a * veh.length / 2.0, b * veh.width / 2.0);
                        let p = [x[4] + cs * bx - ps * by, x[5] + ps * bx + cs * by];
                        assert!(inside(&poly, p), "case {case}: corner {p:?} outside");
                    }
                }
            }
            let hull = parts[0].hull_enclosure(&parts[1]).unwrap();
            let whole = occupancy_polygon(&hull, &veh, 32).unwrap();
            assert!(area(&poly) <= area(&whole) + 1e-6, "case {case}");
        }
        assert!(occupancy_polygon_of(&[], &veh, 32).is_err());
    }
}
