//! The model-agnostic QP planner (the paper's general-energy baseline):
//!
//! minimise sum_i w1_i (VL_i - V_i)^2 + w2 ||A||^2 over S, V, A with the kinematics, the gap
//! band on every stage and bounds on V and A (w1_i: `HorizonProblem::tracking_weight`). The
//! gap band is softened by slacks under an exact L1 penalty, so a plan always exists; it is
//! the hard solution whenever one does.
//!
//! Variables, stage-interleaved so the KKT matrix is banded: stage 0 holds A_0 (S_0, V_0 are
//! the current state); stage i >= 1 holds S_i, V_i, A_i and the slacks sl_i (below d_min),
//! su_i (above d_max). The pattern and P are fixed per horizon; each step only q and b change.
//!
//! With the problem's jerk limit each stage gets two jerk rows. The terminal safe-stopping
//! condition (`safety`) is convex but not linear: the QP takes its tangent at the previous
//! plan's end (a lower bound of the stopping distance), and where the plan's true stop still
//! breaks the condition it is linearised again at the plan and re-solved, a few times at
//! most. The row shares the last stage's slack sl with the band's lower side.
//!
//! Active-set warm start ([`QpSettings::active_set_warm_start`]): the previous plan's active
//! set, shifted one stage, is solved as an equality-constrained QP (one sparse LDL^T,
//! `solver/eqp.rs`) and corrected row by row. When the result is consistent (every
//! multiplier >= 0, every other row satisfied) it is a KKT point of this convex QP, hence its
//! optimum; otherwise Clarabel solves the QP as before.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT, ZeroConeT};

use crate::error::{EcoError, Result};
use crate::planner::{Plan, PlanStatus, Planner};
use crate::problem::HorizonProblem;
use crate::solver::eqp::{EqpSolver, QpData};
use crate::solver::settings::KktSettings;
use crate::solver::warm_start::{correction_passes, shift_active_set};
use crate::sparse::{ClarabelSettings, Triplets};
use crate::terminal_cost::TerminalCost;

/// Settings of the QP planner.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QpSettings {
    /// A slack above this (m) marks the plan as `InfeasibleSoftened`. Default 1e-6.
    pub violation_tolerance: f64,
    /// The interior-point solver: Clarabel at tolerance 1e-8 without iterative refinement,
    /// as for the SQP, so that solve times compare like with like.
    pub clarabel: ClarabelSettings,
    /// Try the previous plan's active set (shifted one stage) by one sparse LDL^T solve before
    /// calling Clarabel. Default true; the plan is the same QP optimum either way.
    #[serde(default = "enabled")]
    pub active_set_warm_start: bool,
    /// The warm start's linear algebra: the SQP's defaults, with bulk moves
    /// (`KktSettings::bulk_moves`).
    #[serde(default = "qp_kkt")]
    pub kkt: KktSettings,
}

fn qp_kkt() -> KktSettings {
    KktSettings { bulk_moves: true, ..KktSettings::default() }
}

fn enabled() -> bool {
    true
}

impl Default for QpSettings {
    fn default() -> Self {
        QpSettings {
            violation_tolerance: 1e-6,
            clarabel: ClarabelSettings { iterative_refinement: false, ..ClarabelSettings::default() },
            active_set_warm_start: true,
            kkt: qp_kkt(),
        }
    }
}

impl QpSettings {
    /// Checks that the tolerance is finite and > 0, the KKT and the Clarabel settings.
    ///
    /// Errors: [`EcoError::InvalidParameter`] naming the
    /// first setting out of range.
    pub fn validate(&self) -> Result<()> {
        crate::error::positive("violation_tolerance", self.violation_tolerance)?;
        self.kkt.validate()?;
        self.clarabel.validate()
    }
}

/// Column of each variable and index of each row.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Layout {
    n: usize,
    /// With the jerk rows (2 a stage).
    jerk: bool,
    /// With the terminal row (the last row of all).
    terminal: bool,
}

