//! The SQP loop shared by the receding-horizon planner (`planner/sqp.rs`) and the
//! whole-window optimum (`optimum.rs`): one Clarabel solver on a fixed sparsity pattern with
//! in-place updates, the L1 merit line search, the KKT residual and the active-set Newton
//! steps (`eqp`). The algorithm, step by step, is in the module above (`solver`).
//!
//! What differs between the two problems (the variables and rows, the stage evaluation, the
//! objective, gradient, Hessian and constraints) sits behind [`SqpModel`]; the loop is
//! generic over it, so each problem gets its own monomorphised copy and the planner's hot
//! path is what it was before the split.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT, ZeroConeT};

use crate::error::{EcoError, Result};
use crate::problem::{EnergyEval, VehicleModel};
use crate::solver::eqp::{EqpSolver, QpData};
use crate::solver::settings::SqpSettings;
use crate::solver::status::PlanStatus;

/// A nonlinear program as the SQP loop sees it. Rows read value(x) <= ub; the first
/// `eq_rows()` are equalities. The model keeps its stage evaluations twice (current iterate
/// and trial point) and swaps them on acceptance.
pub(crate) trait SqpModel {
    type Problem: ?Sized;
    fn bounds(&self, p: &Self::Problem, ub: &mut [f64]);
    /// Stage quantities at `x` into the current (`trial == false`) or the trial evaluation.
    fn evaluate(&mut self, p: &Self::Problem, x: &[f64], trial: bool);
    fn objective(&self, p: &Self::Problem, x: &[f64], trial: bool) -> f64;
    fn constraints(&self, p: &Self::Problem, x: &[f64], trial: bool, val: &mut [f64]);
    /// Gradient of the objective at the current evaluation.
    fn gradient(&self, p: &Self::Problem, x: &[f64], g: &mut [f64]);
    /// The nonlinear rows' Jacobian entries at the current evaluation, written into `a`.
    fn jacobian(&self, p: &Self::Problem, a: &mut CscMatrix<f64>);
    /// The Hessian of the Lagrangian with multipliers `z`, written into `pm`: convexified for
    /// a QP; for a Newton step on an active set (`newton`) a model may give the exact one.
    fn hessian(&mut self, p: &Self::Problem, z: &[f64], pm: &mut CscMatrix<f64>, newton: bool);
    /// The trial evaluation becomes the current one (and the current one the trial).
    fn accept_trial(&mut self);
    /// Variables implied by others (e.g. slacks) set to their exact values.
    fn clean_point(&self, _p: &Self::Problem, _x: &mut [f64]) {}
    /// Multipliers implied by others set consistently.
    fn clean_multipliers(&self, _p: &Self::Problem, _z: &mut [f64]) {}
    /// Whether column `col`'s gradient counts in the stationarity scale (slacks do not).
    fn scales_stationarity(&self, _col: usize) -> bool {
        true
    }
}

/// How a run of the SQP loop ended.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunOutcome {
    pub status: PlanStatus,
    pub iterations: u32,
    pub qp_iterations: u32,
    pub qp_solves: u32,
    pub kkt: f64,
    /// The QP was primal infeasible (only reported when the caller asked to stop on it).
    pub infeasible: bool,
    /// The caller's stop request ended the run; the iterate is the last accepted one.
    pub interrupted: bool,
    /// Interior-point iterations of the run's last QP (None if it solved none): a
    /// receding-horizon planner's next Newton-first correction budget (`warm_start`).
    pub last_qp_iterations: Option<usize>,
}

/// What a run has done so far (its counters, the objective and merit at the iterate).
struct Progress {
    f: f64,
    /// The merit's penalty weight (only raised).
    nu: f64,
    iterations: u32,
    qp_iterations: u32,
    qp_solves: u32,
    kkt: f64,
    solved_once: bool,
    last_qp_iterations: Option<usize>,
    /// The last line search's merit at the iterate and its slope along the step (the trace,
    /// and the stall test).
    merit0: f64,
    slope: f64,
}

/// How a QP step ended.
enum QpStep {
    Solved {
        changed: usize,
    },
    /// Primal infeasible, and the caller asked to stop on it.
    Infeasible,
    /// Not solved: the run ends with this status.
    Unusable(PlanStatus),
}

/// A primal-dual point of the SQP: the variables x and the rows' multipliers z.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PrimalDual {
    /// The variables (or their step).
    pub x: Vec<f64>,
    /// One multiplier a row (or their step).
    pub z: Vec<f64>,
}

impl PrimalDual {
    fn zeros(variables: usize, rows: usize) -> Self {
        PrimalDual { x: vec![0.0; variables], z: vec![0.0; rows] }
    }

