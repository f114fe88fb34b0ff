//! The classical fourth-order Runge–Kutta step the closed-loop studies integrate with.

/// One RK4 step of `x' = f(x)` of length `h`.
pub fn rk4_step<const N: usize>(x: &[f64; N], h: f64, f: impl Fn(&[f64; N]) -> [f64; N]) -> [f64; N] {
    let axpy = |k: &[f64; N], s: f64| -> [f64; N] { std::array::from_fn(|i| x[i] + s * k[i]) };
    let k1 = f(x);
    let k2 = f(&axpy(&k1, h / 2.0));
    let k3 = f(&axpy(&k2, h / 2.0));
    let k4 = f(&axpy(&k3, h));
    std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}