impl Layout {
    const A0: usize = 0;
    fn vars(&self) -> usize {
        1 + 5 * (self.n - 1)
    }
    fn base(i: usize) -> usize {
        1 + 5 * (i - 1)
    }
    fn s(i: usize) -> usize {
        Self::base(i)
    }
    fn v(i: usize) -> usize {
        Self::base(i) + 1
    }
    fn a(i: usize) -> usize {
        if i == 0 {
            Self::A0
        } else {
            Self::base(i) + 2
        }
    }
    fn sl(i: usize) -> usize {
        Self::base(i) + 3
    }
    fn su(i: usize) -> usize {
        Self::base(i) + 4
    }
    /// Equality rows: 2 per transition.
    fn eq_rows(&self) -> usize {
        2 * (self.n - 1)
    }
    /// Stage 0's rows: A_0's bounds (and its jerk rows).
    fn stage0_rows(&self) -> usize {
        2 + 2 * usize::from(self.jerk)
    }
    /// A later stage's rows: 8 (and its 2 jerk rows).
    fn stage_rows(&self) -> usize {
        8 + 2 * usize::from(self.jerk)
    }
    fn ineq_rows(&self) -> usize {
        self.stage0_rows() + self.stage_rows() * (self.n - 1) + usize::from(self.terminal)
    }
    fn rows(&self) -> usize {
        self.eq_rows() + self.ineq_rows()
    }
    fn terminal_row(&self) -> usize {
        debug_assert!(self.terminal);
        self.rows() - 1
    }
    /// The stage of each variable and of each row, for the stage-by-stage factorisation
    /// (`stage_kkt`): stage i's variables and rows in block i, and the two kinematic rows
    /// from stage i to i + 1 in block i + 1, with the position and speed they define.
    fn stages(&self) -> (Vec<usize>, Vec<usize>) {
        let mut var = vec![0; self.vars()];
        for i in 1..self.n {
            for k in 0..5 {
                var[Self::base(i) + k] = i;
            }
        }
        let mut row = vec![0; self.rows()];
        for (r, stage) in row.iter_mut().enumerate().take(self.eq_rows()) {
            *stage = r / 2 + 1;
        }
        for i in 1..self.n {
            for k in 0..self.stage_rows() {
                row[self.stage_row(i, k)] = i;
            }
        }
        if self.terminal {
            row[self.terminal_row()] = self.n - 1;
        }
        (var, row)
    }
    /// Row k of stage i >= 1 (0..stage_rows()); of stage 0, k = 0, 1 are A_0's upper and
    /// lower bounds and 2, 3 its jerk rows.
    fn stage_row(&self, i: usize, k: usize) -> usize {
        if i == 0 {
            self.eq_rows() + k
        } else {
            self.eq_rows() + self.stage0_rows() + self.stage_rows() * (i - 1) + k
        }
    }
}

/// Stage-row indices (within a stage i >= 1) of A's upper and lower bounds, and of the jerk
/// rows A_i - A_{i-1} <= j dt and A_{i-1} - A_i <= j dt.
const A_HI: usize = 4;
const A_LO: usize = 5;
const JERK_HI: usize = 8;
const JERK_LO: usize = 9;

/// The solver of one horizon length, kept across steps.
struct Workspace {
    lay: Layout,
    dt: f64,
    time_headway: f64,
    weights: (f64, f64),
    /// The forecast fade the P diagonal was built with.
    tracking_fade: Option<f64>,
    solver: DefaultSolver<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    p: CscMatrix<f64>,
    a: CscMatrix<f64>,
    /// The active-set solve (None if its factorisation could not be set up).
    eqp: Option<EqpSolver>,
    /// Rows active at the last plan (equalities always), and whether they may seed the next.
    active: Vec<bool>,
    active_seeds: bool,
    /// Interior-point iterations of the last Clarabel solve (the correction's pass budget).
    last_qp_iterations: usize,
    x: Vec<f64>,
    z: Vec<f64>,
    /// Work for the KKT residual.
    grad: Vec<f64>,
    slack: Vec<f64>,
    /// A slots of the terminal row's V_{N-1} and A_{N-1} coefficients.
    terminal_slots: (usize, usize),
    /// Where the last plan ended (V_{N-1}, A_{N-1}), the next terminal linearisation's point.
    last_end: Option<(f64, f64)>,
}

