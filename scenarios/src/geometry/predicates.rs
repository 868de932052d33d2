//! Exact orientation and in-circle tests on integer points.
//!
//! The generator draws coordinates on the integer lattice `0..2^53` (the 53 bits of a uniform
//! float, before scaling by the side), so both predicates can be computed exactly: the
//! orientation determinant fits an `i128`, the in-circle determinant a 256-bit integer
//! ([`Wide`]). Exact signs make the Delaunay triangulation a function of the points alone (and
//! of the insertion order where four points are exactly cocircular), never of rounding.
//!
//! **Invariant:** coordinates are at most [`MAX_COORDINATE`] in magnitude; within that bound
//! every intermediate value fits and the signs are exact.

/// The largest coordinate magnitude the predicates accept (2^54: the lattice is `0..2^53`).
pub const MAX_COORDINATE: i64 = 1 << 54;

/// A lattice point.
pub type Lattice = (i64, i64);

/// The sign of the orientation of `c` relative to the directed line `a -> b`: positive if `c` is
/// to the left (`a, b, c` counter-clockwise), negative to the right, 0 on the line.
pub fn orient(a: Lattice, b: Lattice, c: Lattice) -> i32 {
    let (abx, aby) = (i128::from(b.0 - a.0), i128::from(b.1 - a.1));
    let (acx, acy) = (i128::from(c.0 - a.0), i128::from(c.1 - a.1));
    sign_i128(abx * acy - aby * acx)
}

/// The sign of the in-circle determinant: positive if `d` lies strictly inside the circle
/// through the counter-clockwise triangle `a, b, c`, negative outside, 0 on it.
pub fn incircle(a: Lattice, b: Lattice, c: Lattice, d: Lattice) -> i32 {
    let (adx, ady) = (i128::from(a.0 - d.0), i128::from(a.1 - d.1));
    let (bdx, bdy) = (i128::from(b.0 - d.0), i128::from(b.1 - d.1));
    let (cdx, cdy) = (i128::from(c.0 - d.0), i128::from(c.1 - d.1));
    // Each lift is below 2^111 and each 2x2 minor below 2^111 in magnitude, so each product is
    // below 2^222 and the sum below 2^224: exact in 256 bits.
    let a_lift = adx * adx + ady * ady;
    let b_lift = bdx * bdx + bdy * bdy;
    let c_lift = cdx * cdx + cdy * cdy;
    let bc = bdx * cdy - bdy * cdx;
    let ca = cdx * ady - cdy * adx;
    let ab = adx * bdy - ady * bdx;
    Wide::product(a_lift, bc).add(Wide::product(b_lift, ca)).add(Wide::product(c_lift, ab)).sign()
}

fn sign_i128(value: i128) -> i32 {
    match value.cmp(&0) {
        std::cmp::Ordering::Less => -1,
        std::cmp::Ordering::Equal => 0,
        std::cmp::Ordering::Greater => 1,
    }
}

/// A 256-bit two's-complement integer: just enough arithmetic for [`incircle`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Wide {
    high: u128,
    low: u128,
}

impl Wide {
    /// The exact product of two `i128`s whose magnitudes are below 2^127.
    fn product(a: i128, b: i128) -> Wide {
        let negative = (a < 0) != (b < 0);
        let (a, b) = (a.unsigned_abs(), b.unsigned_abs());
        let mask = u128::from(u64::MAX);
        let (a_hi, a_lo) = (a >> 64, a & mask);
        let (b_hi, b_lo) = (b >> 64, b & mask);
        let lo_lo = a_lo * b_lo;
        let hi_lo = a_hi * b_lo;
        let lo_hi = a_lo * b_hi;
        let hi_hi = a_hi * b_hi;
        // The middle column: the top half of lo_lo plus the low halves of the cross terms.
        let middle = (lo_lo >> 64) + (hi_lo & mask) + (lo_hi & mask);
        let low = (lo_lo & mask) | (middle << 64);
        let high = hi_hi + (hi_lo >> 64) + (lo_hi >> 64) + (middle >> 64);
        let magnitude = Wide { high, low };
        if negative {
            magnitude.negate()
        } else {
            magnitude
        }
    }

    fn negate(self) -> Wide {
        let low = (!self.low).wrapping_add(1);
        let high = (!self.high).wrapping_add(u128::from(low == 0));
        Wide { high, low }
    }

    fn add(self, other: Wide) -> Wide {
        let (low, carry) = self.low.overflowing_add(other.low);
        let high = self.high.wrapping_add(other.high).wrapping_add(u128::from(carry));
        Wide { high, low }
    }

    fn sign(self) -> i32 {
        if self.high >> 127 == 1 {
            -1
        } else if self.high == 0 && self.low == 0 {
            0
        } else {
            1
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_signs() {
        assert_eq!(orient((0, 0), (1, 0), (0, 1)), 1);
        assert_eq!(orient((0, 0), (0, 1), (1, 0)), -1);
        assert_eq!(orient((0, 0), (1, 1), (3, 3)), 0);
        let big = (1 << 53) - 1;
        assert_eq!(orient((0, 0), (big, 1), (big - 1, 1)), 1);
    }

    #[test]
    fn incircle_signs_including_exact_cocircularity() {
        let (a, b, c) = ((0, 0), (10, 0), (0, 10));
        assert_eq!(incircle(a, b, c, (5, 5)), 1);
        assert_eq!(incircle(a, b, c, (10, 10)), 0, "the square's fourth corner is on the circle");
        assert_eq!(incircle(a, b, c, (11, 11)), -1);
        // Near the top of the lattice, where f64 would round: the fourth corner of a huge
        // square is exactly on the circle, one unit further out is outside.
        let big = (1 << 53) - 1;
        let (a, b, c) = ((0, 0), (big, 0), (0, big));
        assert_eq!(incircle(a, b, c, (big, big)), 0);
        assert_eq!(incircle(a, b, c, (big, big + 1)), -1);
        assert_eq!(incircle(a, b, c, (big - 1, big)), 1);
    }

    #[test]
    fn wide_products_agree_with_i128_where_it_fits() {
        for (a, b) in [(3i128, 4i128), (-3, 4), (3, -4), (-3, -4), (1 << 60, 1 << 60), (-(1 << 62), 1 << 63)] {
            let wide = Wide::product(a, b);
            let exact = a * b;
            assert_eq!(wide.low, exact as u128, "{a} * {b}");
            assert_eq!(wide.high, if exact < 0 { u128::MAX } else { 0 });
        }
        let big = Wide::product(1 << 120, 1 << 100);
        assert_eq!((big.high, big.low), (1 << 92, 0));
        assert_eq!(big.add(Wide::product(-(1 << 120), 1 << 100)).sign(), 0);
    }
}
