//! The equality-constrained QP on a fixed active set: one sparse LDL^T solve instead of an
//! interior-point QP.
//!
//! Near a solution an SQP's active set stops changing, and its step is then the solution of
//!
//! ```text
//!   [ H  J_W^T ] [ d ]   [ -g  ]
//!   [ J_W   0  ] [ y ] = [ r_W ]
//! ```
//!
//! with J_W the rows of the equalities and of the inequalities held active (r their residual
//! to the bound) and y their multipliers; the other rows get y = 0. The KKT matrix keeps the
//! pattern of every row (inactive rows carry zeros and a unit diagonal), so its symbolic
//! factorisation (AMD ordering, QDLDL from Clarabel) is done once per horizon length and each
//! solve is a numeric refactorisation, a few percent of one Clarabel solve.
//!
//! The matrix is quasidefinite only with a small static regularisation (H is singular along the
//! positions, active rows may be dependent), so the regularised factors are used as the
//! preconditioner of a few steps of iterative refinement on the exact system. A caller that
//! knows each variable's and row's stage (the SQP planner) has it factored stage by stage
//! instead (`stage_kkt`): exactly, without the regularisation or the refinement, the sparse
//! LDL^T staying the fallback.

use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};

use crate::solver::settings::KktSettings;
use crate::solver::stage_kkt::StageKkt;
use crate::sparse::{Ragged, Triplets};

/// The QP a solve works on: min 1/2 d^T P d + grad^T d subject to the rows A d <= r (the
/// equality rows first, always active); `r[j]` is row j's residual to its bound.
#[derive(Clone, Copy)]
pub(crate) struct QpData<'a> {
    pub p: &'a CscMatrix<f64>,
    pub a: &'a CscMatrix<f64>,
    pub grad: &'a [f64],
    pub r: &'a [f64],
}

/// A reusable solver of the equality-constrained QP for one (P, A) sparsity pattern.
pub(crate) struct EqpSolver {
    nv: usize,
    nr: usize,
    /// The KKT matrix's upper triangle: pattern fixed, values rewritten per solve.
    kkt: CscMatrix<f64>,
    /// K slot of each nonzero of P, of A (its transpose block), and of each row's diagonal.
    slot_p: Vec<u32>,
    slot_a: Vec<u32>,
    slot_row: Vec<u32>,
    /// K slot of each variable's diagonal.
    slot_var: Vec<u32>,
    ldl: QDLDLFactorisation<f64>,
    all_slots: Vec<usize>,
    /// The regularised values handed to the factorisation.
    regularised: Vec<f64>,
    rhs: Vec<f64>,
    /// The multipliers a solve starts from (its solution is the change from them).
    base: Vec<f64>,
    sol: Vec<f64>,
    residual: Vec<f64>,
    /// Linearised slack of each row after the step: r - J d.
    lin_slack: Vec<f64>,
    /// The rows active in the matrix last factored (the others are zero but for their -1).
    factored_active: Vec<bool>,
    /// After the last pass: active rows with a negative multiplier, inactive rows violated.
    pub flagged: (usize, usize),
    /// Of the last solve's active rows, those off their bound (a dependent set).
    active_off: usize,
    /// Passes the last `solve_active_set` took.
    pub passes: usize,
    /// The caller's stop request, polled before each pass (a whole window's pass is ~40 ms).
    pub interrupt: crate::Interrupt,
    /// Log each correction pass to stderr (`ECOTRAJ_SQP_TRACE`).
    trace: bool,
    /// The regularisation, refinement, dependent-row and pivoting settings, and whether
    /// flagged rows move in bulk (see `solve_active_set`).
    settings: KktSettings,
    /// Refinement stops once the residual is this small in the units of the NLP's KKT
    /// measure (`kkt_error`); 0: only at round-off. The SQP asks for a share of its KKT
    /// tolerance (`SqpSettings::linear_solve_accuracy`), whose check on the NLP after every
    /// step is what decides: the first solve of a long horizon is off by ~1e-4 (pivots of
    /// active rows at the regularisation's scale), one refinement step brings that to ~1e-9,
    /// and a second that went on to round-off changed no plan.
    accuracy: f64,
    /// Rows below this are equalities: always active, feasibility only in `kkt_error`.
    eq_rows: usize,
    /// The stage-by-stage factorisation, when the caller gave the stages (see
    /// [`EqpSolver::use_stages`]); the sparse LDL^T is the fallback.
    stages: Option<StageKkt>,
    /// Whether the factors of the last `solve` are the stages'.
    by_stage: bool,
    /// A's entries of each row (indices into its values).
    a_rows: Ragged<usize>,
}