/// Linearisations of the terminal condition a plan may take (the first and re-solves).
const TERMINAL_LINEARISATIONS: usize = 4;

/// The QP planner on Clarabel.
pub struct QpPlanner {
    settings: QpSettings,
    work: Option<Workspace>,
    interrupt: crate::Interrupt,
}

impl QpPlanner {
    /// A QP planner with `settings`. The solver is set up at the first plan, and again when
    /// the number of stages or the problem's rows (jerk, terminal) change.
    ///
    /// Errors: [`EcoError::InvalidParameter`] if the
    /// settings are out of range ([`QpSettings::validate`]).
    pub fn new(settings: QpSettings) -> Result<Self> {
        settings.validate()?;
        Ok(QpPlanner { settings, work: None, interrupt: crate::Interrupt::never() })
    }

    fn build(&self, p: &HorizonProblem, lay: Layout) -> Result<Workspace> {
        let n = lay.n;
        let nv = lay.vars();
        let (dt, th) = (p.dt, p.band.time_headway);
        let w2 = p.weights.w2;

        // P: diagonal (upper triangle); explicit zeros keep every diagonal slot in the pattern.
        let mut pt = Triplets::new(nv, nv);
        pt.push(Layout::A0, Layout::A0, 2.0 * w2);
        for i in 1..n {
            pt.push(Layout::s(i), Layout::s(i), 0.0);
            pt.push(Layout::v(i), Layout::v(i), 2.0 * p.tracking_weight(i));
            pt.push(Layout::a(i), Layout::a(i), 2.0 * w2);
            pt.push(Layout::sl(i), Layout::sl(i), 0.0);
            pt.push(Layout::su(i), Layout::su(i), 0.0);
        }
        let (pm, _) = pt.to_csc();

        let rows = lay.eq_rows() + lay.ineq_rows();
        let mut at = Triplets::new(rows, nv);
        let mut r = 0;
        for i in 0..n - 1 {
            // S_{i+1} - S_i - dt V_i - dt^2/2 A_i = 0 (S_0, V_0 go to b)
            at.push(r, Layout::s(i + 1), 1.0);
            if i > 0 {
                at.push(r, Layout::s(i), -1.0);
                at.push(r, Layout::v(i), -dt);
            }
            at.push(r, Layout::a(i), -0.5 * dt * dt);
            r += 1;
            // V_{i+1} - V_i - dt A_i = 0
            at.push(r, Layout::v(i + 1), 1.0);
            if i > 0 {
                at.push(r, Layout::v(i), -1.0);
            }
            at.push(r, Layout::a(i), -dt);
            r += 1;
        }
        // A_0 bounds (and jerk rows from a_prev: the same columns, their own bounds)
        for _ in 0..lay.stage0_rows() / 2 {
            at.push(r, Layout::A0, 1.0);
            r += 1;
            at.push(r, Layout::A0, -1.0);
            r += 1;
        }
        for i in 1..n {
            // lower gap: S + th V - sl <= SL - d_min
            at.push(r, Layout::s(i), 1.0);
            at.push(r, Layout::v(i), th);
            at.push(r, Layout::sl(i), -1.0);
            r += 1;
            // upper gap: -S - th V - su <= d_max - SL
            at.push(r, Layout::s(i), -1.0);
            at.push(r, Layout::v(i), -th);
            at.push(r, Layout::su(i), -1.0);
            r += 1;
            for (col, sign) in [(Layout::v(i), 1.0), (Layout::v(i), -1.0), (Layout::a(i), 1.0), (Layout::a(i), -1.0)] {
                at.push(r, col, sign);
                r += 1;
            }
            at.push(r, Layout::sl(i), -1.0);
            r += 1;
            at.push(r, Layout::su(i), -1.0);
            r += 1;
            if lay.jerk {
                at.push(r, Layout::a(i), 1.0);
                at.push(r, Layout::a(i - 1), -1.0);
                r += 1;
                at.push(r, Layout::a(i), -1.0);
                at.push(r, Layout::a(i - 1), 1.0);
                r += 1;
            }
        }
        // terminal: S + D_V V + D_A A - sl <= bound (coefficients set per plan)
        let mut terminal_handles = (0, 0);
        if lay.terminal {
            let last = n - 1;
            at.push(r, Layout::s(last), 1.0);
            terminal_handles = (at.push(r, Layout::v(last), 0.0), at.push(r, Layout::a(last), 0.0));
            at.push(r, Layout::sl(last), -1.0);
            r += 1;
        }
        debug_assert_eq!(r, rows);
        let (am, aslot) = at.to_csc();
        let terminal_slots = (aslot[terminal_handles.0], aslot[terminal_handles.1]);
        let cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(lay.eq_rows()), NonnegativeConeT(lay.ineq_rows())];
        let q = vec![0.0; nv];
        let b = vec![0.0; rows];
        let solver = DefaultSolver::new(&pm, &q, &am, &b, &cones, self.settings.clarabel.to_clarabel())
            .map_err(|e| EcoError::Solver(format!("QP set-up: {e:?}")))?;
        let mut eqp = EqpSolver::new(&pm, &am, lay.eq_rows(), self.settings.kkt, 0.0);
        if let Some(e) = eqp.as_mut() {
            // Factored stage by stage (`stage_kkt`): exact, no refinement.
            let (var_stage, row_stage) = lay.stages();
            let staged = e.use_stages(&var_stage, &row_stage);
            debug_assert!(staged, "the QP's KKT pattern couples only neighbouring stages");
        }
        Ok(Workspace {
            lay,
            dt,
            time_headway: th,
            weights: (p.weights.w1, w2),
            tracking_fade: p.tracking_fade,
            solver,
            q,
            b,
            p: pm,
            a: am,
            eqp,
            active: vec![false; rows],
            active_seeds: false,
            last_qp_iterations: 0,
            x: vec![0.0; nv],
            z: vec![0.0; rows],
            grad: vec![0.0; nv],
            slack: vec![0.0; rows],
            terminal_slots,
            last_end: None,
        })
    }

    fn fill_data(&self, p: &HorizonProblem, lay: Layout, q: &mut [f64], b: &mut [f64]) {
        let n = lay.n;
        let dt = p.dt;
        for i in 1..n {
            q[Layout::v(i)] = -2.0 * p.tracking_weight(i) * p.leader_v[i];
            q[Layout::sl(i)] = p.band.penalty_below;
            q[Layout::su(i)] = p.band.penalty_above;
        }

        b.iter_mut().for_each(|x| *x = 0.0);
        b[0] = p.s0 + dt * p.v0;
        b[1] = p.v0;
        let mut r = lay.eq_rows();
        let (lo, hi) = p.accel_bounds(0);
        b[r] = hi;
        b[r + 1] = -lo;
        if let Some((down, up)) = p.jerk_steps() {
            b[r + 2] = p.a_prev + up;
            b[r + 3] = down - p.a_prev;
        }
        r += lay.stage0_rows();
        for i in 1..n {
            let (lo, hi) = p.accel_bounds(i);
            b[r] = p.leader_s[i] - p.band.d_min;
            b[r + 1] = p.band.d_max - p.leader_s[i];
            b[r + 2] = p.vehicle.v_max;
            b[r + 3] = 0.0;
            b[r + 4] = hi;
            b[r + 5] = -lo;
            b[r + 6] = 0.0;
            b[r + 7] = 0.0;
            if let Some((down, up)) = p.jerk_steps() {
                b[r + JERK_HI] = up;
                b[r + JERK_LO] = down;
            }
            r += lay.stage_rows();
        }
    }
}

