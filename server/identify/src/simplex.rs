//! A read-only view of argmin's Nelder–Mead simplex, and the points its next iteration may ask
//! for, so that they can be flown ahead in parallel.
//!
//! argmin keeps the simplex private; its serde form (feature `serde1`) is read instead. The
//! candidate points are computed with the same argmin-math operations, in the same order, as
//! `argmin::solver::neldermead`, so that they are bit-identical to what the solver then
//! requests. Getting one wrong costs only a serial flight, never a different result: the
//! solver decides, and every cost is a deterministic flight.

use argmin::solver::neldermead::NelderMead;
use argmin_math::{ArgminAdd, ArgminMul, ArgminSub};
use serde::Deserialize;

/// The simplex, best vertex first, and the solver's coefficients.
#[derive(Debug, Clone, Deserialize)]
pub(crate) struct Simplex {
    /// Reflection coefficient.
    alpha: f64,
    /// Expansion coefficient.
    gamma: f64,
    /// Contraction coefficient.
    rho: f64,
    /// Shrink coefficient.
    sigma: f64,
    /// Vertices and their costs, sorted by cost (after `init` and every iteration).
    #[serde(rename = "params")]
    pub(crate) vertices: Vec<(Vec<f64>, f64)>,
}

impl Simplex {
    pub(crate) fn of(nm: &NelderMead<Vec<f64>, f64>) -> Result<Self, serde_json::Error> {
        serde_json::from_value(serde_json::to_value(nm)?)
    }

    /// The best vertex.
    pub(crate) fn best(&self) -> &(Vec<f64>, f64) {
        &self.vertices[0]
    }

    /// Largest distance, in any coordinate, of a vertex from the best one.
    pub(crate) fn spread(&self) -> f64 {
        let b = &self.best().0;
        self.vertices.iter().flat_map(|(x, _)| x.iter().zip(b).map(|(v, w)| (v - w).abs())).fold(0.0, f64::max)
    }

    /// Centroid of all vertices but the worst (`NelderMead::calculate_centroid`).
    fn centroid(&self) -> Vec<f64> {
        let n = self.vertices.len() - 1;
        self.vertices
            .iter()
            .take(n)
            .skip(1)
            .fold(self.vertices[0].0.clone(), |acc, p| acc.add(&p.0))
            .mul(&(1.0 / (n as f64)))
    }

    /// The points of the next iteration, given the reflected point's cost when known.
    pub(crate) fn candidates(&self) -> Candidates {
        let x0 = self.centroid();
        let worst = &self.vertices[self.vertices.len() - 1].0;
        let reflected = x0.add(&x0.sub(worst).mul(&self.alpha));
        let expanded = x0.add(&reflected.sub(&x0).mul(&self.gamma));
        let outside = x0.add(&reflected.sub(&x0).mul(&self.rho));
        let inside = x0.add(&worst.sub(&x0).mul(&self.rho));
        Candidates { reflected, expanded, outside, inside }
    }

    /// Which second point the iteration needs once the reflected point's cost is known, as in
    /// `NelderMead::next_iter`; `None` when the reflection is accepted.
    pub(crate) fn second_step(&self, reflected_cost: f64) -> Option<Step> {
        let n = self.vertices.len();
        let (best, second_worst, worst) = (self.vertices[0].1, self.vertices[n - 2].1, self.vertices[n - 1].1);
        if reflected_cost < second_worst && reflected_cost >= best {
            None
        } else if reflected_cost < best {
            Some(Step::Expand)
        } else if reflected_cost < worst {
            Some(Step::ContractOutside)
        } else {
            Some(Step::ContractInside)
        }
    }

    /// Whether the contraction fails and the simplex shrinks.
    pub(crate) fn shrinks(&self, step: Step, reflected_cost: f64, contracted_cost: f64) -> bool {
        match step {
            Step::Expand => false,
            Step::ContractOutside => contracted_cost > reflected_cost,
            Step::ContractInside => contracted_cost >= self.vertices[self.vertices.len() - 1].1,
        }
    }

    /// The shrunk vertices (`NelderMead::shrink`), best excluded.
    pub(crate) fn shrunk(&self) -> Vec<Vec<f64>> {
        let x0 = &self.vertices[0].0;
        self.vertices.iter().skip(1).map(|(p, _)| x0.add(&p.sub(x0).mul(&self.sigma))).collect()
    }
}

/// The second point of an iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Step {
    /// The reflected point beat the best: try going further.
    Expand,
    /// Between the second worst and the worst: contract towards the reflected point.
    ContractOutside,
    /// Worse than the worst: contract towards the worst.
    ContractInside,
}