impl EqpSolver {
    /// Builds the pattern from P (upper triangle, every diagonal present) and A, whose first
    /// `eq_rows` rows are equalities (always active).
    /// `settings` are the linear algebra's knobs; `accuracy` where refinement may stop (see
    /// the field).
    pub fn new(
        p: &CscMatrix<f64>,
        a: &CscMatrix<f64>,
        eq_rows: usize,
        settings: KktSettings,
        accuracy: f64,
    ) -> Option<Self> {
        let (nv, nr) = (p.n, a.m);
        let dim = nv + nr;
        let mut t = Triplets::new(dim, dim);
        let mut h_p = Vec::with_capacity(p.nzval.len());
        let mut h_var = vec![None; nv];
        for col in 0..nv {
            for k in p.colptr[col]..p.colptr[col + 1] {
                let row = p.rowval[k];
                h_p.push(t.push(row, col, 0.0));
                if row == col {
                    h_var[col] = h_p.last().copied();
                }
            }
        }
        let mut h_a = vec![0usize; a.nzval.len()];
        for col in 0..a.n {
            for k in a.colptr[col]..a.colptr[col + 1] {
                h_a[k] = t.push(col, nv + a.rowval[k], 0.0);
            }
        }
        let h_row: Vec<usize> = (0..nr).map(|r| t.push(nv + r, nv + r, 0.0)).collect();
        let h_var: Vec<usize> = h_var.into_iter().collect::<Option<Vec<_>>>()?;
        let (mut kkt, slot) = t.to_csc();
        let slot_p: Vec<u32> = h_p.iter().map(|&h| slot[h] as u32).collect();
        let slot_a: Vec<u32> = h_a.iter().map(|&h| slot[h] as u32).collect();
        let slot_row: Vec<u32> = h_row.iter().map(|&h| slot[h] as u32).collect();
        let slot_var: Vec<u32> = h_var.iter().map(|&h| slot[h] as u32).collect();
        // A well-posed placeholder for the symbolic factorisation.
        for &s in &slot_var {
            kkt.nzval[s as usize] = 1.0;
        }
        for &s in &slot_row {
            kkt.nzval[s as usize] = -1.0;
        }
        let mut a_rows = vec![Vec::new(); nr];
        for (j, &r) in a.rowval.iter().enumerate() {
            a_rows[r].push(j);
        }
        let signs: Vec<i8> = (0..dim).map(|k| if k < nv { 1 } else { -1 }).collect();
        let ldl_settings = QDLDLSettingsBuilder::default().Dsigns(signs).build().ok()?;
        let ldl = QDLDLFactorisation::new(&kkt, Some(ldl_settings)).ok()?;
        let nnz = kkt.nzval.len();
        Some(EqpSolver {
            nv,
            nr,
            kkt,
            slot_p,
            slot_a,
            slot_row,
            slot_var,
            ldl,
            all_slots: (0..nnz).collect(),
            regularised: vec![0.0; nnz],
            rhs: vec![0.0; dim],
            base: vec![0.0; nr],
            sol: vec![0.0; dim],
            residual: vec![0.0; dim],
            lin_slack: vec![0.0; nr],
            factored_active: vec![false; nr],
            flagged: (0, 0),
            active_off: 0,
            passes: 0,
            interrupt: crate::Interrupt::never(),
            trace: crate::solver::trace_from_env(),
            settings,
            accuracy,
            eq_rows,
            stages: None,
            by_stage: false,
            a_rows: Ragged::from(a_rows),
        })
    }

    /// The correction's fixed pass budget (`KktSettings::active_set_passes`).
    pub fn active_set_passes(&self) -> usize {
        self.settings.active_set_passes
    }

    /// Whether an active row with this linearised slack is off its bound (a dependent set).
    fn off_bound(&self, lin_slack: f64) -> bool {
        lin_slack.abs() > self.settings.dependent_row_tolerance
    }

