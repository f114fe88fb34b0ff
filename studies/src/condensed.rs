//! The prediction of a condensed MPC over three states and one input: the studies' MPCs
//! eliminate the states and optimize the inputs alone.

/// Free response and input responses of `x(k+1) = A x(k) + B u(k) + C` over `n` steps from
/// `x`: `free[i]` is `x(i+1)` with all inputs zero, and `g[i][k]` the effect of `u(k)` on
/// `x(i+1)` (`A^(i-k) B` for `k <= i`, zero after).
#[allow(clippy::type_complexity)]
pub(crate) fn responses(
    a: &[[f64; 3]; 3],
    b: [f64; 3],
    c: [f64; 3],
    x: [f64; 3],
    n: usize,
) -> (Vec<[f64; 3]>, Vec<Vec<[f64; 3]>>) {
    let mul = |y: [f64; 3]| -> [f64; 3] { std::array::from_fn(|i| (0..3).map(|j| a[i][j] * y[j]).sum()) };
    let mut free = Vec::with_capacity(n);
    let mut y = x;
    for _ in 0..n {
        let ay = mul(y);
        y = std::array::from_fn(|k| ay[k] + c[k]);
        free.push(y);
    }
    let mut g = vec![vec![[0.0; 3]; n]; n];
    for k in 0..n {
        let mut col = b;
        for row in g.iter_mut().skip(k) {
            row[k] = col;
            col = mul(col);
        }
    }
    (free, g)
}
