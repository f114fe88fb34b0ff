//! A block of `W` nodes at once: a plain array type with element-wise arithmetic, implementing
//! the runtime's `Real`, so the runtime's Hamiltonian formulas run over blocks of nodes and the
//! compiler turns them into vector instructions (8 lanes: one AVX2 register).

use reachtab_runtime::models::Real;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The widest block; scratch rows are padded to a multiple of it.
pub(crate) const MAX_W: usize = 16;

/// Aligned to 64 bytes (a whole AVX-512 register): without it LLVM's SLP vectorizer split the
/// Hamiltonian's 16-lane products into 1 + 8 + 4 + 1 + 2-lane pieces read at offsets of one
/// float from values just stored, and the failed store-to-load forwarding cost 30 % of the
/// non-WENO part of the kernel (air3D 101^3: upwind1 1.58 s -> 1.11 s, WENO5 1.16x faster).
/// Every build uses 16-node `Lanes` (8-node ones only for row tails): padded to 64 bytes,
/// 8-node blocks compiled 5x slower in the AVX2 build.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct Lanes<const W: usize>(pub [f32; W]);

impl<const W: usize> Lanes<W> {
    #[inline(always)]
    pub(crate) fn splat(v: f32) -> Self {
        Lanes([v; W])
    }
    /// Nodes `start .. start + W` of `v`. Callers pad their rows to whole blocks, so this is
    /// always a full block (a shorter slice is a bug in the caller and panics).
    #[inline(always)]
    pub(crate) fn load(v: &[f32], start: usize) -> Self {
        let mut out = [0.0f32; W];
        out.copy_from_slice(&v[start..start + W]);
        Lanes(out)
    }
}

macro_rules! binary {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const W: usize> $tr for Lanes<W> {
            type Output = Lanes<W>;
            #[inline(always)]
            fn $f(self, o: Lanes<W>) -> Lanes<W> {
                let mut r = self.0;
                for (a, b) in r.iter_mut().zip(&o.0) {
                    *a $op *b;
                }
                Lanes(r)
            }
        }
    };
}
binary!(Add, add, +=);
binary!(Sub, sub, -=);
binary!(Mul, mul, *=);
binary!(Div, div, /=);

impl<const W: usize> Neg for Lanes<W> {
    type Output = Lanes<W>;
    #[inline(always)]
    fn neg(self) -> Lanes<W> {
        let mut r = self.0;
        for v in r.iter_mut() {
            *v = -*v;
        }
        Lanes(r)
    }
}

impl<const W: usize> Real for Lanes<W> {
    const ZERO: Self = Lanes([0.0; W]);
    const HALF: Self = Lanes([0.5; W]);
    #[inline(always)]
    fn minimum(self, o: Self) -> Self {
        let mut r = self.0;
        for (a, b) in r.iter_mut().zip(&o.0) {
            *a = a.min(*b);
        }
        Lanes(r)
    }
    #[inline(always)]
    fn maximum(self, o: Self) -> Self {
        let mut r = self.0;
        for (a, b) in r.iter_mut().zip(&o.0) {
            *a = a.max(*b);
        }
        Lanes(r)
    }
    #[inline(always)]
    fn magnitude(self) -> Self {
        let mut r = self.0;
        for v in r.iter_mut() {
            *v = v.abs();
        }
        Lanes(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachtab_runtime::Role;
    use reachtab_runtime::models::{Air3d, Bounds, Parts, hamiltonian_from_parts};
    const W: usize = 8;

    /// The runtime formula on lanes equals the formula on each node alone, bit for bit.
    #[test]
    fn lanes_agree_with_scalars() {
        let m = Air3d { evader_speed: 5.0f32, pursuer_speed: 4.0, evader_turn_rate: 1.0, pursuer_turn_rate: 0.5 };
        let xs: Vec<[f32; 3]> = (0..W).map(|b| [b as f32 - 3.0, 2.0 - 0.7 * b as f32, 0.4 * b as f32]).collect();
        let ps: Vec<[f32; 3]> = (0..W).map(|b| [0.3 * b as f32 - 1.0, 0.5, -0.2 * b as f32 + 0.3]).collect();
        let roles = (Role::Maximize, Role::Minimize);
        let ub = reachtab_runtime::models::ControlAffine::control_bounds(&m);
        let db = reachtab_runtime::models::ControlAffine::disturbance_bounds(&m);
        let scalar: Vec<f32> =
            (0..W).map(|b| hamiltonian_from_parts(&Parts::of(&m, &xs[b]), &ps[b], (&ub, &db), roles)).collect();
        let parts: Vec<Parts<f32, 3, 1, 1>> = xs.iter().map(|x| Parts::of(&m, x)).collect();
        let lp: Parts<Lanes<W>, 3, 1, 1> = Parts {
            drift: std::array::from_fn(|k| Lanes(std::array::from_fn(|b| parts[b].drift[k]))),
            control: std::array::from_fn(|k| [Lanes(std::array::from_fn(|b| parts[b].control[k][0]))]),
            disturbance: std::array::from_fn(|k| [Lanes(std::array::from_fn(|b| parts[b].disturbance[k][0]))]),
        };
        let p: [Lanes<W>; 3] = std::array::from_fn(|k| Lanes(std::array::from_fn(|b| ps[b][k])));
        let lb = Bounds { lo: [Lanes::<W>::splat(ub.lo[0])], hi: [Lanes::splat(ub.hi[0])] };
        let ld = Bounds { lo: [Lanes::splat(db.lo[0])], hi: [Lanes::splat(db.hi[0])] };
        let lanes = hamiltonian_from_parts(&lp, &p, (&lb, &ld), roles);
        assert_eq!(lanes.0.to_vec(), scalar);
    }
}