    /// Factors stage by stage from now on (`stage_kkt`), given each variable's and each
    /// row's stage: exact, where the sparse LDL^T needs a regularisation and refinement (it
    /// stays the fallback). False (and nothing changes) if the pattern couples stages that
    /// are not neighbours.
    pub fn use_stages(&mut self, var_stage: &[usize], row_stage: &[usize]) -> bool {
        if var_stage.len() != self.nv || row_stage.len() != self.nr {
            return false;
        }
        self.stages = StageKkt::new(&self.kkt, var_stage, row_stage, &self.settings);
        self.stages.is_some()
    }

    /// Solves the QP on the rows marked `active` (equalities included): the step `d` and the
    /// multipliers `y` (zero on the other rows). `r[j]` is row j's residual to its bound.
    /// The multipliers are solved for as a change from those `y` holds on entry (on the
    /// active rows; zeros are the plain solve): the regularisation perturbs a solve by its
    /// size times the solution's, and from a warm start the change is far smaller than the
    /// multipliers (a softened tail's kinematic rows carry the accumulated penalties, 5e5 at
    /// N = 1000, and solved for whole they left the first solve 0.19 off).
    /// With `same_values`, P and A are those of the last call (a correction pass of
    /// `solve_active_set`): only the rows that moved are rewritten into K, and only the
    /// stages they reach are refactored.
    /// Returns the largest residual of the exact system (0, not computed, when the factors are
    /// exact: by stage and unregularised), or None if the factorisation failed.
    pub fn solve(
        &mut self,
        qp: QpData<'_>,
        active: &[bool],
        d: &mut [f64],
        y: &mut [f64],
        same_values: bool,
    ) -> Option<f64> {
        let QpData { p, a, grad, r } = qp;
        let nr = self.nr;
        let k = &mut self.kkt.nzval;
        if same_values {
            // A correction pass: K differs from the last one only in the rows that moved.
            for row in (0..nr).filter(|&r| active[r] != self.factored_active[r]) {
                for &j in &self.a_rows[row] {
                    k[self.slot_a[j] as usize] = if active[row] { a.nzval[j] } else { 0.0 };
                }
                k[self.slot_row[row] as usize] = if active[row] { 0.0 } else { -1.0 };
            }
        } else {
            for (i, &s) in self.slot_p.iter().enumerate() {
                k[s as usize] = p.nzval[i];
            }
            for col in 0..a.n {
                for j in a.colptr[col]..a.colptr[col + 1] {
                    k[self.slot_a[j] as usize] = if active[a.rowval[j]] { a.nzval[j] } else { 0.0 };
                }
            }
            for row in 0..nr {
                k[self.slot_row[row] as usize] = if active[row] { 0.0 } else { -1.0 };
            }
        }
        // A correction pass keeps K's values: only the fronts its moved rows reach are redone.
        let from = match self.stages.as_ref() {
            Some(st) if same_values && self.by_stage => Some(st.first_front_changed(&self.factored_active, active)),
            _ => None,
        };
        self.factored_active.copy_from_slice(active);
        self.by_stage = match self.stages.as_mut() {
            Some(st) => st.factor(&self.kkt, active, self.settings.regularisation, from),
            None => false,
        };
        if !self.by_stage {
            self.regularised.copy_from_slice(&self.kkt.nzval);
            for &s in &self.slot_var {
                self.regularised[s as usize] += self.settings.regularisation;
            }
            for row in 0..nr {
                if active[row] {
                    self.regularised[self.slot_row[row] as usize] -= self.settings.regularisation;
                }
            }
            self.ldl.update_values(&self.all_slots, &self.regularised);
            self.ldl.refactor().ok()?;
        }

        // rhs = (-(g + J_W^T y0), r_W, 0): the system for (d, y - y0).
        for row in 0..nr {
            self.base[row] = if active[row] { y[row] } else { 0.0 };
        }
        let g = grad.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for col in 0..a.n {
            let mut s = grad[col];
            for j in a.colptr[col]..a.colptr[col + 1] {
                s += a.nzval[j] * self.base[a.rowval[j]];
            }
            self.rhs[col] = -s;
        }
        self.set_row_rhs(r);
        let worst = self.solve_factored(g, 0.0, d, y)?;
        for (y, b) in y.iter_mut().zip(&self.base) {
            *y += b;
        }
        Some(worst)
    }