    fn copy_from(&mut self, other: &PrimalDual) {
        self.x.copy_from_slice(&other.x);
        self.z.copy_from_slice(&other.z);
    }
}

/// The numeric state of an SQP: Clarabel, the matrices, iterate, multipliers and work.
pub(crate) struct SqpCore {
    eq_rows: usize,
    solver: DefaultSolver<f64>,
    pub p: CscMatrix<f64>,
    /// The constraints' Jacobian at the iterate: written by `start` and by every move of
    /// the iterate (`accept_step`, `evaluate_at_x`), so the QP and the Newton steps read it
    /// as it is.
    pub a: CscMatrix<f64>,
    q: Vec<f64>,
    rhs: Vec<f64>,
    /// The iterate and its multipliers (the caller initialises and reads them).
    pub iterate: PrimalDual,
    trial: Vec<f64>,
    grad: Vec<f64>,
    value: Vec<f64>,
    ub: Vec<f64>,
    /// The active-set Newton step (None if its factorisation could not be set up).
    eqp: Option<EqpSolver>,
    /// Rows the last QP held active (equalities always); the caller may seed it.
    pub active: Vec<bool>,
    /// The Newton step (x; its multipliers go to the iterate) or chord step (x and z).
    step: PrimalDual,
    z_saved: Vec<f64>,
    /// A refused step's multipliers, and the iterate before it (`second_order_correction`).
    z_newton: Vec<f64>,
    start: PrimalDual,
    /// Work of the simplified-Newton step: the Lagrangian's gradient.
    stationarity: Vec<f64>,
    /// Log every iteration to stderr (step length, KKT parts, active-set changes, merit);
    /// set from `ECOTRAJ_SQP_TRACE` at set-up.
    pub trace: bool,
    /// The caller's stop request, polled every iteration and inside Clarabel.
    interrupt: crate::Interrupt,
    /// The settings it was built with, which every run follows.
    settings: SqpSettings,
}