impl Workspace {
    /// Linearises the terminal condition at (v, a): its row's coefficients and bound.
    fn linearise_terminal(&mut self, p: &HorizonProblem, v: f64, a: f64) {
        let Some(bound) = p.terminal_bound() else { return };
        let d = p.stopping_distance(v, a);
        let (sv, sa) = self.terminal_slots;
        self.a.nzval[sv] = d.d_v;
        self.a.nzval[sa] = d.d_a;
        self.b[self.lay.terminal_row()] = bound - d.d + d.d_v * v + d.d_a * a;
    }
}

impl Workspace {
    /// The previous active set shifted one stage (the last stage repeated), or with `shift`
    /// false the last solve's as it is (a re-solve after the terminal row was linearised
    /// again), solved and corrected by the active-set method; true if that reached the QP's
    /// optimum.
    fn try_active_set(&mut self, lay: Layout, shift: bool) -> bool {
        let stage0_from: &[usize] = if lay.jerk { &[A_HI, A_LO, JERK_HI, JERK_LO] } else { &[A_HI, A_LO] };
        if shift {
            shift_active_set(
                &mut self.active,
                lay.n,
                lay.stage_rows(),
                |i, k| lay.stage_row(i, k),
                |j| lay.stage_row(0, j),
                stage0_from,
                lay.n - 1,
            );
        }
        let Some(eqp) = self.eqp.as_mut() else { return false };
        // The QP in x itself: gradient q at x = 0, residual b; its multipliers solved for
        // whole (the previous plan's, unshifted, made a worse start: a 100x larger median KKT
        // on the sedan at N = 1000).
        self.z.iter_mut().for_each(|z| *z = 0.0);
        let found = eqp.solve_active_set(
            QpData { p: &self.p, a: &self.a, grad: &self.q, r: &self.b },
            &mut self.active,
            &mut self.x,
            &mut self.z,
            correction_passes(eqp.active_set_passes(), self.last_qp_iterations),
            Some(eqp.active_set_passes()),
        );
        found == Some(true)
    }