    /// Solves again with the factors of the last [`EqpSolver::solve`] (its matrix, its active
    /// set) for a new right-hand side: `-stat` on the variables and `r` on the active rows.
    /// In delta form, (d, dy) is a simplified-Newton step of the KKT conditions: the
    /// stationarity residual `stat` and the active rows' residuals `r` at a new point, the
    /// Hessian and Jacobian of the old one; `z_scale` is the largest multiplier the step
    /// starts from (for the accuracy). Returns the largest residual of the exact system (0
    /// for exact factors, as [`EqpSolver::solve`]).
    pub fn resolve(&mut self, stat: &[f64], r: &[f64], z_scale: f64, d: &mut [f64], dy: &mut [f64]) -> Option<f64> {
        for (x, s) in self.rhs.iter_mut().zip(stat) {
            *x = -s;
        }
        self.base.iter_mut().for_each(|b| *b = 0.0);
        self.set_row_rhs(r);
        let g = stat.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        self.solve_factored(g, z_scale, d, dy)
    }

    /// The rows' part of the right-hand side: r on the factored active rows, 0 on the others.
    #[inline]
    fn set_row_rhs(&mut self, r: &[f64]) {
        let nv = self.nv;
        for row in 0..self.nr {
            self.rhs[nv + row] = if self.factored_active[row] { r[row] } else { 0.0 };
        }
    }

    /// sol = K^-1 rhs with the current factors. Exact factors (by stage, unregularised) need
    /// nothing more; the regularised ones get iterative refinement on the exact K, until
    /// round-off, until the residual is within `accuracy` in the KKT measure's units, or
    /// until a step no longer halves it.
    /// `g` is the largest entry of the gradient the system is for (the scale of stationarity).
    fn solve_factored(&mut self, g: f64, z_scale: f64, d: &mut [f64], y: &mut [f64]) -> Option<f64> {
        let nv = self.nv;
        self.sol.copy_from_slice(&self.rhs);
        apply_inverse(&mut self.stages, &mut self.ldl, self.by_stage, &mut self.sol);
        if self.by_stage && self.stages.as_ref().is_some_and(|st| st.regularised == 0) {
            // Exact factors (pivoted LU, no regularisation): nothing to refine.
            if !self.sol.iter().all(|x| x.is_finite()) {
                return None;
            }
            d.copy_from_slice(&self.sol[..nv]);
            y.copy_from_slice(&self.sol[nv..]);
            return Some(0.0);
        }
        let mut worst = self.refine_residual();
        // An absolute 1e-13 was out of reach (the round-off floor of a right-hand side of
        // ~1e3 is ~2e-13), so every solve took all its steps, the last ones changing nothing.
        let floor = self.settings.refinement_tolerance * (1.0 + self.rhs[nv..].iter().fold(g, |m, x| m.max(x.abs())));
        for _ in 0..self.settings.refinement_steps {
            if worst <= floor || worst.is_nan() || self.kkt_error(g, z_scale) <= self.accuracy {
                break;
            }
            apply_inverse(&mut self.stages, &mut self.ldl, self.by_stage, &mut self.residual);
            for (x, c) in self.sol.iter_mut().zip(&self.residual) {
                *x += c;
            }
            let before = worst;
            worst = self.refine_residual();
            if worst > 0.5 * before {
                break;
            }
        }
        if !worst.is_finite() {
            return None;
        }
        d.copy_from_slice(&self.sol[..nv]);
        y.copy_from_slice(&self.sol[nv..]);
        Some(worst)
    }