/// Every point one iteration may fly before a shrink.
#[derive(Debug, Clone)]
pub(crate) struct Candidates {
    pub(crate) reflected: Vec<f64>,
    pub(crate) expanded: Vec<f64>,
    pub(crate) outside: Vec<f64>,
    pub(crate) inside: Vec<f64>,
}

impl Candidates {
    pub(crate) fn get(&self, step: Step) -> &Vec<f64> {
        match step {
            Step::Expand => &self.expanded,
            Step::ContractOutside => &self.outside,
            Step::ContractInside => &self.inside,
        }
    }
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;

    use argmin::core::{CostFunction, Error, IterState, Problem, Solver, State};

    use super::*;

    /// Records every point argmin asks for.
    struct Recorder<F: Fn(&[f64]) -> f64> {
        f: F,
        asked: RefCell<Vec<Vec<f64>>>,
    }

    impl<F: Fn(&[f64]) -> f64> CostFunction for Recorder<F> {
        type Param = Vec<f64>;
        type Output = f64;

        fn cost(&self, x: &Vec<f64>) -> Result<f64, Error> {
            self.asked.borrow_mut().push(x.clone());
            Ok((self.f)(x))
        }
    }

    /// Runs argmin's Nelder–Mead and checks, every iteration, that the points it asks for are
    /// bit for bit the ones predicted, in the predicted order. Returns the actions seen.
    fn check_predictions(f: impl Fn(&[f64]) -> f64, start: Vec<Vec<f64>>, iterations: usize) -> Vec<String> {
        let mut problem = Problem::new(Recorder { f, asked: RefCell::default() });
        let mut nm: NelderMead<Vec<f64>, f64> = NelderMead::new(start);
        nm.init(&mut problem, IterState::new()).expect("init");
        let mut actions = Vec::new();
        for _ in 0..iterations {
            let s = Simplex::of(&nm).expect("readable simplex");
            let c = s.candidates();
            let f = &problem.problem.as_ref().expect("problem").f;
            let fr = f(&c.reflected);
            let mut predicted = vec![c.reflected.clone()];
            if let Some(step) = s.second_step(fr) {
                let second = c.get(step).clone();
                let fc = f(&second);
                predicted.push(second);
                if s.shrinks(step, fr, fc) {
                    predicted.extend(s.shrunk());
                }
            }
            problem.problem.as_ref().expect("problem").asked.borrow_mut().clear();
            let (_, kv) = nm.next_iter(&mut problem, IterState::new()).expect("iteration");
            let asked = problem.problem.as_ref().expect("problem").asked.borrow().clone();
            let bits = |v: &[Vec<f64>]| {
                v.iter().map(|x| x.iter().map(|y| y.to_bits()).collect::<Vec<_>>()).collect::<Vec<_>>()
            };
            assert_eq!(bits(&asked), bits(&predicted));
            actions.push(kv.and_then(|kv| kv.get("action").and_then(|a| a.get_string())).unwrap_or_default());
        }
        actions
    }

    #[test]
    fn predicted_points_are_the_ones_argmin_asks_for_in_every_kind_of_step() {
        let rosenbrock = |x: &[f64]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
        let mut actions = check_predictions(rosenbrock, vec![vec![-1.2, 1.0], vec![-1.1, 1.0], vec![-1.2, 1.1]], 150);
        // A staircase with flat steps forces failed contractions, hence shrinks.
        let stairs = |x: &[f64]| x.iter().map(|v| (4.0 * v).floor().abs()).sum::<f64>();
        actions.extend(check_predictions(
            stairs,
            vec![vec![0.9, 0.7, 0.3], vec![1.3, 0.7, 0.3], vec![0.9, 1.1, 0.3], vec![0.9, 0.7, 0.8]],
            60,
        ));
        for kind in ["Reflection", "Expansion", "ContractionInside", "ContractionOutside", "Shrink"] {
            assert!(actions.iter().any(|a| a == kind), "no {kind} among {actions:?}");
        }
    }

    #[test]
    fn spread_is_the_largest_coordinate_distance_from_the_best() {
        let s = Simplex {
            alpha: 1.0,
            gamma: 2.0,
            rho: 0.5,
            sigma: 0.5,
            vertices: vec![(vec![0.0, 0.0], 1.0), (vec![0.1, -0.3], 2.0), (vec![0.2, 0.0], 3.0)],
        };
        assert_eq!(s.spread(), 0.3);
    }
}
