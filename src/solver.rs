//! Sparse direct solvers with the symbolic factorisation (fill-reducing ordering, elimination
//! structure) computed once per sparsity pattern; each Newton iteration redoes only the numeric
//! factorisation, in preallocated storage.
//!
//! Two kinds: Cholesky (LLᵀ) for the symmetric Jacobian of conduction, capacity and boundary
//! terms, and supernodal LU for the exact, nonsymmetric Jacobian. Cholesky is the default: it
//! makes whole runs 2–4× faster at equal results (docs/performance.md).

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltError;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuRef, LuSymbolicParams, NumericLu, SymbolicLu};
use faer::sparse::linalg::{LuError, SupernodalThreshold};
use faer::sparse::SparseColMatRef;
use faer::{Conj, MatMut, Par, Side};
use serde::{Deserialize, Serialize};

use crate::assembly::SparsityPattern;

/// Which factorisation solves the Newton systems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum LinearSolverKind {
    /// LLᵀ of the symmetric part of the Jacobian (quasi-Newton; rank-one terms handled exactly
    /// by the caller).
    #[default]
    Cholesky,
    /// LU of the exact Jacobian (full Newton).
    Lu,
}

/// Why a linear solve failed.
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    #[error("symbolic factorisation failed: {0:?}")]
    Symbolic(faer::sparse::FaerError),
    #[error("LU factorisation failed (singular matrix): {0:?}")]
    Lu(LuError),
    #[error("Cholesky factorisation failed (matrix not positive definite): {0:?}")]
    Cholesky(LltError),
}

/// The symbolic factorisation of a pattern, shared by every twin forked from one model.
#[derive(Debug, Clone)]
pub enum SymbolicFactorization {
    Cholesky(Arc<SymbolicCholesky<usize>>),
    Lu(Arc<SymbolicLu<usize>>),
}

impl SymbolicFactorization {
    pub fn new(pattern: &SparsityPattern, kind: LinearSolverKind) -> Result<Self, SolverError> {
        let a = pattern.symbolic().as_ref();
        match kind {
            LinearSolverKind::Cholesky => {
                factorize_symbolic_cholesky(a, Side::Lower, Default::default(), Default::default())
                    .map(|s| SymbolicFactorization::Cholesky(Arc::new(s)))
                    .map_err(SolverError::Symbolic)
            }
            LinearSolverKind::Lu => factorize_symbolic_lu(
                a,
                LuSymbolicParams {
                    supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                    ..Default::default()
                },
            )
            .map(|s| SymbolicFactorization::Lu(Arc::new(s)))
            .map_err(SolverError::Symbolic),
        }
    }

    pub fn kind(&self) -> LinearSolverKind {
        match self {
            SymbolicFactorization::Cholesky(_) => LinearSolverKind::Cholesky,
            SymbolicFactorization::Lu(_) => LinearSolverKind::Lu,
        }
    }
}

#[derive(Clone)]
enum Numeric {
    Cholesky(Vec<f64>),
    Lu(Box<NumericLu<usize, f64>>),
}

/// Numeric factors and scratch space, reused across iterations.
pub struct SparseSolver {
    symbolic: SymbolicFactorization,
    numeric: Numeric,
    scratch: MemBuffer,
}