    /// Solves the QP on a guessed active set and corrects the guess as a primal-dual
    /// active-set method would, one row each way per pass (the most negative multiplier
    /// leaves, the most violated inactive row joins), for up to `passes` passes, each one
    /// numeric refactorisation. With `bulk_moves`, when more rows are flagged than single
    /// moves could correct in all the passes, every flagged row moves at once, for as long as
    /// that reduces their number (changing every flagged row each pass oscillates). From pass
    /// `give_up_after` on, it stops as soon as too many rows are flagged to finish. The equalities are
    /// always active. `y` holds on entry the multipliers to start from (see
    /// [`EqpSolver::solve`]). Returns whether the final set is consistent (multipliers at
    /// least zero, every other row satisfied to 1e-9): then (d, y) is a KKT point of the QP,
    /// with the multipliers clamped at zero. A consistent set that is linearly dependent
    /// first loses a row if it can (`drop_a_dependent_row`).
    pub fn solve_active_set(
        &mut self,
        qp: QpData<'_>,
        active: &mut [bool],
        d: &mut [f64],
        y: &mut [f64],
        passes: usize,
        give_up: Option<usize>,
    ) -> Option<bool> {
        let eq_rows = self.eq_rows;
        self.passes = 0;
        let mut last_bulk = usize::MAX;
        for pass in 0..passes {
            if self.interrupt.requested() {
                return Some(false);
            }
            self.passes += 1;
            self.solve(qp, active, d, y, pass > 0)?;
            if !d.iter().all(|x| x.is_finite()) {
                return Some(false);
            }
            let (leave, join, y_tol) = self.flag_rows(qp, active, d, y);
            if self.flagged == (0, 0) {
                self.drop_a_dependent_row(qp, active, d, y);
                for z in &mut y[eq_rows..] {
                    *z = z.max(0.0);
                }
                return Some(true);
            }
            // Each pass moves one row each way (a joining row may fix a neighbour too): with
            // more than twice the passes left flagged, the set cannot be corrected in time.
            let left = passes - pass - 1;
            let total = self.flagged.0 + self.flagged.1;
            if self.settings.bulk_moves && total > 2 * passes && total < last_bulk {
                // Too many rows off to move one a pass (after a jump in the leader's
                // acceleration the far end of a long horizon changes in hundreds of rows):
                // move every flagged row at once, the primal-dual active-set step, as long
                // as that leaves fewer flagged than the last such step (alone, it can cycle).
                // At N = 1000 it halves the QP planner's fallbacks to Clarabel on the sedan;
                // in the SQP it cost QPs at N = 50 (a join there often fixes many rows).
                last_bulk = total;
                if self.trace {
                    eprintln!("    pass {pass}: bulk change of {total} rows");
                }
                for k in eq_rows..y.len() {
                    if active[k] && y[k] < y_tol {
                        active[k] = false;
                    } else if !active[k] && self.lin_slack[k] < -1e-9 {
                        active[k] = true;
                    }
                }
                continue;
            }
            if give_up.is_some_and(|from| pass >= from) && self.flagged.0.max(self.flagged.1) > 2 * left {
                return Some(false);
            }
            if self.trace {
                eprintln!("    pass {pass}: leave {leave:?} join {join:?} flagged {:?}", self.flagged);
            }
            if let Some(k) = leave {
                active[k] = false;
            }
            if let Some(k) = join {
                active[k] = true;
            }
        }
        Some(false)
    }

    /// The linearised slack of every row at d (`lin_slack`), the rows off (`flagged`: active
    /// with a negative multiplier, inactive and violated; `active_off`: active and off their
    /// bound) and of the flagged the worst each way (leaving, joining); returns them with the
    /// multipliers' tolerance.
    fn flag_rows(
        &mut self,
        qp: QpData<'_>,
        active: &[bool],
        d: &[f64],
        y: &[f64],
    ) -> (Option<usize>, Option<usize>, f64) {
        let (a, eq_rows) = (qp.a, self.eq_rows);
        let y_max = y[eq_rows..].iter().fold(0.0f64, |m, z| m.max(z.abs()));
        self.lin_slack.copy_from_slice(qp.r);
        for col in 0..a.n {
            for k in a.colptr[col]..a.colptr[col + 1] {
                self.lin_slack[a.rowval[k]] -= a.nzval[k] * d[col];
            }
        }
        let y_tol = -1e-9 * (1.0 + y_max);
        let (mut leave, mut y_min) = (None, y_tol);
        let (mut join, mut s_min) = (None, -1e-9);
        self.flagged = (0, 0);
        self.active_off = 0;
        for k in eq_rows..y.len() {
            if active[k] && y[k] < y_tol {
                self.flagged.0 += 1;
                if y[k] < y_min {
                    (leave, y_min) = (Some(k), y[k]);
                }
            }
            if active[k] && self.off_bound(self.lin_slack[k]) {
                self.active_off += 1;
            }
            if !active[k] && self.lin_slack[k] < -1e-9 {
                self.flagged.1 += 1;
                if self.lin_slack[k] < s_min {
                    (join, s_min) = (Some(k), self.lin_slack[k]);
                }
            }
        }
        (leave, join, y_tol)
    }