impl SqpCore {
    /// Sets up Clarabel and the Newton step on the patterns of P (upper triangle, every
    /// diagonal present) and A. `p0` is P with a positive-definite placeholder so that
    /// Clarabel's first factorisation is well posed; real values are written per solve.
    /// With `stages` (each variable's and each row's stage), the Newton steps factor their
    /// KKT systems stage by stage (`EqpSolver::use_stages`).
    pub fn new(
        p: CscMatrix<f64>,
        p0: &CscMatrix<f64>,
        a: CscMatrix<f64>,
        eq_rows: usize,
        st: &SqpSettings,
        stages: Option<(&[usize], &[usize])>,
    ) -> Result<Self> {
        let (nv, nr) = (a.n, a.m);
        let cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(eq_rows), NonnegativeConeT(nr - eq_rows)];
        let solver = DefaultSolver::new(p0, &vec![0.0; nv], &a, &vec![1.0; nr], &cones, st.clarabel.to_clarabel())
            .map_err(|e| EcoError::Solver(format!("SQP set-up: {e:?}")))?;
        let mut eqp = EqpSolver::new(&p, &a, eq_rows, st.kkt, st.linear_solve_accuracy * st.kkt_tolerance);
        if let (Some(e), Some((var_stage, row_stage))) = (eqp.as_mut(), stages) {
            let staged = e.use_stages(var_stage, row_stage);
            debug_assert!(staged, "a staged KKT pattern couples only neighbouring stages");
        }
        Ok(SqpCore {
            eq_rows,
            solver,
            p,
            a,
            q: vec![0.0; nv],
            rhs: vec![0.0; nr],
            iterate: PrimalDual::zeros(nv, nr),
            trial: vec![0.0; nv],
            grad: vec![0.0; nv],
            value: vec![0.0; nr],
            ub: vec![0.0; nr],
            eqp,
            active: vec![false; nr],
            step: PrimalDual::zeros(nv, nr),
            z_saved: vec![0.0; nr],
            z_newton: vec![0.0; nr],
            start: PrimalDual::zeros(nv, nr),
            stationarity: vec![0.0; nv],
            settings: *st,
            trace: crate::solver::trace_from_env(),
            interrupt: crate::Interrupt::never(),
        })
    }

    /// The settings the core was built with.
    pub fn settings(&self) -> &SqpSettings {
        &self.settings
    }

    /// Polls `interrupt` in every iteration, Newton step and interior-point iteration.
    pub fn set_interrupt(&mut self, interrupt: &crate::Interrupt) {
        crate::interrupt::attach_to_clarabel(&mut self.solver, interrupt);
        if let Some(e) = self.eqp.as_mut() {
            e.interrupt = interrupt.clone();
        }
        self.interrupt = interrupt.clone();
    }

    /// Constraint values at the iterate (valid after [`SqpCore::run`]).
    pub fn values(&self) -> &[f64] {
        &self.value
    }

    /// Upper bounds of the rows (valid after [`SqpCore::run`]).
    pub fn upper(&self) -> &[f64] {
        &self.ub
    }

    /// The SQP from the iterate in `x`, `z`. With `newton_first` (a pass budget), Newton
    /// steps on the active set the caller left in `active` come before any QP, correcting it
    /// for up to that many passes (`warm_start::correction_passes`). With
    /// `stop_on_infeasible`, a primal-infeasible QP ends the run with `infeasible` set.
    ///
    /// One iteration: the QP in the step (`qp_step`), a merit line search along it
    /// (`line_search`), the move with the multipliers (`accept_step`) and, after a full step,
    /// Newton steps on the QP's active set (`newton_phase`).
    pub fn run<M: SqpModel>(
        &mut self,
        m: &mut M,
        p: &M::Problem,
        newton_first: Option<usize>,
        stop_on_infeasible: bool,
    ) -> RunOutcome {
        let mut r = self.start(m, p);
        // From a known active set (the previous plan's, shifted one stage), Newton steps
        // alone often reach the tolerance: no QP at all. Anything short of it goes on to the QPs.
        if let Some(passes) = newton_first {
            r.kkt = self.kkt_residual(m);
            let give_up = Some(self.settings.kkt.active_set_passes);
            r.kkt = self.newton_steps(m, p, r.kkt, passes, give_up, &mut r.iterations, &mut r.f);
            if r.kkt <= self.settings.kkt_tolerance {
                return self.outcome(&r, PlanStatus::Converged, false);
            }
        }
        // QP iterations in a row whose step promised a negligible decrease of the merit.
        let mut stalled = 0u32;
        while r.iterations < self.settings.max_iterations && !self.interrupt.requested() {
            r.iterations += 1;
            let changed = match self.qp_step(m, p, &mut r, stop_on_infeasible) {
                QpStep::Solved { changed } => changed,
                QpStep::Infeasible => return self.outcome(&r, PlanStatus::MaxIterations, true),
                QpStep::Unusable(status) => return self.outcome(&r, status, false),
            };
            let Some(alpha) = self.line_search(m, p, &mut r) else {
                // Stalled: the current iterate stays (its constraint values restored).
                m.constraints(p, &self.iterate.x, false, &mut self.value);
                return self.outcome(&r, PlanStatus::MaxIterations, false);
            };
            self.accept_step(m, p, alpha, &mut r);
            if self.trace {
                self.trace_iteration(m, &r, changed, alpha);
            }
            if self.settings.active_set_newton && alpha == 1.0 {
                self.newton_phase(m, p, changed, &mut r);
            }
            if r.kkt <= self.settings.kkt_tolerance {
                return self.outcome(&r, PlanStatus::Converged, false);
            }
            // A stall: near a solution, the QP's step promised next to nothing.
            let negligible = -r.slope <= self.settings.stall_decrease * (1.0 + r.merit0.abs());
            stalled = if negligible && r.kkt <= self.settings.stall_kkt { stalled + 1 } else { 0 };
            if self.settings.stall_iterations > 0 && stalled >= self.settings.stall_iterations {
                return self.outcome(&r, PlanStatus::MaxIterations, false);
            }
        }
        self.outcome(&r, PlanStatus::MaxIterations, false)
    }

    /// Bounds, stage values, objective, gradient, constraint values and Jacobian at the
    /// iterate.
    fn start<M: SqpModel>(&mut self, m: &mut M, p: &M::Problem) -> Progress {
        m.bounds(p, &mut self.ub);
        m.evaluate(p, &self.iterate.x, false);
        let f = m.objective(p, &self.iterate.x, false);
        m.gradient(p, &self.iterate.x, &mut self.grad);
        m.constraints(p, &self.iterate.x, false, &mut self.value);
        m.jacobian(p, &mut self.a);
        Progress {
            f,
            nu: 0.0,
            iterations: 0,
            qp_iterations: 0,
            qp_solves: 0,
            kkt: f64::INFINITY,
            solved_once: false,
            last_qp_iterations: None,
            merit0: 0.0,
            slope: 0.0,
        }
    }

    fn outcome(&self, r: &Progress, status: PlanStatus, infeasible: bool) -> RunOutcome {
        RunOutcome {
            status,
            iterations: r.iterations,
            qp_iterations: r.qp_iterations,
            qp_solves: r.qp_solves,
            kkt: r.kkt,
            infeasible,
            interrupted: self.interrupt.requested(),
            last_qp_iterations: r.last_qp_iterations,
        }
    }

    /// The QP in the step d, min 1/2 d'Hd + g'd subject to J d <= ub - value(x), solved by
    /// Clarabel; records its active set (returning how many rows changed).
    fn qp_step<M: SqpModel>(
        &mut self,
        m: &mut M,
        p: &M::Problem,
        r: &mut Progress,
        stop_on_infeasible: bool,
    ) -> QpStep {
        m.hessian(p, &self.iterate.z, &mut self.p, false);
        self.set_bound_residuals();
        self.q.copy_from_slice(&self.grad);
        let updated = self
            .solver
            .update_P(&self.p.nzval)
            .and_then(|_| self.solver.update_A(&self.a.nzval))
            .and_then(|_| self.solver.update_q(&self.q))
            .and_then(|_| self.solver.update_b(&self.rhs));
        if updated.is_err() {
            return QpStep::Unusable(PlanStatus::Failed);
        }
        let t0 = self.trace.then(std::time::Instant::now);
        self.solver.solve();
        if let Some(t0) = t0 {
            eprintln!("qp {:.1} ms", t0.elapsed().as_secs_f64() * 1e3);
        }
        r.qp_solves += 1;
        let sol = &self.solver.solution;
        r.qp_iterations += sol.iterations;
        r.last_qp_iterations = Some(sol.iterations as usize);
        let ok = matches!(sol.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
            && sol.x.iter().all(|v| v.is_finite())
            && sol.z.iter().all(|v| v.is_finite());
        if stop_on_infeasible
            && matches!(sol.status, SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible)
        {
            return QpStep::Infeasible;
        }
        if !ok {
            // A QP that failed after a usable one leaves a usable iterate if it is feasible.
            let usable = r.solved_once
                && violation_inf(self.eq_rows, &self.value, &self.ub) <= self.settings.violation_tolerance;
            return QpStep::Unusable(if usable { PlanStatus::MaxIterations } else { PlanStatus::Failed });
        }
        r.solved_once = true;
        let mut changed = 0usize;
        for k in 0..self.active.len() {
            let now = k < self.eq_rows || sol.z[k] > sol.s[k];
            changed += usize::from(now != self.active[k]);
            self.active[k] = now;
        }
        QpStep::Solved { changed }
    }

    /// Backtracking along the QP's step on the exact penalty f + nu ||violation||_1 (nu
    /// raised above the QP's largest multiplier): the step length kept, or None if none down
    /// to `min_step` decreases the merit enough. The trial point is left in `trial`.
    fn line_search<M: SqpModel>(&mut self, m: &mut M, p: &M::Problem, r: &mut Progress) -> Option<f64> {
        let eq = self.eq_rows;
        let sol = &self.solver.solution;
        let z_max = sol.z.iter().fold(0.0f64, |m, z| m.max(z.abs()));
        r.nu = r.nu.max(1.1 * z_max + 1.0);
        let viol0 = violation_l1(eq, &self.value, &self.ub);
        let merit0 = r.f + r.nu * viol0;
        let slope: f64 = self.grad.iter().zip(&sol.x).map(|(g, d)| g * d).sum::<f64>() - r.nu * viol0;
        // At the noise floor of the merit the model's predicted decrease cannot be
        // measured: take the full step (it satisfies the linearised constraints).
        let negligible = -slope <= 1e-10 * (1.0 + merit0.abs());
        r.merit0 = merit0;
        r.slope = slope;
        let mut alpha = 1.0;
        while alpha >= self.settings.min_step {
            let sol = &self.solver.solution;
            for k in 0..self.iterate.x.len() {
                self.trial[k] = self.iterate.x[k] + alpha * sol.x[k];
            }
            m.clean_point(p, &mut self.trial);
            m.evaluate(p, &self.trial, true);
            let f_trial = m.objective(p, &self.trial, true);
            m.constraints(p, &self.trial, true, &mut self.value);
            let merit = f_trial + r.nu * violation_l1(eq, &self.value, &self.ub);
            if negligible || merit <= merit0 + self.settings.armijo * alpha * slope.min(0.0) {
                r.f = f_trial;
                return Some(alpha);
            }
            alpha *= 0.5;
        }
        None
    }

    /// Moves to the trial point with the multipliers a fraction `alpha` of the way to the
    /// QP's, and evaluates the gradient, Jacobian and KKT residual there.
    fn accept_step<M: SqpModel>(&mut self, m: &mut M, p: &M::Problem, alpha: f64, r: &mut Progress) {
        std::mem::swap(&mut self.iterate.x, &mut self.trial);
        m.accept_trial();
        let sol = &self.solver.solution;
        for k in 0..self.iterate.z.len() {
            self.iterate.z[k] += alpha * (sol.z[k] - self.iterate.z[k]);
        }
        m.clean_multipliers(p, &mut self.iterate.z);
        m.gradient(p, &self.iterate.x, &mut self.grad);
        m.jacobian(p, &mut self.a);
        r.kkt = self.kkt_residual(m);
    }

    /// After a full step the QP's active set is trusted: Newton steps on it finish the job,
    /// each one sparse factorisation instead of an interior-point QP. The active-set
    /// correction may take `newton_passes_per_change` passes per row the QP changed.
    fn newton_phase<M: SqpModel>(&mut self, m: &mut M, p: &M::Problem, changed: usize, r: &mut Progress) {
        let fixed = self.settings.kkt.active_set_passes;
        let passes = if self.settings.newton_passes_per_change == 0 {
            fixed
        } else {
            (fixed + self.settings.newton_passes_per_change * changed).min(self.settings.max_newton_passes)
        };
        // A budget beyond the fixed passes may be cut short from its first pass on, once more
        // rows are off than the passes left could move; the fixed budget alone runs out.
        let give_up = (passes > fixed).then_some(0);
        r.kkt = self.newton_steps(m, p, r.kkt, passes, give_up, &mut r.iterations, &mut r.f);
    }

    /// The diagnostic line of an iteration (`ECOTRAJ_SQP_TRACE`).
    fn trace_iteration<M: SqpModel>(&self, m: &M, r: &Progress, changed: usize, alpha: f64) {
        let (ks, kf, kc) = self.kkt_parts(m);
        let mut worst = (0usize, 0.0f64);
        for col in 0..self.a.n {
            let g = self.lagrangian_gradient(col);
            if g.abs() > worst.1 {
                worst = (col, g.abs());
            }
        }
        eprintln!("  worst stationarity: column {} residual {:.3e}", worst.0, worst.1);
        eprintln!(
            "sqp {:3} qp ipm {:3} changed {changed:5} alpha {alpha:.4} merit0 {:.6e} slope {:.3e} nu {:.3e} f {:.6e} \
             kkt stat {ks:.2e} feas {kf:.2e} comp {kc:.2e}",
            r.iterations, self.solver.solution.iterations, r.merit0, r.slope, r.nu, r.f
        );
    }

    /// Newton steps while they are kept and the tolerance is not reached (each counted as an
    /// iteration, the objective `f` updated), each correcting the active set for up to
    /// `passes` passes (giving up early from pass `give_up` on, if given, once more rows are
    /// off than the passes left could move); returns the KKT reached.
    #[allow(clippy::too_many_arguments)]
    fn newton_steps<M: SqpModel>(
        &mut self,
        m: &mut M,
        p: &M::Problem,
        mut kkt: f64,
        passes: usize,
        give_up: Option<usize>,
        iterations: &mut u32,
        f: &mut f64,
    ) -> f64 {
        // The factors of the last full step, while they are those of the current active set.
        let mut factored = false;
        while kkt > self.settings.kkt_tolerance
            && *iterations < self.settings.max_iterations
            && !self.interrupt.requested()
        {
            let chord = if factored && self.settings.chord_steps { self.chord_step(m, p, kkt) } else { None };
            let step = chord.or_else(|| {
                let s = self.newton_step(m, p, kkt, passes, give_up);
                factored = s.is_some();
                s
            });
            match step {
                Some((new_kkt, new_f)) => {
                    *iterations += 1;
                    kkt = new_kkt;
                    *f = new_f;
                }
                None => break,
            }
        }
        kkt
    }

    /// One Newton step on the current active set from the current iterate. Kept, with its
    /// multipliers, when they are dual feasible and the KKT residual falls to the tolerance
    /// or by a factor 10 (`take_step`, or `second_order_correction` after it); otherwise the
    /// iterate is left as it was. Returns (KKT, objective).
    fn newton_step<M: SqpModel>(
        &mut self,
        m: &mut M,
        p: &M::Problem,
        kkt: f64,
        passes: usize,
        give_up: Option<usize>,
    ) -> Option<(f64, f64)> {
        m.hessian(p, &self.iterate.z, &mut self.p, true);
        self.set_bound_residuals();
        let eqp = self.eqp.as_mut()?;
        let t0 = self.trace.then(std::time::Instant::now);
        self.z_saved.copy_from_slice(&self.iterate.z);
        let consistent = eqp.solve_active_set(
            QpData { p: &self.p, a: &self.a, grad: &self.grad, r: &self.rhs },
            &mut self.active,
            &mut self.step.x,
            &mut self.iterate.z,
            passes,
            give_up,
        );
        if consistent != Some(true) {
            if self.trace {
                eprintln!(
                    "  newton: active set not consistent ({consistent:?}) after {} passes, flagged {:?}, {:.1} ms",
                    eqp.passes,
                    eqp.flagged,
                    t0.map_or(0.0, |t| t.elapsed().as_secs_f64() * 1e3)
                );
            }
            self.iterate.z.copy_from_slice(&self.z_saved);
            return None;
        }
        let passes = Some(eqp.passes);
        if let Some(kept) = self.take_step(m, p, kkt, passes) {
            return Some(kept);
        }
        self.second_order_correction(m, p, kkt)
    }

    /// Second-order correction of a refused Newton step (the Maratos effect). Far from the
    /// solution the step's nonlinear remainder, the rows' curvature times the step squared,
    /// leaves active rows off their bounds; with the band's multipliers of 1e3-1e4 that
    /// raises complementarity above what the step gained, though the active set is right.
    /// A chord step on the same factors removes that remainder: the Newton step and its
    /// correction are kept together if together they pass the Newton step's test against
    /// `kkt`, the residual before both; otherwise the iterate is restored.
    fn second_order_correction<M: SqpModel>(&mut self, m: &mut M, p: &M::Problem, kkt: f64) -> Option<(f64, f64)> {
        // `take_step` restored the iterate and its multipliers; the step and the Newton
        // multipliers are in `step` and `z_newton`.
        self.start.copy_from(&self.iterate);
        for k in 0..self.iterate.x.len() {
            self.iterate.x[k] += self.step.x[k];
        }
        m.clean_point(p, &mut self.iterate.x);
        self.iterate.z.copy_from_slice(&self.z_newton);
        m.clean_multipliers(p, &mut self.iterate.z);
        self.evaluate_at_x(m, p);
        if let Some(kept) = self.chord_step(m, p, kkt) {
            if self.trace {
                eprintln!("  second-order correction kept");
            }
            return Some(kept);
        }
        self.iterate.copy_from(&self.start);
        self.evaluate_at_x(m, p);
        None
    }

    /// A simplified-Newton (chord) step: the KKT system of the last Newton step, factored at
    /// the point before it, solved for the residuals at the current point. After a Newton
    /// step the nonlinear rows (traction, k1 V^2) are left off by the square of the step;
    /// the chord step removes most of that at the cost of a few triangular solves instead of
    /// a new factorisation. Kept on the same terms as a Newton step.
    fn chord_step<M: SqpModel>(&mut self, m: &mut M, p: &M::Problem, kkt: f64) -> Option<(f64, f64)> {
        let eq = self.eq_rows;
        for col in 0..self.a.n {
            self.stationarity[col] = self.lagrangian_gradient(col);
        }
        self.set_bound_residuals();
        let z_scale = self.iterate.z[eq..].iter().fold(0.0f64, |m, z| m.max(z.abs()));
        let eqp = self.eqp.as_mut()?;
        eqp.resolve(&self.stationarity, &self.rhs, z_scale, &mut self.step.x, &mut self.step.z)?;
        if !self.step.x.iter().chain(&self.step.z).all(|x| x.is_finite()) {
            return None;
        }
        self.z_saved.copy_from_slice(&self.iterate.z);
        for k in 0..self.iterate.z.len() {
            self.iterate.z[k] += self.step.z[k];
        }
        // The active rows' multipliers must stay dual feasible, as in a Newton step.
        let z_max = self.iterate.z[eq..].iter().fold(0.0f64, |m, z| m.max(z.abs()));
        if self.iterate.z[eq..].iter().any(|&z| z < -1e-9 * (1.0 + z_max)) {
            self.iterate.z.copy_from_slice(&self.z_saved);
            return None;
        }
        for z in &mut self.iterate.z[eq..] {
            *z = z.max(0.0);
        }
        self.take_step(m, p, kkt, None)
    }

    /// Moves to x + step with the multipliers in `z` (the old ones in `z_saved`); keeps the
    /// move when the KKT residual falls to the tolerance or by a factor 10, else restores
    /// the iterate. Returns (KKT, objective) if kept. `passes`: the Newton step's (None: a
    /// chord step), for the trace.
    fn take_step<M: SqpModel>(
        &mut self,
        m: &mut M,
        p: &M::Problem,
        kkt: f64,
        passes: Option<usize>,
    ) -> Option<(f64, f64)> {
        for k in 0..self.iterate.x.len() {
            self.trial[k] = self.iterate.x[k] + self.step.x[k];
        }
        m.clean_point(p, &mut self.trial);
        m.clean_multipliers(p, &mut self.iterate.z);
        std::mem::swap(&mut self.iterate.x, &mut self.trial);
        m.accept_trial();
        self.evaluate_at_x(m, p);
        let new_kkt = self.kkt_residual(m);
        if self.trace {
            let (ks, kf, kc) = self.kkt_parts(m);
            let what = passes.map_or("chord".to_string(), |k| format!("newton: {k} passes"));
            eprintln!("  {what}, kkt {kkt:.2e} -> {new_kkt:.2e} (stat {ks:.2e} feas {kf:.2e} comp {kc:.2e})");
        }
        if new_kkt <= self.settings.kkt_tolerance || new_kkt <= 0.1 * kkt {
            return Some((new_kkt, m.objective(p, &self.iterate.x, false)));
        }
        std::mem::swap(&mut self.iterate.x, &mut self.trial);
        m.accept_trial();
        self.z_newton.copy_from_slice(&self.iterate.z);
        self.iterate.z.copy_from_slice(&self.z_saved);
        self.evaluate_at_x(m, p);
        None
    }

    /// Column `col` of the Lagrangian's gradient, grad f + A^T z, at the current iterate.
    #[inline(always)]
    fn lagrangian_gradient(&self, col: usize) -> f64 {
        let mut r = self.grad[col];
        for k in self.a.colptr[col]..self.a.colptr[col + 1] {
            r += self.a.nzval[k] * self.iterate.z[self.a.rowval[k]];
        }
        r
    }

    /// rhs = each row's residual to its bound, ub - value(x).
    fn set_bound_residuals(&mut self) {
        for k in 0..self.rhs.len() {
            self.rhs[k] = self.ub[k] - self.value[k];
        }
    }

    /// Stage values, constraint values, gradient and Jacobian at the current iterate.
    fn evaluate_at_x<M: SqpModel>(&mut self, m: &mut M, p: &M::Problem) {
        m.evaluate(p, &self.iterate.x, false);
        m.constraints(p, &self.iterate.x, false, &mut self.value);
        m.gradient(p, &self.iterate.x, &mut self.grad);
        m.jacobian(p, &mut self.a);
    }

    pub fn kkt_residual<M: SqpModel>(&self, m: &M) -> f64 {
        let (a, b, c) = self.kkt_parts(m);
        a.max(b).max(c)
    }

    /// KKT residual of the NLP at x with multipliers z (see `SqpSettings::kkt_tolerance`):
    /// (stationarity, feasibility, complementarity).
    pub fn kkt_parts<M: SqpModel>(&self, m: &M) -> (f64, f64, f64) {
        // Stationarity: grad f + A^T z, column by column of the CSC Jacobian.
        let mut stat = 0.0f64;
        let mut gnorm = 0.0f64;
        for col in 0..self.a.n {
            stat = stat.max(self.lagrangian_gradient(col).abs());
            if m.scales_stationarity(col) {
                gnorm = gnorm.max(self.grad[col].abs());
            }
        }
        let scale = 1.0 + gnorm;
        let feas = violation_inf(self.eq_rows, &self.value, &self.ub);
        let mut comp = 0.0f64;
        for k in self.eq_rows..self.value.len() {
            comp = comp.max((self.iterate.z[k] * (self.ub[k] - self.value[k])).abs());
        }
        (stat / scale, feas, comp)
    }
}