impl SparseSolver {
    pub fn new(symbolic: SymbolicFactorization) -> Self {
        let (numeric, req) = match &symbolic {
            SymbolicFactorization::Cholesky(s) => (
                Numeric::Cholesky(vec![0.0; s.len_val()]),
                StackReq::any_of(&[
                    s.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
                    s.solve_in_place_scratch::<f64>(1, Par::Seq),
                ]),
            ),
            SymbolicFactorization::Lu(s) => (
                Numeric::Lu(Box::new(NumericLu::new())),
                StackReq::any_of(&[
                    s.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()),
                    s.solve_in_place_scratch::<f64>(1, Par::Seq),
                ]),
            ),
        };
        SparseSolver {
            symbolic,
            numeric,
            scratch: MemBuffer::new(req),
        }
    }

    pub fn kind(&self) -> LinearSolverKind {
        self.symbolic.kind()
    }

    /// A solver holding the same factorisation (with its own scratch space): a forked twin goes on
    /// exactly as the original.
    pub fn fork(&self) -> SparseSolver {
        let mut solver = SparseSolver::new(self.symbolic.clone());
        solver.numeric = self.numeric.clone();
        solver
    }

    /// Factorises `matrix`, whose pattern must be the one the symbolic factorisation came from
    /// (Cholesky reads its lower triangle).
    pub fn factorize(&mut self, matrix: SparseColMatRef<'_, usize, f64>) -> Result<(), SolverError> {
        let stack = MemStack::new(&mut self.scratch);
        match (&self.symbolic, &mut self.numeric) {
            (SymbolicFactorization::Cholesky(s), Numeric::Cholesky(l)) => s
                .factorize_numeric_llt(
                    l,
                    matrix,
                    Side::Lower,
                    Default::default(),
                    Par::Seq,
                    stack,
                    Default::default(),
                )
                .map(|_| ())
                .map_err(SolverError::Cholesky),
            (SymbolicFactorization::Lu(s), Numeric::Lu(numeric)) => s
                .factorize_numeric_lu(numeric, matrix, Par::Seq, stack, Default::default())
                .map(|_| ())
                .map_err(SolverError::Lu),
            _ => unreachable!("numeric storage is created from the symbolic kind"),
        }
    }

    /// Solves A x = b in place for the last factorised A.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        let n = rhs.len();
        let rhs = MatMut::from_column_major_slice_mut(rhs, n, 1);
        let stack = MemStack::new(&mut self.scratch);
        match (&self.symbolic, &self.numeric) {
            (SymbolicFactorization::Cholesky(s), Numeric::Cholesky(l)) => {
                LltRef::new(s, l).solve_in_place_with_conj(Conj::No, rhs, Par::Seq, stack)
            }
            (SymbolicFactorization::Lu(s), Numeric::Lu(numeric)) => {
                LuRef::new_unchecked(s, numeric).solve_in_place_with_conj(Conj::No, rhs, Par::Seq, stack)
            }
            _ => unreachable!("numeric storage is created from the symbolic kind"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solve(kind: LinearSolverKind, entries: &[((usize, usize), f64)], b: &[f64]) -> Vec<f64> {
        let pattern = SparsityPattern::from_pairs(3, entries.iter().map(|e| e.0));
        let mut values = vec![0.0; pattern.nonzeros()];
        for ((r, c), v) in entries {
            values[pattern.position(*r, *c).unwrap()] = *v;
        }
        let mut solver = SparseSolver::new(SymbolicFactorization::new(&pattern, kind).unwrap());
        solver.factorize(pattern.matrix(&values)).unwrap();
        let mut x = b.to_vec();
        solver.solve_in_place(&mut x);
        x
    }

    #[test]
    fn lu_solves_a_small_nonsymmetric_system() {
        let e = [
            ((0, 0), 4.0),
            ((1, 0), 2.0),
            ((0, 1), 1.0),
            ((1, 1), 5.0),
            ((2, 1), 3.0),
            ((1, 2), 1.0),
            ((2, 2), 6.0),
        ];
        let x = [1.0, -2.0, 0.5];
        let b = [
            4.0 * x[0] + x[1],
            2.0 * x[0] + 5.0 * x[1] + x[2],
            3.0 * x[1] + 6.0 * x[2],
        ];
        let got = solve(LinearSolverKind::Lu, &e, &b);
        for k in 0..3 {
            assert!((got[k] - x[k]).abs() < 1e-14);
        }
    }

    #[test]
    fn cholesky_solves_a_small_spd_system() {
        let e = [
            ((0, 0), 4.0),
            ((1, 0), 1.0),
            ((0, 1), 1.0),
            ((1, 1), 5.0),
            ((2, 1), 2.0),
            ((1, 2), 2.0),
            ((2, 2), 6.0),
        ];
        let x = [1.0, -2.0, 0.5];
        let b = [
            4.0 * x[0] + x[1],
            x[0] + 5.0 * x[1] + 2.0 * x[2],
            2.0 * x[1] + 6.0 * x[2],
        ];
        let got = solve(LinearSolverKind::Cholesky, &e, &b);
        for k in 0..3 {
            assert!((got[k] - x[k]).abs() < 1e-14);
        }
    }
}