    /// A consistent set whose active rows the solve left off their bounds is linearly
    /// dependent, and its rows disagree: at a stage where the traction limit u_max - R(V, S)
    /// meets a_max, both rows and B >= 0 fix the same acceleration, 1e-6 apart. The
    /// regularised factors then give a least-squares compromise, each of those rows 1e-6 off,
    /// which is no KKT point (with multipliers of 1e4-1e5 a softened plan's complementarity
    /// stays at 1e-2-1e-1). A working set must be independent: drop one of those rows at a
    /// time and keep the first drop that leaves a consistent set with every active row met.
    /// If none does, the set and its factors are left as they were.
    fn drop_a_dependent_row(&mut self, qp: QpData<'_>, active: &mut [bool], d: &mut [f64], y: &mut [f64]) {
        if self.active_off == 0 || self.active_off > self.settings.max_dependent_rows {
            return;
        }
        let eq_rows = self.eq_rows;
        let rows: Vec<usize> =
            (eq_rows..active.len()).filter(|&k| active[k] && self.off_bound(self.lin_slack[k])).collect();
        for &k in &rows {
            active[k] = false;
            self.passes += 1;
            if self.solve(qp, active, d, y, true).is_some() && d.iter().all(|x| x.is_finite()) {
                self.flag_rows(qp, active, d, y);
                if self.flagged == (0, 0) && self.active_off == 0 {
                    if self.trace {
                        eprintln!("    dependent rows {rows:?}: dropped {k}");
                    }
                    return;
                }
            }
            active[k] = true;
        }
        // No single drop: back to the compromise (its factors too, for a chord step).
        self.passes += 1;
        if self.solve(qp, active, d, y, true).is_some() {
            self.flag_rows(qp, active, d, y);
        }
    }

    /// The residual in the units of the NLP's KKT measure: on the variables relative to the
    /// gradient (`g`, its largest entry), on a row times its multiplier (complementarity:
    /// the solution's change plus the base it starts from), `z_scale` the multipliers a
    /// delta-form step's caller starts from.
    fn kkt_error(&self, g: f64, z_scale: f64) -> f64 {
        let nv = self.nv;
        let var = self.residual[..nv].iter().fold(0.0f64, |m, x| m.max(x.abs())) / (1.0 + g);
        let (eq, ineq) = self.residual[nv..].split_at(self.eq_rows);
        let eq = eq.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        let rows = ineq
            .iter()
            .zip(&self.sol[nv + self.eq_rows..])
            .zip(&self.base[self.eq_rows..])
            .fold(eq, |m, ((r, y), b)| m.max(r.abs() * (1.0 + z_scale + (y + b).abs())));
        var.max(rows)
    }

    /// residual = rhs - K sol with the exact (unregularised) K; returns its largest entry.
    fn refine_residual(&mut self) -> f64 {
        self.residual.copy_from_slice(&self.rhs);
        let k = &self.kkt;
        for col in 0..k.n {
            if col >= self.nv && !self.factored_active[col - self.nv] {
                // An inactive row's column: zeros, and -1 on the diagonal. Most rows are
                // inactive, so skipping their zeros halves the product.
                self.residual[col] += self.sol[col];
                continue;
            }
            for j in k.colptr[col]..k.colptr[col + 1] {
                let (row, v) = (k.rowval[j], k.nzval[j]);
                self.residual[row] -= v * self.sol[col];
                if row != col {
                    self.residual[col] -= v * self.sol[row];
                }
            }
        }
        self.residual.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }
}

