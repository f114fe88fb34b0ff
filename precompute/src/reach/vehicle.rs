//! The closed loop of Althoff & Dolan's controlled vehicle: a single-track model with linear
//! tyres and a tracking controller that sees the state through bounded sensor noise. Written
//! once over [`Scalar`], so the same function gives the simulation (`f64`), the linearization
//! (jets at a point) and the Lagrange remainder's Hessian bounds (interval jets over a box).
//!
//! State `x = (β, ψ, ψ', v, s_x, s_y)`: slip angle, heading, yaw rate, speed, position.
//! Reference `w = (s_x,d, s_y,d, ψ_d, ψ'_d, v_d)`, held over each step. Noise `u = (u_x, u_y,
//! u_ψ, u_ψ', u_v)`. Control:
//!
//! - `δ = k1 (cos ψ_d (s_y,d - s_y - u_y) - sin ψ_d (s_x,d - s_x - u_x)) + k2 (ψ_d - ψ - u_ψ)
//!   + k3 (ψ'_d - ψ' - u_ψ')`
//! - `a = k4 (cos ψ_d (s_x,d - s_x - u_x) + sin ψ_d (s_y,d - s_y - u_y)) + k5 (v_d - v - u_v)`
//!
//! Dynamics: `β' = ((C_r l_r - C_f l_f) / (m v²) - 1) ψ' + (C_f δ - (C_f + C_r) β) / (m v)`,
//! `ψ'' = ((C_r l_r - C_f l_f) β - (C_f l_f² + C_r l_r²) ψ' / v + C_f l_f δ) / I_z`, `v' = a`,
//! `s_x' = v cos(β + ψ)`, `s_y' = v sin(β + ψ)`.

use super::jet::Scalar;

/// Number of states.
pub const STATES: usize = 6;
/// Number of noise inputs.
pub const NOISE: usize = 5;
/// Number of reference entries.
pub const REFERENCE: usize = 5;

/// The vehicle and its controller (the paper's Table I).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Mass (kg).
    pub m: f64,
    /// Yaw inertia (kg m²).
    pub iz: f64,
    /// Front cornering stiffness (N/rad).
    pub cf: f64,
    /// Rear cornering stiffness (N/rad).
    pub cr: f64,
    /// Centre of gravity to front axle (m).
    pub lf: f64,
    /// Centre of gravity to rear axle (m).
    pub lr: f64,
    /// Controller gains k1..k5.
    pub k: [f64; 5],
    /// Body length (m).
    pub length: f64,
    /// Body width (m).
    pub width: f64,
}

impl Vehicle {
    /// The paper's car.
    pub fn paper() -> Self {
        Self {
            m: 1573.0,
            iz: 2873.0,
            cf: 8.0e4,
            cr: 8.0e4,
            lf: 1.1,
            lr: 1.58,
            k: [1.0, 10.0, 2.0, 1.0, 10.0],
            length: 4.5,
            width: 1.8,
        }
    }

