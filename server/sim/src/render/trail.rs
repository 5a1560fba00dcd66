//! The vehicle's past positions, bounded in memory.

use crate::frames::Vec3;

/// The most points a [`Trail`] holds: about 37 s of flight at the 55 Hz control rate, and 48 KiB
/// per rendered env.
pub const TRAIL_CAPACITY: usize = 2048;

/// A fixed-capacity ring buffer of positions: once full, each push drops the oldest point.
#[derive(Debug, Clone, PartialEq)]
pub struct Trail {
    points: Vec<Vec3>,
    /// Index of the oldest point once the buffer is full; 0 before.
    head: usize,
    capacity: usize,
}

impl Default for Trail {
    fn default() -> Self {
        Self::new()
    }
}

impl Trail {
    /// An empty trail of [`TRAIL_CAPACITY`] points.
    pub fn new() -> Self {
        Self::with_capacity(TRAIL_CAPACITY)
    }

    /// An empty trail of `capacity` points, at most [`TRAIL_CAPACITY`].
    pub fn with_capacity(capacity: usize) -> Self {
        let capacity = capacity.min(TRAIL_CAPACITY);
        // Allocated once here so that pushing during a flight never reallocates.
        Self { points: Vec::with_capacity(capacity), head: 0, capacity }
    }

    /// Appends `p`, dropping the oldest point when full. A non-finite `p` is not recorded, so
    /// the trail of a diverging flight stays drawable up to the divergence.
    pub fn push(&mut self, p: Vec3) {
        if self.capacity == 0 || !p.iter().all(|x| x.is_finite()) {
            return;
        }
        if self.points.len() < self.capacity {
            self.points.push(p);
        } else {
            self.points[self.head] = p;
            self.head = (self.head + 1) % self.capacity;
        }
    }

    /// Removes every point, keeping the allocation (for a new episode).
    pub fn clear(&mut self) {
        self.points.clear();
        self.head = 0;
    }

    /// Number of points held.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no point is held.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The most points this trail holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The points, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &Vec3> + '_ {
        let (newer, older) = self.points.split_at(self.head);
        older.iter().chain(newer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xs(trail: &Trail) -> Vec<f64> {
        trail.iter().map(|p| p.x).collect()
    }

    fn at(x: f64) -> Vec3 {
        Vec3::new(x, 0.0, 0.0)
    }

    #[test]
    fn keeps_the_newest_points_oldest_first_once_wrapped() {
        let mut trail = Trail::with_capacity(3);
        for i in 0..3 {
            trail.push(at(f64::from(i)));
        }
        assert_eq!(xs(&trail), [0.0, 1.0, 2.0]);
        // Wrap more than once, ending at a head that is neither 0 nor the end.
        for i in 3..8 {
            trail.push(at(f64::from(i)));
            assert_eq!(trail.len(), 3);
        }
        assert_eq!(xs(&trail), [5.0, 6.0, 7.0]);
    }

    #[test]
    fn capacity_is_bounded_and_never_exceeded() {
        let mut trail = Trail::with_capacity(usize::MAX);
        assert_eq!(trail.capacity(), TRAIL_CAPACITY);
        for i in 0..(TRAIL_CAPACITY + 10) {
            trail.push(at(i as f64));
        }
        assert_eq!(trail.len(), TRAIL_CAPACITY);
        assert!(trail.points.capacity() <= TRAIL_CAPACITY, "grew past its bound");
        assert_eq!(trail.iter().next().map(|p| p.x), Some(10.0));
        assert_eq!(trail.iter().last().map(|p| p.x), Some((TRAIL_CAPACITY + 9) as f64));
    }

    #[test]
    fn clear_empties_and_restarts_in_order() {
        let mut trail = Trail::with_capacity(2);
        for i in 0..5 {
            trail.push(at(f64::from(i)));
        }
        trail.clear();
        assert!(trail.is_empty());
        assert_eq!(trail.iter().count(), 0);
        trail.push(at(10.0));
        trail.push(at(11.0));
        trail.push(at(12.0));
        assert_eq!(xs(&trail), [11.0, 12.0]);
    }

    #[test]
    fn non_finite_points_and_zero_capacity_are_ignored() {
        let mut trail = Trail::with_capacity(4);
        trail.push(at(1.0));
        trail.push(Vec3::new(f64::NAN, 0.0, 0.0));
        trail.push(Vec3::new(0.0, f64::INFINITY, 0.0));
        assert_eq!(xs(&trail), [1.0]);

        let mut none = Trail::with_capacity(0);
        none.push(at(1.0));
        assert!(none.is_empty());
    }
}