/// x = K^-1 x with the last factors: the stages' when they were used, else the sparse LDL^T.
fn apply_inverse(stages: &mut Option<StageKkt>, ldl: &mut QDLDLFactorisation<f64>, by_stage: bool, x: &mut [f64]) {
    match stages.as_mut().filter(|_| by_stage) {
        Some(st) => st.solve(x),
        None => ldl.solve(x),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CSC matrix of `m` rows and `n` columns from (row, column, value) entries.
    fn csc(m: usize, n: usize, entries: &[(usize, usize, f64)]) -> CscMatrix<f64> {
        let mut t = Triplets::new(m, n);
        for &(r, c, v) in entries {
            t.push(r, c, v);
        }
        t.to_csc().0
    }

    /// min 1/2 (x0^2 + x1^2) - x0 - x1  s.t. x0 + x1 = 1 (active), x0 <= 5 (inactive):
    /// x = (0.5, 0.5), y = 0.5 on the active row.
    #[test]
    fn solves_a_small_equality_qp() {
        let p = csc(2, 2, &[(0, 0, 1.0), (1, 1, 1.0)]);
        let a = csc(2, 2, &[(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0)]);
        let mut eqp = EqpSolver::new(&p, &a, 0, KktSettings::default(), 0.0).unwrap();
        let qp = QpData { p: &p, a: &a, grad: &[-1.0, -1.0], r: &[1.0, 5.0] };
        let (mut d, mut y) = (vec![0.0; 2], vec![0.0; 2]);
        let res = eqp.solve(qp, &[true, false], &mut d, &mut y, false).unwrap();
        assert!(res < 1e-12);
        assert!((d[0] - 0.5).abs() < 1e-9 && (d[1] - 0.5).abs() < 1e-9, "{d:?}");
        assert!((y[0] - 0.5).abs() < 1e-9 && y[1] == 0.0, "{y:?}");
        // From other multipliers (a warm start's): the same solution; an inactive row's
        // start is dropped.
        let mut y = vec![123.0, 7.0];
        let res = eqp.solve(qp, &[true, false], &mut d, &mut y, false).unwrap();
        assert!(res < 1e-12);
        assert!((d[0] - 0.5).abs() < 1e-9 && (d[1] - 0.5).abs() < 1e-9, "{d:?}");
        assert!((y[0] - 0.5).abs() < 1e-9 && y[1] == 0.0, "{y:?}");
        // Factored by stage (one stage here): the same solution, exactly.
        assert!(eqp.use_stages(&[0, 0], &[0, 0]));
        let mut y = vec![123.0, 7.0];
        eqp.solve(qp, &[true, false], &mut d, &mut y, false).unwrap();
        assert!(eqp.by_stage);
        assert!((d[0] - 0.5).abs() < 1e-12 && (d[1] - 0.5).abs() < 1e-12, "{d:?}");
        assert!((y[0] - 0.5).abs() < 1e-12 && y[1] == 0.0, "{y:?}");
    }

    /// A dependent working set whose rows disagree by 1e-6, as where the traction limit meets
    /// a_max: max 1e5 a - a^2 / 2 - b^2 s.t. a <= 2, a + b <= 2 + 1e-6, -b <= 0, all three
    /// guessed active. Three rows on two unknowns have no exact solution: the regularised
    /// solve leaves them off their bounds, with multipliers all positive. The working set
    /// must lose a row that the others keep satisfied: a + b <= 2 + 1e-6 (a <= 2 would leave
    /// a = 2 + 1e-6), giving a = 2, b = 0 exactly.
    #[test]
    fn a_dependent_working_set_loses_a_row() {
        let p = csc(2, 2, &[(0, 0, 1.0), (1, 1, 2.0)]);
        let a = csc(3, 2, &[(0, 0, 1.0), (1, 0, 1.0), (1, 1, 1.0), (2, 1, -1.0)]);
        let (grad, r) = ([-1e5, 0.0], [2.0, 2.0 + 1e-6, 0.0]);
        let mut eqp = EqpSolver::new(&p, &a, 0, KktSettings::default(), 0.0).unwrap();
        let mut active = vec![true; 3];
        let (mut d, mut y) = (vec![0.0; 2], vec![0.0; 3]);
        assert_eq!(
            eqp.solve_active_set(QpData { p: &p, a: &a, grad: &grad, r: &r }, &mut active, &mut d, &mut y, 8, Some(8)),
            Some(true)
        );
        assert_eq!(active, [true, false, true]);
        assert!((d[0] - 2.0).abs() < 1e-12 && d[1].abs() < 1e-12, "{d:?}");
        assert!((y[0] - (1e5 - 2.0)).abs() < 1e-6 && y[1] == 0.0 && y[2].abs() < 1e-6, "{y:?}");
    }
}