    /// KKT residual of the QP at (x, z): the largest of stationarity ||P x + q + A^T z||_inf,
    /// primal violation and complementarity |z_j (b - A x)_j|.
    fn kkt_residual(&mut self, lay: Layout) -> f64 {
        let grad = &mut self.grad;
        grad.copy_from_slice(&self.q);
        for col in 0..self.p.n {
            for k in self.p.colptr[col]..self.p.colptr[col + 1] {
                let (row, v) = (self.p.rowval[k], self.p.nzval[k]);
                grad[row] += v * self.x[col];
                if row != col {
                    grad[col] += v * self.x[row];
                }
            }
        }
        let slack = &mut self.slack;
        slack.copy_from_slice(&self.b);
        for col in 0..self.a.n {
            for k in self.a.colptr[col]..self.a.colptr[col + 1] {
                let row = self.a.rowval[k];
                grad[col] += self.a.nzval[k] * self.z[row];
                slack[row] -= self.a.nzval[k] * self.x[col];
            }
        }
        let stat = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        let mut worst = stat;
        for (k, s) in slack.iter().enumerate() {
            let viol = if k < lay.eq_rows() { s.abs() } else { (-s).max(0.0) };
            let comp = if k < lay.eq_rows() { 0.0 } else { (self.z[k] * s).abs() };
            worst = worst.max(viol).max(comp);
        }
        worst
    }
}