/// L1 constraint violation for the merit function. Violations below 1e-9 (round-off of
/// constraints that both points satisfy) are ignored, so that a large penalty parameter
/// does not turn round-off into merit noise.
fn violation_l1(eq: usize, val: &[f64], ub: &[f64]) -> f64 {
    const DEAD_ZONE: f64 = 1e-9;
    let mut v = 0.0;
    for k in 0..val.len() {
        let d = val[k] - ub[k];
        let d = if k < eq { d.abs() } else { d.max(0.0) };
        v += (d - DEAD_ZONE).max(0.0);
    }
    v
}

/// Worst constraint violation (equalities both ways).
pub(crate) fn violation_inf(eq: usize, val: &[f64], ub: &[f64]) -> f64 {
    let mut v = 0.0f64;
    for k in 0..val.len() {
        let d = val[k] - ub[k];
        v = v.max(if k < eq { d.abs() } else { d.max(0.0) });
    }
    v
}

/// The stage quantities at an iterate: speed, apparent acceleration, brake and traction,
/// the energy rate F(V, U) (fuel or battery power, [`VehicleModel::energy`]) with its
/// derivatives, and for a battery-electric vehicle the regen limit at V.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StageEval {
    pub v: f64,
    pub a: f64,
    pub b: f64,
    pub u: f64,
    /// The energy rate F(V, U) and its derivatives.
    pub energy: EnergyEval,
    /// The regen torque limit r_T(V) (m/s^2) and its first and second derivatives in V: the
    /// traction's lower row reads U + r_T(V) >= 0 (0 without regen: U >= 0).
    pub r_t: f64,
    pub r_t_v: f64,
    pub r_t_vv: f64,
    /// The least traction at V: 0, or minus the regen limit (torque and power).
    pub u_floor: f64,
}