    /// Every parameter finite and positive (gains non-negative); the first that is not.
    pub fn check(&self) -> Result<(), &'static str> {
        let named = [
            ("m", self.m),
            ("Iz", self.iz),
            ("Cf", self.cf),
            ("Cr", self.cr),
            ("lf", self.lf),
            ("lr", self.lr),
            ("length", self.length),
            ("width", self.width),
        ];
        if let Some((n, _)) = named.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            return Err(n);
        }
        if self.k.iter().any(|k| !(k.is_finite() && *k >= 0.0)) {
            return Err("k");
        }
        Ok(())
    }

    /// The steering angle and acceleration the controller commands.
    pub fn control<T: Scalar>(&self, x: &[T; STATES], w: &[f64; REFERENCE], u: &[T; NOISE]) -> (T, T) {
        let c = T::cst;
        let [_, psi, dpsi, v, sx, sy] = *x;
        let [ux, uy, upsi, udpsi, uv] = *u;
        let (cw, sw) = (w[2].cos(), w[2].sin());
        let ex = c(w[0]) - sx - ux;
        let ey = c(w[1]) - sy - uy;
        let k = &self.k;
        let delta =
            c(k[0]) * (c(cw) * ey - c(sw) * ex) + c(k[1]) * (c(w[2]) - psi - upsi) + c(k[2]) * (c(w[3]) - dpsi - udpsi);
        let accel = c(k[3]) * (c(cw) * ex + c(sw) * ey) + c(k[4]) * (c(w[4]) - v - uv);
        (delta, accel)
    }

    /// The closed loop's `x'`.
    pub fn flow<T: Scalar>(&self, x: &[T; STATES], w: &[f64; REFERENCE], u: &[T; NOISE]) -> [T; STATES] {
        let c = T::cst;
        let (delta, accel) = self.control(x, w, u);
        let [beta, psi, dpsi, v, _, _] = *x;
        let inv_v = v.recip();
        let mv = c(1.0 / self.m) * inv_v;
        let arm = self.cr * self.lr - self.cf * self.lf;
        let dbeta = (c(arm) * mv * inv_v - c(1.0)) * dpsi + (c(self.cf) * delta - c(self.cf + self.cr) * beta) * mv;
        let ddpsi = (c(arm) * beta - c(self.cf * self.lf * self.lf + self.cr * self.lr * self.lr) * dpsi * inv_v
            + c(self.cf * self.lf) * delta)
            * c(1.0 / self.iz);
        let heading = beta + psi;
        [dbeta, dpsi, ddpsi, accel, v * heading.cos(), v * heading.sin()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reach::interval::Interval;
    use crate::reach::jet::Jet;
    use crate::rng::SplitMix64;

    type J = Jet<f64, 11>;
    type JI = Jet<Interval, 11>;

    fn jets<S: Scalar>(z: &[S; 11]) -> ([Jet<S, 11>; 6], [Jet<S, 11>; 5]) {
        (core::array::from_fn(|i| Jet::var(z[i], i)), core::array::from_fn(|i| Jet::var(z[6 + i], 6 + i)))
    }

    fn split(z: &[f64; 11]) -> ([f64; 6], [f64; 5]) {
        (core::array::from_fn(|i| z[i]), core::array::from_fn(|i| z[6 + i]))
    }

    const W: [f64; 5] = [30.0, 1.0, 0.1, 0.05, 15.0];

    fn random_z(r: &mut SplitMix64) -> [f64; 11] {
        let lo = [-0.05, -0.2, -0.5, 12.0, 28.0, 0.0, -0.1, -0.1, -0.01, -0.03, -0.1];
        let hi = [0.05, 0.3, 0.5, 18.0, 32.0, 2.0, 0.1, 0.1, 0.01, 0.03, 0.1];
        core::array::from_fn(|i| lo[i] + (hi[i] - lo[i]) * r.next_f64())
    }

    /// On the reference, driving straight at its speed, nothing changes but the position.
    #[test]
    fn on_a_straight_reference_the_car_keeps_going() {
        let v = Vehicle::paper();
        let x = [0.0, 0.0, 0.0, 15.0, 10.0, 2.0];
        let f = v.flow(&x, &[10.0, 2.0, 0.0, 0.0, 15.0], &[0.0; 5]);
        assert_eq!(f[..4], [0.0; 4]);
        assert!((f[4] - 15.0).abs() < 1e-12 && f[5].abs() < 1e-12);
        // A lateral offset to the left steers right (negative δ), a lag accelerates.
        let (delta, accel) = v.control(&[0.0, 0.0, 0.0, 15.0, 9.0, 2.5], &[10.0, 2.0, 0.0, 0.0, 15.0], &[0.0; 5]);
        assert!(delta < 0.0 && accel > 0.0);
    }

    #[test]
    fn jets_give_the_flows_derivatives_and_interval_jets_enclose_them() {
        let veh = Vehicle::paper();
        let mut r = SplitMix64::new(4);
        for _ in 0..50 {
            let z = random_z(&mut r);
            let (xj, uj) = jets::<f64>(&z);
            let fj: [J; 6] = veh.flow(&xj, &W, &uj);
            let (x, u) = split(&z);
            let f0 = veh.flow(&x, &W, &u);
            let h = 1e-6;
            for (i, fi) in fj.iter().enumerate() {
                assert!((fi.v - f0[i]).abs() < 1e-12);
                for a in 0..11 {
                    let (mut zp, mut zm) = (z, z);
                    zp[a] += h;
                    zm[a] -= h;
                    let (xp, up) = split(&zp);
                    let (xm, um) = split(&zm);
                    let d = (veh.flow(&xp, &W, &up)[i] - veh.flow(&xm, &W, &um)[i]) / (2.0 * h);
                    assert!((fi.g[a] - d).abs() < 1e-5 * (1.0 + d.abs()), "∂f{i}/∂z{a}: {} vs {d}", fi.g[a]);
                }
            }
            // A box around z: interval jets hold the jets of sampled points.
            let wd = 0.02 * r.next_f64();
            let bx: [Interval; 11] = core::array::from_fn(|i| {
                let s = wd * (1.0 + z[i].abs());
                Interval { lo: z[i] - s, hi: z[i] + s }
            });
            let (xi, ui) = jets::<Interval>(&bx);
            let fi: [JI; 6] = veh.flow(&xi, &W, &ui);
            for _ in 0..10 {
                let s: [f64; 11] = core::array::from_fn(|i| bx[i].lo + (bx[i].hi - bx[i].lo) * r.next_f64());
                let (xs, us) = jets::<f64>(&s);
                let fs: [J; 6] = veh.flow(&xs, &W, &us);
                for i in 0..6 {
                    assert!(fi[i].v.contains(fs[i].v));
                    for a in 0..11 {
                        assert!(fi[i].g[a].contains(fs[i].g[a]));
                        for b in 0..11 {
                            assert!(fi[i].h[a][b].contains(fs[i].h[a][b]), "H{i}[{a}][{b}]");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        assert_eq!(Vehicle::paper().check(), Ok(()));
        assert_eq!(Vehicle { iz: 0.0, ..Vehicle::paper() }.check(), Err("Iz"));
        assert_eq!(Vehicle { k: [1.0, f64::NAN, 1.0, 1.0, 1.0], ..Vehicle::paper() }.check(), Err("k"));
    }
}