impl QpPlanner {
    /// Solves the QP whose data `work` holds, re-linearising the terminal condition where
    /// the plan's true stop breaks it, and writes the plan.
    fn solve(&self, work: &mut Workspace, p: &HorizonProblem, out: &mut Plan) -> Result<()> {
        let lay = work.lay;
        let n = lay.n;
        let tol = self.settings.violation_tolerance;
        let last = n - 1;
        // The previous plan's end moved one stage on, else the current state.
        let mut at = work.last_end.unwrap_or((p.v0, p.a_prev));
        out.resize(n);
        out.iterations = 0;
        out.qp_solves = 0;
        out.qp_iterations = 0;
        let mut ok = false;
        for pass in 0..if lay.terminal { TERMINAL_LINEARISATIONS } else { 1 } {
            work.linearise_terminal(p, at.0, at.1);
            let updated = work.solver.update_q(&work.q).and_then(|_| work.solver.update_b(&work.b));
            let updated =
                if lay.terminal { updated.and_then(|_| work.solver.update_A(&work.a.nzval)) } else { updated };
            if let Err(e) = updated {
                return Err(EcoError::Solver(format!("QP data update: {e}")));
            }
            // The shifted active set seeds the first solve; a re-solve starts from the last one's.
            let seeded = if pass == 0 { work.active_seeds } else { ok };
            let warm = self.settings.active_set_warm_start && seeded && work.try_active_set(lay, pass == 0);
            out.iterations += 1;
            ok = warm || {
                work.solver.solve();
                let sol = &work.solver.solution;
                out.qp_solves += 1;
                out.qp_iterations += sol.iterations;
                work.last_qp_iterations = sol.iterations as usize;
                let ok = matches!(sol.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
                    && sol.x.iter().all(|x| x.is_finite());
                if ok {
                    work.x.copy_from_slice(&sol.x);
                    work.z.copy_from_slice(&sol.z);
                    for k in 0..lay.rows() {
                        work.active[k] = k < lay.eq_rows() || sol.z[k] > sol.s[k];
                    }
                }
                ok
            };
            if !ok || !lay.terminal {
                break;
            }
            // The tangent understates the stop (it is convex): re-linearise at the plan while
            // its true stop lies beyond what the linearised row allowed.
            let x = &work.x;
            let (s, v, a) = (x[Layout::s(last)], x[Layout::v(last)], x[Layout::a(last)]);
            let bound = p.terminal_bound().expect("the layout has the terminal row");
            at = (v, a);
            if s + p.stopping_distance(v, a).d - x[Layout::sl(last)] <= bound + 1e-3 * tol {
                break;
            }
        }
        work.active_seeds = ok;
        if ok {
            out.kkt_residual = work.kkt_residual(lay);
            let x = &work.x;
            out.s[0] = p.s0;
            out.v[0] = p.v0;
            out.a[0] = x[Layout::A0];
            for i in 1..n {
                out.s[i] = x[Layout::s(i)];
                out.v[i] = x[Layout::v(i)];
                out.a[i] = x[Layout::a(i)];
            }
            out.complete(p);
            out.status = if out.keeps_the_band(tol) { PlanStatus::Converged } else { PlanStatus::InfeasibleSoftened };
            work.last_end = Some((out.v[last] + out.a[last] * p.dt, out.a[last]));
        } else {
            out.kkt_residual = f64::NAN;
            out.status = PlanStatus::Failed;
            work.last_end = None;
        }
        Ok(())
    }
}

impl Planner for QpPlanner {
    fn name(&self) -> &str {
        "qp"
    }

    fn plan(&mut self, p: &HorizonProblem, out: &mut Plan) -> Result<()> {
        p.validate()?;
        // The QP's objective has no fuel term, so an energy credit (it scales with w3) is
        // nothing to it; an end-speed cost would be something, and the QP does not model it.
        if let Some(cost @ TerminalCost::EndSpeed { .. }) = p.terminal_cost {
            return Err(EcoError::param(
                "terminal_cost",
                format!("the qp planner has no terminal cost ({} needs sqp or nlp)", cost.label()),
            ));
        }
        let lay = Layout { n: p.stages(), jerk: p.jerk_max.is_some(), terminal: p.terminal.is_some() };
        let stale = match &self.work {
            Some(w) => {
                w.lay != lay
                    || w.dt != p.dt
                    || w.time_headway != p.band.time_headway
                    || w.weights != (p.weights.w1, p.weights.w2)
                    || w.tracking_fade != p.tracking_fade
            }
            None => true,
        };
        if stale {
            let mut work = self.build(p, lay)?;
            crate::interrupt::attach_to_clarabel(&mut work.solver, &self.interrupt);
            self.work = Some(work);
        }
        let mut work = self.work.take().expect("workspace built above");
        self.fill_data(p, lay, &mut work.q, &mut work.b);
        let solved = self.solve(&mut work, p, out);
        self.work = Some(work);
        solved
    }

    fn reset(&mut self) {
        if let Some(w) = self.work.as_mut() {
            w.active_seeds = false;
            w.last_end = None;
        }
    }

    fn set_interrupt(&mut self, interrupt: crate::Interrupt) {
        if let Some(w) = self.work.as_mut() {
            crate::interrupt::attach_to_clarabel(&mut w.solver, &interrupt);
        }
        self.interrupt = interrupt;
    }
}
