//! Nonlinear least squares for the calibration, through the `levenberg-marquardt` crate
//! (MINPACK's algorithm on nalgebra). Residuals come from a closure; the Jacobian is by
//! central differences with a step per parameter.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};

/// A residual function: parameters in, residuals out (fixed length).
pub type ResidualFn<'a> = dyn Fn(&[f64], &mut Vec<f64>) + 'a;

/// The residual of a point that cannot be projected, px: far beyond any real one.
const BEHIND: f64 = 1e8;

struct Problem<'a> {
    x: DVector<f64>,
    f: &'a ResidualFn<'a>,
    steps: &'a [f64],
    m: usize,
}

impl Problem<'_> {
    fn eval(&self, x: &[f64]) -> Vec<f64> {
        let mut r = Vec::with_capacity(self.m);
        (self.f)(x, &mut r);
        r
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    /// A trial step that sends a point behind its sensor (a NaN residual) would end the
    /// crate's solve at that step; a large finite residual instead makes the step a failed one,
    /// and the trust region shrinks (a wide lens started from a poor closed form does this).
    fn residuals(&self) -> Option<DVector<f64>> {
        let r = self.eval(self.x.as_slice());
        Some(DVector::from_iterator(
            r.len(),
            r.into_iter()
                .map(|v| if v.is_finite() { v } else { BEHIND }),
        ))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let n = self.x.len();
        let mut j = DMatrix::zeros(self.m, n);
        let mut x = self.x.as_slice().to_vec();
        for k in 0..n {
            let h = self.steps[k];
            let x0 = x[k];
            x[k] = x0 + h;
            let rp = self.eval(&x);
            x[k] = x0 - h;
            let rm = self.eval(&x);
            x[k] = x0;
            for i in 0..self.m {
                j[(i, k)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// Result of a solve.
#[derive(Debug, Clone)]
pub struct Solution {
    /// Final parameters.
    pub params: Vec<f64>,
    /// Root-mean-square residual at the solution.
    pub rms: f64,
    /// Residual evaluations used.
    pub evaluations: usize,
    /// Whether the solver reports convergence.
    pub converged: bool,
}

/// Minimises the sum of squared residuals from `x0`; `steps` are the difference steps.
pub fn solve(f: &ResidualFn, x0: &[f64], steps: &[f64]) -> Solution {
    let mut r0 = Vec::new();
    f(x0, &mut r0);
    let problem = Problem {
        x: DVector::from_column_slice(x0),
        f,
        steps,
        m: r0.len(),
    };
    let (p, report) = LevenbergMarquardt::new()
        .with_ftol(1e-14)
        .with_xtol(1e-14)
        .with_gtol(1e-14)
        .with_patience(200)
        .minimize(problem);
    let params = p.x.as_slice().to_vec();
    let r = p.eval(&params);
    let rms = (r.iter().map(|v| v * v).sum::<f64>() / r.len().max(1) as f64).sqrt();
    Solution {
        params,
        rms,
        evaluations: report.number_of_evaluations,
        converged: report.termination.was_successful(),
    }
}
