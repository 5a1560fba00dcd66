//! Numbers of one env or of two envs at once, and 3-vectors of them: what the rigid body's RK4
//! (`rigid_body::step`) and the actuation chain (rate loop, mixer, motors, rotor forces) are
//! written in, so that one code steps one plant (`f64`) or two plants in lockstep (`Pair`,
//! both in one SSE2 register; `Plant::advance_pair`).
//!
//! Lane arithmetic is IEEE per lane, with no fused multiply-add, and the kernel is the same
//! sequence of operations for both: a pair's results are bit for bit those of each plant
//! stepped alone. Not nalgebra, whose 3-vectors need a scalar that simba implements (it has no
//! two-lane f64); measured in docs/benchmarks.md ("two plants per register"): the RK4 of two
//! plants in one `Pair` costs 0.6 of two scalar ones in instructions. Four lanes
//! (`wide::f64x4`, two SSE2 registers each) spill so much that they cost 0.75.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Two envs' `f64`s.
pub(crate) type Pair = wide::f64x2;

/// `f64` or `Pair`.
pub(crate) trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    fn sqrt(self) -> Self;
    /// The larger of the two, `o` where `self` is NaN (as `f64::max` with a number `o`).
    fn max(self, o: Self) -> Self;
    /// The smaller of the two, `o` where `self` is NaN (as `f64::min` with a number `o`).
    fn min(self, o: Self) -> Self;
}

impl Lane for f64 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }

    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }

    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        f64::min(self, o)
    }
}

impl Lane for Pair {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Pair::splat(x)
    }

    #[inline(always)]
    fn sqrt(self) -> Self {
        Pair::sqrt(self)
    }

    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Pair::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Pair::min(self, o)
    }
}

/// Lane 0 from `a`, lane 1 from `b`, element by element.
#[inline(always)]
pub(crate) fn pair4(a: &[f64; 4], b: &[f64; 4]) -> [Pair; 4] {
    std::array::from_fn(|i| Pair::new([a[i], b[i]]))
}

/// Lane 0 and lane 1 of each element.
#[inline(always)]
pub(crate) fn split4(x: &[Pair; 4]) -> ([f64; 4], [f64; 4]) {
    let x = x.map(Pair::to_array);
    (x.map(|l| l[0]), x.map(|l| l[1]))
}

/// A 3-vector of lanes, with nalgebra's order of operations where it has one.
#[derive(Debug, Clone, Copy)]
pub(crate) struct V3<T> {
    pub x: T,
    pub y: T,
    pub z: T,
}

impl<T: Lane> V3<T> {
    #[inline(always)]
    pub fn new(x: T, y: T, z: T) -> Self {
        Self { x, y, z }
    }

    #[inline(always)]
    pub fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }

    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }

    /// `h * self`.
    #[inline(always)]
    pub fn scale(self, h: T) -> Self {
        Self::new(h * self.x, h * self.y, h * self.z)
    }

    /// `self / h`, as nalgebra divides a vector by a scalar.
    #[inline(always)]
    pub fn unscale(self, h: T) -> Self {
        Self::new(self.x / h, self.y / h, self.z / h)
    }

    #[inline(always)]
    pub fn component_mul(self, o: Self) -> Self {
        Self::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }

    #[inline(always)]
    pub fn component_div(self, o: Self) -> Self {
        Self::new(self.x / o.x, self.y / o.y, self.z / o.z)
    }

    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        Self::new(self.y * o.z - self.z * o.y, self.z * o.x - self.x * o.z, self.x * o.y - self.y * o.x)
    }

    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
}

impl V3<f64> {
    #[inline(always)]
    pub fn of(v: &crate::frames::Vec3) -> Self {
        Self::new(v.x, v.y, v.z)
    }

    #[inline(always)]
    pub fn vec3(self) -> crate::frames::Vec3 {
        crate::frames::Vec3::new(self.x, self.y, self.z)
    }
}

impl V3<Pair> {
    /// Lane 0 from `a`, lane 1 from `b`.
    #[inline(always)]
    pub fn pair(a: V3<f64>, b: V3<f64>) -> Self {
        Self::new(Pair::new([a.x, b.x]), Pair::new([a.y, b.y]), Pair::new([a.z, b.z]))
    }

    /// Lane 0 and lane 1.
    #[inline(always)]
    pub fn split(self) -> (V3<f64>, V3<f64>) {
        let (x, y, z) = (self.x.to_array(), self.y.to_array(), self.z.to_array());
        (V3::new(x[0], y[0], z[0]), V3::new(x[1], y[1], z[1]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::Vec3;

    #[test]
    fn v3_follows_nalgebra_bit_for_bit() {
        let (a, b) = (Vec3::new(0.3, -1.7, 2.9), Vec3::new(-4.1, 0.05, 1.3e-3));
        let (la, lb) = (V3::of(&a), V3::of(&b));
        assert_eq!(la.cross(lb).vec3(), a.cross(&b));
        assert_eq!(la.dot(lb), a.dot(&b));
        assert_eq!(la.scale(0.7).vec3(), 0.7 * a);
        assert_eq!(la.unscale(0.7).vec3(), a / 0.7);
        assert_eq!(la.component_div(lb).vec3(), a.component_div(&b));
        for signs in [[-0.0, -0.0, -0.0], [-0.0, 0.0, 0.0]] {
            let z = Vec3::from(signs);
            assert_eq!(V3::of(&z).dot(V3::new(1.0, 1.0, 1.0)).to_bits(), z.dot(&Vec3::repeat(1.0)).to_bits());
        }
    }

    #[test]
    fn a_pair_is_its_two_lanes_alone() {
        let (a, b) = (V3::new(0.3, -1.7, 2.9), V3::new(-4.1, 0.05, 1.3e-3));
        let (c, d) = (V3::new(1.1, 2.2, -3.3), V3::new(9.0, -0.25, 7.5));
        let p = V3::pair(a, c).cross(V3::pair(b, d)).component_div(V3::pair(c, a));
        let (l0, l1) = p.split();
        let (e0, e1) = (a.cross(b).component_div(c), c.cross(d).component_div(a));
        assert_eq!((l0.x, l0.y, l0.z), (e0.x, e0.y, e0.z));
        assert_eq!((l1.x, l1.y, l1.z), (e1.x, e1.y, e1.z));
    }
}