impl StageEval {
    /// The stage at speed `v`, apparent acceleration `a`, brake `b` and traction `u` of the
    /// vehicle `vm`.
    #[inline]
    pub fn at(vm: &VehicleModel, v: f64, a: f64, b: f64, u: f64) -> Self {
        let (r_t, r_t_v, r_t_vv, u_floor) = match &vm.electric {
            Some(ev) => {
                let (r, r_v) = ev.regen_torque_limit(v);
                (r, r_v, ev.regen_torque_curvature(v), -ev.regen_limit(v))
            }
            None => (0.0, 0.0, 0.0, 0.0),
        };
        StageEval { v, a, b, u, energy: vm.energy(v, u), r_t, r_t_v, r_t_vv, u_floor }
    }
}

/// Central finite-difference checks of an SQP model's derivatives at a point, for the
/// models' tests: the objective's gradient, the constraint Jacobian and the exact Lagrangian
/// Hessian (the Newton step's, `hessian(.., true)`) against differences of the objective, of
/// the constraint values and of the Lagrangian's gradient.
#[cfg(test)]
pub(crate) mod derivative_check {
    use super::*;

    /// Largest relative error (|analytic - difference| / (1 + |difference|)) of (gradient,
    /// Jacobian, Hessian) at `x` with multipliers `z`; `core` supplies the matrices' patterns.
    pub fn errors<M: SqpModel>(
        m: &mut M,
        p: &M::Problem,
        core: &mut SqpCore,
        x: &[f64],
        z: &[f64],
        h: f64,
    ) -> (f64, f64, f64) {
        let (nv, nr) = (x.len(), z.len());
        let err = |a: f64, fd: f64| (a - fd).abs() / (1.0 + fd.abs());
        let mut grad = vec![0.0; nv];
        let at = |m: &mut M, core: &mut SqpCore, x: &[f64], grad: &mut Vec<f64>| {
            m.evaluate(p, x, false);
            m.gradient(p, x, grad);
            m.jacobian(p, &mut core.a);
        };
        at(m, core, x, &mut grad);
        let jac = dense(&core.a, false);
        m.hessian(p, z, &mut core.p, true);
        let hess = dense(&core.p, true);
        let lagrangian_gradient = |jac: &[Vec<f64>], grad: &[f64]| -> Vec<f64> {
            (0..nv).map(|c| grad[c] + (0..nr).map(|r| jac[r][c] * z[r]).sum::<f64>()).collect()
        };
        let (mut eg, mut ej, mut eh) = (0.0f64, 0.0f64, 0.0f64);
        let (mut vp, mut vm) = (vec![0.0; nr], vec![0.0; nr]);
        let mut g2 = vec![0.0; nv];
        for k in 0..nv {
            let mut xp = x.to_vec();
            xp[k] += h;
            let mut xm = x.to_vec();
            xm[k] -= h;
            m.evaluate(p, &xp, false);
            let fp = m.objective(p, &xp, false);
            m.constraints(p, &xp, false, &mut vp);
            m.evaluate(p, &xm, false);
            let fm = m.objective(p, &xm, false);
            m.constraints(p, &xm, false, &mut vm);
            eg = eg.max(err(grad[k], (fp - fm) / (2.0 * h)));
            for r in 0..nr {
                ej = ej.max(err(jac[r][k], (vp[r] - vm[r]) / (2.0 * h)));
            }
            at(m, core, &xp, &mut g2);
            let lp = lagrangian_gradient(&dense(&core.a, false), &g2);
            at(m, core, &xm, &mut g2);
            let lm = lagrangian_gradient(&dense(&core.a, false), &g2);
            for c in 0..nv {
                let e = err(hess[c][k], (lp[c] - lm[c]) / (2.0 * h));
                if e > 1e-3 {
                    eprintln!("H[{c}][{k}] = {} vs fd {}", hess[c][k], (lp[c] - lm[c]) / (2.0 * h));
                }
                eh = eh.max(e);
            }
        }
        // Leave the model evaluated at x.
        at(m, core, x, &mut grad);
        (eg, ej, eh)
    }

    /// A CSC matrix as dense rows; `symmetric`: it holds the upper triangle.
    fn dense(a: &CscMatrix<f64>, symmetric: bool) -> Vec<Vec<f64>> {
        let mut d = vec![vec![0.0; a.n]; a.m];
        for col in 0..a.n {
            for k in a.colptr[col]..a.colptr[col + 1] {
                let row = a.rowval[k];
                d[row][col] += a.nzval[k];
                if symmetric && row != col {
                    d[col][row] += a.nzval[k];
                }
            }
        }
        d
    }
}
