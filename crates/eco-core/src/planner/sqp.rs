//! The energy-model-aware SQP planner on Clarabel.
//!
//! It solves the full horizon problem of [`crate::problem`] (fuel, or a battery-electric
//! vehicle's battery power, in the objective, nonlinear dynamics with grade, the gap band on
//! every stage, all bounds) by sequential quadratic programming, each iteration one convex QP
//! on Clarabel.
//!
//! The QP is made small by eliminating what the equalities determine:
//! - A_i = (V_{i+1} - V_i) / dt (the speed kinematics), with one extra speed V_N so that the
//!   last stage's acceleration stays a decision as in the original problem;
//! - U_i = A_i + B_i + R(V_i, G_i) (the dynamics), so the fuel is F(V_i, U_i(V, B)) and the
//!   traction bounds 0 <= U <= u_max are the only nonlinear constraints left (for an EV,
//!   U's floor is the regen limit instead, its torque and power rows: `stage_rows`);
//! - S_0, V_0 are the current state (constants).
//!
//! The variables are stage-interleaved: stage 0 holds B_0; stage i >= 1 holds S_i, V_i, B_i
//! and the gap slacks sl_i, su_i; V_N comes last. Eliminating A keeps the Hessian banded and
//! makes it the exact Hessian of the objective in (V, B): the bilinear fuel term's negative
//! curvature along V-A telescopes away against the kinematics, so only the V-B coupling
//! can make it indefinite. That is convexified along the direction of the bound that is
//! active (B_i >= 0 in traction, U_i >= 0 in braking), which leaves the QP's solution on that
//! active set unchanged; a banded LDL^T checks that the result is positive definite.
//!
//! The jerk rows (with the problem's jerk limit) are linear in the speeds: A_i - A_{i-1} =
//! (V_{i+1} - 2 V_i + V_{i-1}) / dt. The terminal safe-stopping condition (`safety`) is one
//! nonlinear row at the last stage, S_{N-1} + D(V_{N-1}, A_{N-1}) <= bound, whose Jacobian and
//! Hessian come from D's analytic derivatives; softened, it shares the last stage's slack
//! with the band's lower side.
//!
//! A terminal cost T(s_N, v_N) (`terminal_cost`) reads v_N = V_N and s_N = S_{N-1} +
//! (V_{N-1} + V_N) dt / 2, the kinematics' next position: it is linear in s_N, so it adds
//! three gradient entries and the one Hessian entry d2T/dv_N^2 at (V_N, V_N).
//!
//! Globalisation: an L1 merit line search. Stopping: the KKT residual of the NLP at the new
//! iterate with the QP's multipliers (see [`SqpSettings::kkt_tolerance`]).
//!
//! Active-set Newton steps ([`SqpSettings::active_set_newton`]): in closed loop the active set
//! barely moves from one step to the next, and once it is known an SQP iteration is an
//! equality-constrained QP, one sparse LDL^T solve (`solver/eqp.rs`) instead of ~13
//! interior-point iterations. Each plan therefore starts with Newton steps on the previous
//! plan's active set shifted one stage, corrected row by row where a multiplier comes out
//! negative or a linearised bound is crossed; a step is kept only if it lowers the KKT
//! residual tenfold, and a plan ends there only at the same KKT tolerance, so what it
//! returns is a KKT point of the NLP like any other. Otherwise the QPs take over, and after a
//! full QP step Newton steps on that QP's active set finish the job (the QP's linearisation
//! leaves the coasting rows ~1e-6 off, which is what used to cost a second QP).

use clarabel::algebra::CscMatrix;

use crate::error::Result;
use crate::planner::{Plan, PlanStatus, Planner};
use crate::problem::HorizonProblem;
use crate::solver::band::{
    add_band_hessian, band_b, band_slots, band_v, convexify, push_band_pattern, Band2, BandSlots,
};
pub use crate::solver::settings::{KktSettings, SqpSettings};
use crate::solver::sqp::{RunOutcome, SqpCore, SqpModel, StageEval};
use crate::solver::stage_rows::{self, row, StageBounds, StageLayout, StageRows, StageShape, TractionPattern};
use crate::solver::warm_start::{correction_passes, end_pattern_held, end_pattern_start, shift_active_set};
use crate::sparse::Triplets;
use crate::terminal_cost::TerminalValue;

/// Where each variable and row lives.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Layout {
    n: usize,
    /// With gap slacks (the softened problem) or without (the hard one).
    soft: bool,
    /// With the jerk rows (2 a stage).
    jerk: bool,
    /// With the terminal row (the last row of all).
    terminal: bool,
    /// A battery-electric vehicle's regen rows (U's floor is its regen limit).
    regen: bool,
}

impl StageLayout for Layout {
    /// B_0 first; S, V, B a stage (and sl, su when soft).
    fn shape(self) -> StageShape {
        let rows = StageRows { jerk: self.jerk, slacks: self.soft, floor: false, regen: self.regen };
        StageShape { n: self.n, rows, lead: 1, width: 3 + 2 * usize::from(self.soft) }
    }
}

impl Layout {
    fn rows(self) -> usize {
        self.table_rows() + usize::from(self.terminal)
    }
    fn terminal_row(self) -> usize {
        debug_assert!(self.terminal);
        self.rows() - 1
    }
    /// The stage of each variable and of each row, for the stage-by-stage factorisation
    /// (`stage_kkt`): stage i's variables and rows in block i, V_n with the last stage, and
    /// the kinematic row from stage i to i + 1 in block i + 1, with the position it defines.
    fn stages(self) -> (Vec<usize>, Vec<usize>) {
        let mut var = vec![0; self.vars()];
        for i in 1..self.n {
            for k in 0..self.shape().width {
                var[self.base(i) + k] = i;
            }
        }
        var[self.v(self.n)] = self.n - 1;
        let mut row = vec![0; self.rows()];
        for (i, r) in row.iter_mut().enumerate().take(self.eq_rows()) {
            *r = i + 1;
        }
        for i in 1..self.n {
            for k in 0..self.stage_rows().count() {
                row[self.row(i, k)] = i;
            }
        }
        if self.terminal {
            row[self.terminal_row()] = self.n - 1;
        }
        (var, row)
    }

    /// The layout of a problem's softened or hard form.
    fn of(p: &HorizonProblem, soft: bool) -> Self {
        Layout {
            n: p.stages(),
            soft,
            jerk: p.jerk_max.is_some(),
            terminal: p.terminal.is_some(),
            regen: p.vehicle.electric.is_some(),
        }
    }
}

/// The horizon problem as the SQP loop sees it: layout, stage evaluations, Hessian band.
struct HorizonModel {
    lay: Layout,
    band_slots: BandSlots,
    /// A slots of the traction rows' d U_i / d V_i, i in 1..n, and of the regen power rows.
    traction: TractionPattern,
    /// A slots of the terminal row's V_{N-1} and V_N entries.
    terminal_slots: (usize, usize),
    band: Band2,
    stages: Vec<StageEval>,
    stages_trial: Vec<StageEval>,
    /// The terminal cost at the iterate and at the trial point (zero without one).
    end_cost: TerminalValue,
    end_cost_trial: TerminalValue,
}

/// Everything kept from step to step for one horizon length.
struct Workspace {
    dt: f64,
    time_headway: f64,
    core: SqpCore,
    model: HorizonModel,
    /// Whether `core.active` is the active set of the plan that seeds the next (this workspace's).
    active_seeds: bool,
    /// Where the end-of-horizon pattern of the plan before the seeding one started
    /// (`eqp::end_pattern_start`), to tell whether that pattern moves with the horizon's end.
    last_end_pattern: Option<usize>,
    /// The same for the plan before that one.
    older_end_pattern: Option<usize>,
    /// Interior-point iterations of this workspace's last QP, however many plans ago (0
    /// before any): the Newton-first correction's pass budget (`warm_start::correction_passes`).
    last_qp_iterations: usize,
}

/// The previous plan, layout-free, to warm-start the next: V_1..=V_N, B_0..B_{N-1} and the
/// traction rows' multipliers (with regen, the power rows' too).
#[derive(Debug, Clone, Default)]
struct WarmStart {
    valid: bool,
    v: Vec<f64>,
    b: Vec<f64>,
    z_u_hi: Vec<f64>,
    z_u_lo: Vec<f64>,
    z_regen: Vec<f64>,
}

impl WarmStart {
    /// No previous plan, for `n` stages.
    fn cold(n: usize) -> Self {
        WarmStart {
            valid: false,
            v: vec![0.0; n + 1],
            b: vec![0.0; n],
            z_u_hi: vec![0.0; n],
            z_u_lo: vec![0.0; n],
            z_regen: vec![0.0; n],
        }
    }
}

/// The SQP planner.
///
/// Each plan is first solved without gap slacks (a smaller QP: 3 variables and 10 rows a
/// stage instead of 5 and 12); only when that problem is infeasible is it solved again with
/// the band softened under the exact L1 penalty.
pub struct SqpPlanner {
    settings: SqpSettings,
    hard: Option<Workspace>,
    soft: Option<Workspace>,
    warm: WarmStart,
    /// The previous plan needed the softened band (its workspace holds the seeding active set).
    softened: bool,
    interrupt: crate::Interrupt,
}

impl SqpPlanner {
    /// An SQP planner with `settings`. The solver is set up at the first plan, and again
    /// when the number of stages or the problem's rows (jerk, terminal) change.
    ///
    /// Errors: [`crate::EcoError::InvalidParameter`] if the settings are out of range
    /// ([`SqpSettings::validate`]).
    pub fn new(settings: SqpSettings) -> Result<Self> {
        settings.validate()?;
        Ok(SqpPlanner {
            settings,
            hard: None,
            soft: None,
            warm: WarmStart::default(),
            softened: false,
            interrupt: crate::Interrupt::never(),
        })
    }

    /// The planner's settings.
    pub fn settings(&self) -> &SqpSettings {
        &self.settings
    }
}

impl Planner for SqpPlanner {
    fn name(&self) -> &str {
        "sqp"
    }

    fn plan(&mut self, p: &HorizonProblem, out: &mut Plan) -> Result<()> {
        p.validate()?;
        let n = p.stages();
        let stale = match &self.hard {
            Some(w) => w.model.lay != Layout::of(p, false) || w.dt != p.dt || w.time_headway != p.band.time_headway,
            None => true,
        };
        if stale {
            let mut hard = Workspace::new(p, &self.settings, false)?;
            hard.core.set_interrupt(&self.interrupt);
            self.hard = Some(hard);
            self.soft = None;
            self.warm = WarmStart::cold(n);
        }
        // After a plan that needed the softened band, the next one most likely does too:
        // proving the hard problem infeasible first would cost a QP (at N = 1000 about half
        // of a plan's time). The exact penalty gives the hard optimum whenever one exists,
        // so a softened solve that needs no slack is that optimum.
        let soft_first = self.softened && self.soft.as_ref().is_some_and(|w| w.active_seeds);
        let mut proof = None;
        if !soft_first {
            let hard = self.hard.as_mut().expect("workspace built above");
            match hard.solve(p, out, &mut self.warm) {
                Outcome::Done => {
                    if let Some(soft) = self.soft.as_mut() {
                        soft.active_seeds = false;
                    }
                    self.softened = false;
                    return Ok(());
                }
                Outcome::Infeasible(run) => proof = Some(run),
            }
            hard.active_seeds = false;
        }
        if self.soft.is_none() {
            let mut soft = Workspace::new(p, &self.settings, true)?;
            soft.core.set_interrupt(&self.interrupt);
            self.soft = Some(soft);
        }
        let soft = self.soft.as_mut().expect("workspace built above");
        soft.solve(p, out, &mut self.warm);
        if let Some(run) = proof {
            // The plan's work includes the hard attempt that proved the band infeasible.
            out.iterations += run.iterations;
            out.qp_iterations += run.qp_iterations;
            out.qp_solves += run.qp_solves;
        }
        // (The hard workspace's active set stays unseeded: it was cleared when the band was
        // first proved infeasible, and only a hard solve sets it again.)
        self.softened = out.status == PlanStatus::InfeasibleSoftened;
        Ok(())
    }

    fn reset(&mut self) {
        self.warm.valid = false;
        self.softened = false;
    }

    fn set_interrupt(&mut self, interrupt: crate::Interrupt) {
        for w in [self.hard.as_mut(), self.soft.as_mut()].into_iter().flatten() {
            w.core.set_interrupt(&interrupt);
        }
        self.interrupt = interrupt;
    }
}

/// How a workspace's solve ended.
#[derive(Debug, Clone, Copy)]
enum Outcome {
    /// The plan is written (whatever its status).
    Done,
    /// The hard problem's QP is infeasible (the work it took): solve the softened problem.
    Infeasible(RunOutcome),
}

impl SqpModel for HorizonModel {
    type Problem = HorizonProblem;

    fn bounds(&self, p: &HorizonProblem, ub: &mut [f64]) {
        fill_bounds(self.lay, p, ub);
    }

    fn evaluate(&mut self, p: &HorizonProblem, x: &[f64], trial: bool) {
        let (out, end) = if trial {
            (&mut self.stages_trial, &mut self.end_cost_trial)
        } else {
            (&mut self.stages, &mut self.end_cost)
        };
        evaluate_stages(self.lay, p, x, out);
        *end = terminal_cost(self.lay, p, x);
    }

    fn objective(&self, p: &HorizonProblem, x: &[f64], trial: bool) -> f64 {
        let (stages, end) =
            if trial { (&self.stages_trial, self.end_cost_trial) } else { (&self.stages, self.end_cost) };
        objective(self.lay, p, x, stages) + end.value
    }

    fn constraints(&self, p: &HorizonProblem, x: &[f64], trial: bool, val: &mut [f64]) {
        constraint_values(self.lay, p, x, if trial { &self.stages_trial } else { &self.stages }, val);
    }

    fn gradient(&self, p: &HorizonProblem, _x: &[f64], g: &mut [f64]) {
        gradient(self.lay, p, &self.stages, g);
        add_terminal_cost_gradient(self.lay, p.dt, self.end_cost, g);
    }

    /// The U rows' d U_i / d V_i = -1/dt + 2 k1 V_i at the current iterate (and the regen
    /// rows', `stage_rows::write_traction_jacobian`), and the terminal row's d/dV_{N-1} =
    /// D_V - D_A / dt and d/dV_N = D_A / dt.
    fn jacobian(&self, p: &HorizonProblem, a: &mut CscMatrix<f64>) {
        stage_rows::write_traction_jacobian(&self.traction, &self.stages, p.dt, p.vehicle.k1, |_| 0.0, a);
        if self.lay.terminal {
            let e = self.stages[self.lay.n - 1];
            let d = p.stopping_distance(e.v, e.a);
            let inv = 1.0 / p.dt;
            let (sv, sn) = self.terminal_slots;
            a.nzval[sv] = d.d_v - d.d_a * inv;
            a.nzval[sn] = d.d_a * inv;
        }
    }

    /// The Hessian of the Lagrangian in (V, B), written into P: for a QP convexified where
    /// needed (along active-bound directions), for a Newton step exact.
    fn hessian(&mut self, p: &HorizonProblem, z: &[f64], pm: &mut CscMatrix<f64>, newton: bool) {
        let lay = self.lay;
        let w = p.weights;
        let k1 = p.vehicle.k1;
        let zu = |i: usize| stage_rows::traction_multiplier(lay, z, i);
        add_band_hessian(&mut self.band, &self.stages, p.dt, k1, |i| p.tracking_weight(i), w.w2, |_| w.w3, zu);
        if lay.regen {
            for i in 1..lay.n {
                let [vv, vn, vb] = stage_rows::regen_hessian(lay, &self.stages[i], p.dt, k1, z, i);
                let v = band_v(i);
                self.band.add(v, v, vv);
                self.band.add(v, band_v(i + 1), vn);
                self.band.add(v, band_b(i), vb);
            }
        }
        if lay.terminal {
            // z_T times D's Hessian in (V_{N-1}, V_N), A_{N-1} = (V_N - V_{N-1}) / dt.
            let n = lay.n;
            let zt = z[lay.terminal_row()];
            let e = self.stages[n - 1];
            let d = p.stopping_distance(e.v, e.a);
            let inv = 1.0 / p.dt;
            let (vi, vn) = (band_v(n - 1), band_v(n));
            self.band.add(vi, vi, zt * (d.d_vv - 2.0 * d.d_va * inv + d.d_aa * inv * inv));
            self.band.add(vi, vn, zt * (d.d_va * inv - d.d_aa * inv * inv));
            self.band.add(vn, vn, zt * d.d_aa * inv * inv);
        }
        // The terminal cost is linear in s_N and reads v_N = V_N: its one Hessian entry.
        self.band.add(band_v(lay.n), band_v(lay.n), self.end_cost.d_vv);
        // A Newton step on an active set takes the exact Hessian: convexifying it, even only
        // along the pinned traction rows, leaves the step but not the multipliers exact (the
        // fuel's F_vu term moves into the U row's multiplier), so the next KKT check would fail
        // and cost a second step on most plans. A step whose factorisation or KKT residual
        // is off is refused as any other (`solver::sqp`).
        if !newton && !self.band.is_positive_definite() {
            convexify(&mut self.band, &self.stages, p.dt, k1, w.w1, |_| w.w3, false);
        }
        self.band.write(&self.band_slots, pm);
    }

    fn accept_trial(&mut self) {
        std::mem::swap(&mut self.stages, &mut self.stages_trial);
        std::mem::swap(&mut self.end_cost, &mut self.end_cost_trial);
    }

    fn clean_point(&self, p: &HorizonProblem, x: &mut [f64]) {
        clean_slacks(self.lay, p, x);
    }

    fn clean_multipliers(&self, p: &HorizonProblem, z: &mut [f64]) {
        clean_slack_multipliers(self.lay, p, z);
    }

    fn scales_stationarity(&self, col: usize) -> bool {
        !is_slack(self.lay, col)
    }
}

impl Workspace {
    fn new(p: &HorizonProblem, settings: &SqpSettings, soft: bool) -> Result<Self> {
        let n = p.stages();
        let lay = Layout::of(p, soft);
        let nv = lay.vars();
        let nr = lay.rows();
        let (dt, th) = (p.dt, p.band.time_headway);

        // Hessian pattern: the (V, B) band, and explicit zero diagonals elsewhere.
        let m = 2 * n;
        let mut band_var = vec![0usize; m];
        band_var[0] = lay.b(0);
        for i in 1..n {
            band_var[band_v(i)] = lay.v(i);
            band_var[band_b(i)] = lay.b(i);
        }
        band_var[band_v(n)] = lay.v(n);
        let mut pt = Triplets::new(nv, nv);
        let handles = push_band_pattern(&mut pt, m, |k| band_var[k]);
        for i in 1..n {
            pt.push(lay.s(i), lay.s(i), 0.0);
            if soft {
                pt.push(lay.sl(i), lay.sl(i), 0.0);
                pt.push(lay.su(i), lay.su(i), 0.0);
            }
        }
        let (pm, pslot) = pt.to_csc();
        let band_slots = band_slots(&handles, &pslot);

        // Constraint Jacobian pattern (values for the constant parts; U rows' dU/dV_i later).
        let mut at = Triplets::new(nr, nv);
        let traction = stage_rows::push_pattern(lay, dt, th, false, &mut at);
        let mut terminal_handles = (0, 0);
        if lay.terminal {
            let (r, last) = (lay.terminal_row(), n - 1);
            at.push(r, lay.s(last), 1.0);
            terminal_handles = (at.push(r, lay.v(last), 0.0), at.push(r, lay.v(n), 0.0));
            if soft {
                at.push(r, lay.sl(last), -1.0);
            }
        }
        let (am, aslot) = at.to_csc();
        let traction = stage_rows::traction_slots(&traction, &aslot);
        let terminal_slots = (aslot[terminal_handles.0], aslot[terminal_handles.1]);

        let mut p0 = pm.clone();
        for k in 0..m {
            if let Some(s) = band_slots[k][0] {
                p0.nzval[s] = 1.0;
            }
        }
        // The Newton steps' KKT systems factored stage by stage (`stage_kkt`): exact, where
        // the regularised sparse LDL^T needed 1-2 refinement steps a solve at N = 1000.
        let (var_stage, row_stage) = lay.stages();
        let core = SqpCore::new(pm, &p0, am, lay.eq_rows(), settings, Some((&var_stage, &row_stage)))?;
        let mut band = Band2::default();
        band.resize(m);
        Ok(Workspace {
            dt,
            time_headway: th,
            core,
            model: HorizonModel {
                lay,
                band_slots,
                traction,
                terminal_slots,
                band,
                stages: vec![StageEval::default(); n],
                stages_trial: vec![StageEval::default(); n],
                end_cost: TerminalValue::default(),
                end_cost_trial: TerminalValue::default(),
            },
            active_seeds: false,
            last_end_pattern: None,
            older_end_pattern: None,
            last_qp_iterations: 0,
        })
    }

    /// Initial iterate: the previous plan shifted one stage, else constant speed.
    /// With `multipliers_shifted`, `core.z` already holds the previous plan's multipliers
    /// shifted (`shift_active`) and is kept.
    fn initialise(&mut self, p: &HorizonProblem, warm: &WarmStart, split: usize, multipliers_shifted: bool) {
        let lay = self.model.lay;
        let n = lay.n;
        let (x, z) = (&mut self.core.iterate.x, &mut self.core.iterate.z);
        if warm.valid {
            // Shifted one stage, the way the active set is (eqp::shift_active_set): the stages
            // from `split - 1` on keep their own rows, so they keep their own accelerations and
            // brakes, and their speeds move by stage split - 1's speed change. Taking the last
            // stage's speed from the old V_N instead put it off its own rows where it holds
            // v_max (the truck at N = 1000), and every such plan took a chord step.
            let c = split.clamp(2, n);
            for i in 1..c {
                x[lay.v(i)] = warm.v[i + 1];
            }
            let offset = warm.v[c] - warm.v[c - 1];
            for i in c..=n {
                x[lay.v(i)] = warm.v[i] + offset;
            }
            for i in 0..n {
                x[lay.b(i)] = warm.b[if i + 1 < c { i + 1 } else { i }];
            }
            if !multipliers_shifted {
                z.iter_mut().for_each(|z| *z = 0.0);
                for i in 1..n {
                    let from = if i + 1 < c { i + 1 } else { i };
                    z[lay.row(i, row::U_HI)] = warm.z_u_hi[from];
                    z[lay.row(i, row::U_LO)] = warm.z_u_lo[from];
                    if lay.regen {
                        z[lay.row(i, lay.stage_rows().regen())] = warm.z_regen[from];
                    }
                }
            }
        } else {
            let v = p.v0.min(p.vehicle.v_max);
            for i in 1..=n {
                x[lay.v(i)] = v;
            }
            for i in 0..n {
                x[lay.b(i)] = 0.0;
            }
            z.iter_mut().for_each(|z| *z = 0.0);
        }
        // Positions from the kinematics, so the equalities hold exactly; slacks exact.
        let mut s = p.s0;
        let mut v = p.v0;
        for i in 1..n {
            let vi = x[lay.v(i)];
            s += 0.5 * p.dt * (v + vi);
            x[lay.s(i)] = s;
            v = vi;
        }
        clean_slacks(lay, p, x);
    }

    fn solve(&mut self, p: &HorizonProblem, out: &mut Plan, warm: &mut WarmStart) -> Outcome {
        let st = *self.core.settings();
        let lay = self.model.lay;
        let n = lay.n;
        // From the previous plan's active set, shifted one stage, Newton steps alone often
        // reach the tolerance: no QP at all.
        let newton_first = st.active_set_newton && warm.valid && self.active_seeds;
        let end = if newton_first { self.end_anchored_stage() } else { None };
        if !newton_first {
            self.last_end_pattern = None;
            self.older_end_pattern = None;
        }
        // Stages before `split - 1` move one stage earlier, the others keep their own.
        let split = end.unwrap_or(n - 1);
        if newton_first {
            self.shift_active(split);
        }
        self.initialise(p, warm, split, newton_first);
        let passes = newton_first.then(|| correction_passes(st.kkt.active_set_passes, self.last_qp_iterations));
        let run = self.core.run(&mut self.model, p, passes, !lay.soft);
        if let Some(k) = run.last_qp_iterations {
            self.last_qp_iterations = k;
        }
        if self.core.trace {
            let problem = if lay.soft { "softened" } else { "hard" };
            eprintln!("plan ({problem} band, Newton first: {newton_first}): {run:?}");
            eprintln!("  active rows by stage: {}", self.pattern_summary());
        }
        if run.infeasible {
            return Outcome::Infeasible(run);
        }
        let mut status = run.status;

        // Output.
        let (x, z) = (&self.core.iterate.x, &self.core.iterate.z);
        out.resize(n);
        out.iterations = run.iterations;
        out.qp_iterations = run.qp_iterations;
        out.qp_solves = run.qp_solves;
        out.kkt_residual = run.kkt;
        for i in 0..n {
            let e = self.model.stages[i];
            out.s[i] = if i == 0 { p.s0 } else { x[lay.s(i)] };
            out.v[i] = e.v;
            out.a[i] = e.a;
            // An EV's traction goes negative in regen (down to its limit).
            out.u[i] = if lay.regen { e.u } else { e.u.max(0.0) };
            out.b[i] = e.b.max(0.0);
        }
        out.measure(p);
        if !out.a.iter().chain(&out.v).chain(&out.s).all(|x| x.is_finite()) {
            status = PlanStatus::Failed;
        }
        if status == PlanStatus::Converged && !out.keeps_the_band(st.violation_tolerance) {
            status = PlanStatus::InfeasibleSoftened;
        }
        out.status = status;
        // A failed plan must not seed the next step.
        warm.valid = status.is_usable();
        self.active_seeds = warm.valid;
        if warm.valid {
            for i in 1..=n {
                warm.v[i] = x[lay.v(i)];
            }
            for i in 0..n {
                warm.b[i] = x[lay.b(i)];
            }
            for i in 1..n {
                warm.z_u_hi[i] = z[lay.row(i, row::U_HI)];
                warm.z_u_lo[i] = z[lay.row(i, row::U_LO)];
                if lay.regen {
                    warm.z_regen[i] = z[lay.row(i, lay.stage_rows().regen())];
                }
            }
        }
        Outcome::Done
    }

    /// The active set of the previous plan, the stages before `split - 1` moved one stage
    /// earlier and stage `split - 1` repeated (as the warm start does with the variables);
    /// stage 0 takes stage 1's bound rows. Its multipliers move with it (the kinematic rows'
    /// set from the positions' stationarity), for the first Newton step to solve for their
    /// change: solved for whole, the softened tail's (5e5 at N = 1000) left its first solve
    /// 0.19 off, and from the shifted ones 4e-4.
    fn shift_active(&mut self, split: usize) {
        let lay = self.model.lay;
        // Stage 0's rows are A, B, U bounds (and the jerk rows, the regen power row) in the
        // order of stage 1's.
        let sr = lay.stage_rows();
        let mut from = [row::A_HI, row::A_LO, row::B_HI, row::B_LO, row::U_HI, row::U_LO, 0, 0, 0];
        let mut k = 6;
        if lay.jerk {
            from[6..8].copy_from_slice(&[row::JERK_HI, row::JERK_LO]);
            k = 8;
        }
        if lay.regen {
            from[k] = sr.regen();
            k += 1;
        }
        debug_assert_eq!(k, sr.count0());
        let stage0_from = &from[..k];
        let (rows, row_of, row0) = (lay.stage_rows().count(), |i, k| lay.row(i, k), |j| lay.row0(j));
        shift_active_set(&mut self.core.active, lay.n, rows, row_of, row0, stage0_from, split);
        shift_active_set(&mut self.core.iterate.z, lay.n, rows, row_of, row0, stage0_from, split);
        position_multipliers(lay, &mut self.core.iterate.z);
    }

    /// The stage from which the seeding plan's end-of-horizon pattern (the coasting tail, say)
    /// is anchored to the horizon's end, if it is (`eqp::end_pattern_held`); otherwise it is
    /// anchored in time like the rest (None). The truck at 12 s on HWFET, N = 200: the plans
    /// coast over their last 72 stages, every plan; shifted with the rest, the coast's first
    /// row had to leave again in every plan.
    fn end_anchored_stage(&mut self) -> Option<usize> {
        let lay = self.model.lay;
        let start = end_pattern_start(&self.core.active, lay.n, lay.stage_rows().count(), |i, k| lay.row(i, k));
        let held = end_pattern_held(self.older_end_pattern, self.last_end_pattern, start);
        self.older_end_pattern = self.last_end_pattern;
        self.last_end_pattern = Some(start);
        (held && start > 2).then_some(start)
    }

    /// The active rows stage by stage, run-length coded (trace): "Bx126 BUx72 GBUx1" is 126
    /// stages with B >= 0 active, 72 with B >= 0 and U >= 0, then one with the gap's upper
    /// bound too. Letters: g/G gap lower/upper, v/V speed upper/lower, a/A acceleration,
    /// b/B brake upper/lower, u/U traction upper/lower (an EV's lower: the regen torque
    /// limit), j/J jerk upper/lower, l/h the gap slacks at zero, p the regen power limit.
    fn pattern_summary(&self) -> String {
        let lay = self.model.lay;
        let letters = [
            if lay.jerk { "gGvVaAbBuUjJ" } else { "gGvVaAbBuU" },
            if lay.soft { "lh" } else { "" },
            if lay.regen { "p" } else { "" },
        ]
        .concat();
        let letters = letters.as_bytes();
        let stage = |i: usize| -> String {
            let p: String = (0..lay.stage_rows().count())
                .filter(|&k| self.core.active[lay.row(i, k)])
                .map(|k| letters[k] as char)
                .collect();
            if p.is_empty() {
                "-".into()
            } else {
                p
            }
        };
        let mut runs: Vec<(String, usize)> = Vec::new();
        for i in 1..lay.n {
            let p = stage(i);
            match runs.last_mut() {
                Some((last, count)) if *last == p => *count += 1,
                _ => runs.push((p, 1)),
            }
        }
        runs.iter().map(|(p, c)| format!("{p}x{c}")).collect::<Vec<_>>().join(" ")
    }
}

/// The kinematic rows' multipliers that leave the positions stationary given the gap rows':
/// a position has no cost, so the multiplier of the row into stage i is the sum of the gap
/// rows' from stage i on (upper minus lower).
fn position_multipliers(lay: Layout, z: &mut [f64]) {
    // The terminal row reads S_{N-1} as the gap's lower side does.
    let mut y = if lay.terminal { -z[lay.terminal_row()] } else { 0.0 };
    for i in (1..lay.n).rev() {
        y += z[lay.row(i, row::GAP_HI)] - z[lay.row(i, row::GAP_LO)];
        z[i - 1] = y;
    }
}

fn is_slack(lay: Layout, col: usize) -> bool {
    lay.soft && col >= 1 && col < lay.v(lay.n) && (col - 1) % 5 >= 3
}

/// Slacks at their least values given S and V: the gap rows (and the terminal row, which
/// shares the last stage's sl) hold with equality or slack.
fn clean_slacks(lay: Layout, p: &HorizonProblem, x: &mut [f64]) {
    if !lay.soft {
        return;
    }
    for i in 1..lay.n {
        let term = p.gap_term(i, x[lay.s(i)], x[lay.v(i)]);
        x[lay.sl(i)] = p.band.below(term);
        x[lay.su(i)] = p.band.above(term);
    }
    if lay.terminal {
        let last = lay.n - 1;
        let a = (x[lay.v(lay.n)] - x[lay.v(last)]) / p.dt;
        let short = p.terminal_shortfall(x[lay.s(last)], x[lay.v(last)], a);
        x[lay.sl(last)] = x[lay.sl(last)].max(short);
    }
}

/// Multipliers of the slack bounds consistent with the penalty (slack stationarity exact).
fn clean_slack_multipliers(lay: Layout, p: &HorizonProblem, z: &mut [f64]) {
    if !lay.soft {
        return;
    }
    let terminal = lay.terminal.then(|| lay.terminal_row());
    stage_rows::clean_band_multipliers(lay, p.band.penalties(), terminal, z);
}

fn evaluate_stages(lay: Layout, p: &HorizonProblem, x: &[f64], out: &mut [StageEval]) {
    for i in 0..lay.n {
        let v = if i == 0 { p.v0 } else { x[lay.v(i)] };
        let v_next = x[lay.v(i + 1)];
        let b = x[lay.b(i)];
        let a = (v_next - v) / p.dt;
        let u = a + b + p.vehicle.resistance(v, p.grade[i]);
        out[i] = StageEval::at(&p.vehicle, v, a, b, u);
    }
}

fn objective(lay: Layout, p: &HorizonProblem, x: &[f64], e: &[StageEval]) -> f64 {
    let w = p.weights;
    let mut f = 0.0;
    for i in 0..lay.n {
        let s = e[i];
        let dv = s.v - p.leader_v[i];
        f += p.tracking_weight(i) * dv * dv + w.w2 * (s.a * s.a + s.b * s.b) + w.w3 * s.energy.f;
        if i > 0 && lay.soft {
            f += stage_rows::band_penalty(lay, p.band.penalties(), x, i);
        }
    }
    f
}

fn gradient(lay: Layout, p: &HorizonProblem, e: &[StageEval], g: &mut [f64]) {
    let w = p.weights;
    let dt = p.dt;
    let k1 = p.vehicle.k1;
    g.iter_mut().for_each(|x| *x = 0.0);
    for i in 0..lay.n {
        let s = e[i];
        g[lay.v(i + 1)] += 2.0 * w.w2 * s.a / dt + w.w3 * s.energy.f_u / dt;
        g[lay.b(i)] += 2.0 * w.w2 * s.b + w.w3 * s.energy.f_u;
        if i > 0 {
            let pdu = -1.0 / dt + 2.0 * k1 * s.v;
            g[lay.v(i)] += 2.0 * p.tracking_weight(i) * (s.v - p.leader_v[i]) - 2.0 * w.w2 * s.a / dt
                + w.w3 * (s.energy.f_v + s.energy.f_u * pdu);
        }
    }
    if lay.soft {
        stage_rows::band_penalty_gradient(lay, p.band.penalties(), g);
    }
}

/// The terminal cost at the end state of iterate `x`: v_N = V_N, and with the trapezoidal
/// kinematics s_N = S_{N-1} + (V_{N-1} + V_N) dt / 2 (zero without a terminal cost).
fn terminal_cost(lay: Layout, p: &HorizonProblem, x: &[f64]) -> TerminalValue {
    let Some(cost) = &p.terminal_cost else {
        return TerminalValue::default();
    };
    let (last, v_end) = (lay.n - 1, x[lay.v(lay.n)]);
    let s_end = x[lay.s(last)] + 0.5 * p.dt * (x[lay.v(last)] + v_end);
    cost.evaluate(p, s_end, v_end)
}

/// The terminal cost's gradient through s_N and v_N (see [`terminal_cost`]).
fn add_terminal_cost_gradient(lay: Layout, dt: f64, t: TerminalValue, g: &mut [f64]) {
    let last = lay.n - 1;
    g[lay.s(last)] += t.d_s;
    g[lay.v(last)] += 0.5 * dt * t.d_s;
    g[lay.v(lay.n)] += 0.5 * dt * t.d_s + t.d_v;
}

/// The bounds of the table's rows ([`stage_rows::fill_bounds`]) and of the terminal row. The
/// jerk rows hold A_i - A_{i-1} within the problem's steps, and at stage 0 A_0 itself within
/// a_prev less and plus them.
fn fill_bounds(lay: Layout, p: &HorizonProblem, ub: &mut [f64]) {
    let (down, up) = p.jerk_steps().unwrap_or((0.0, 0.0));
    let stage = |i: usize| StageBounds {
        accel: p.accel_bounds(i),
        jerk: if i == 0 { (down - p.a_prev, p.a_prev + up) } else { (down, up) },
    };
    stage_rows::fill_bounds(lay, &p.band, &p.vehicle, &p.leader_s, stage, ub);
    if let Some(bound) = p.terminal_bound() {
        ub[lay.terminal_row()] = bound;
    }
}

fn constraint_values(lay: Layout, p: &HorizonProblem, x: &[f64], e: &[StageEval], val: &mut [f64]) {
    let n = lay.n;
    stage_rows::row_values(lay, p.dt, p.band.time_headway, (p.s0, p.v0), 0.0, x, e, val);
    if lay.terminal {
        let last = n - 1;
        let e = e[last];
        let sl = if lay.soft { x[lay.sl(last)] } else { 0.0 };
        val[lay.terminal_row()] = x[lay.s(last)] + p.stopping_distance(e.v, e.a).d - sl;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::sqp::derivative_check;
    use crate::*;

    #[test]
    fn the_kinematic_multipliers_follow_from_the_gap_rows() {
        // The warm start sets the kinematic rows' multipliers from the positions'
        // stationarity; at every converged plan they must agree with the solved ones. A
        // leader pulling away (26 -> 40 m/s, the ego's limit is 27): hard plans first, then
        // softened ones whose kinematic multipliers carry the accumulated penalties.
        let cycle = Cycle::new("pulling away", vec![0.0, 10.0, 17.0, 30.0], vec![26.0, 26.0, 40.0, 40.0]).unwrap();
        let cfg = SimConfig {
            window: Some((0.0, 30.0)),
            record_problems_every: 1,
            controller: settings::preset("sqp").unwrap(),
            ..Default::default()
        };
        let mut recorder = SqpPlanner::new(SqpSettings::default()).unwrap();
        let problems = simulate(&Vehicle::truck(), &Road::flat(), &cycle, &cfg, &mut recorder).unwrap().problems;
        let mut planner = SqpPlanner::new(SqpSettings::default()).unwrap();
        let mut out = Plan::default();
        let mut checked = [0, 0];
        for (k, p) in problems.iter().enumerate() {
            planner.plan(p, &mut out).unwrap();
            let soft = out.status == PlanStatus::InfeasibleSoftened;
            assert!(soft || out.status == PlanStatus::Converged, "step {k}: {:?}", out.status);
            let w = if soft { planner.soft.as_ref() } else { planner.hard.as_ref() }.unwrap();
            let (lay, z) = (w.model.lay, &w.core.iterate.z);
            let mut from_gaps = z.clone();
            from_gaps[..lay.eq_rows()].iter_mut().for_each(|y| *y = 0.0);
            position_multipliers(lay, &mut from_gaps);
            let scale = 1.0 + z.iter().fold(0.0f64, |m, y| m.max(y.abs()));
            for r in 0..lay.eq_rows() {
                let diff = (from_gaps[r] - z[r]).abs();
                assert!(diff <= 1e-6 * scale, "step {k}, row {r}: {} from the gaps, {} solved", from_gaps[r], z[r]);
            }
            checked[usize::from(soft)] += 1;
        }
        assert!(checked[0] > 0 && checked[1] > 0, "hard and softened plans checked: {checked:?}");
    }

    /// A deterministic stream of uniform numbers in [0, 1) (a 64-bit LCG), for random states.
    fn uniform(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The horizon model's gradient, Jacobian and exact Hessian against central differences at
    /// `p`'s converged plan (hard or softened layout) moved by a random step, with random
    /// multipliers (inequalities >= 0; the terminal row's 0 unless `terminal`); returns the
    /// workspace at the converged plan.
    fn check_model_derivatives(
        p: &HorizonProblem,
        soft: bool,
        terminal: bool,
        seed: &mut u64,
        what: &str,
    ) -> Workspace {
        let st = SqpSettings::default();
        let mut w = Workspace::new(p, &st, soft).unwrap();
        let mut out = Plan::default();
        let mut warm = WarmStart::cold(p.stages());
        w.solve(p, &mut out, &mut warm);
        let lay = w.model.lay;
        let mut x = w.core.iterate.x.clone();
        for v in x.iter_mut() {
            *v += 0.2 * (uniform(seed) - 0.5);
        }
        let mut z: Vec<f64> = (0..w.core.iterate.z.len())
            .map(|r| if r < lay.eq_rows() { 20.0 * (uniform(seed) - 0.5) } else { 10.0 * uniform(seed) })
            .collect();
        if lay.terminal && !terminal {
            z[lay.terminal_row()] = 0.0;
        }
        let (plan, active) = (w.core.iterate.clone(), w.core.active.clone());
        let (eg, ej, eh) = derivative_check::errors(&mut w.model, p, &mut w.core, &x, &z, 1e-5);
        assert!(eg < 1e-6, "{what}: gradient off by {eg:.2e}");
        assert!(ej < 1e-6, "{what}: Jacobian off by {ej:.2e}");
        assert!(eh < 1e-5, "{what}: Hessian off by {eh:.2e}");
        // Back to the plan, for the caller to read.
        (w.core.iterate, w.core.active) = (plan, active);
        w.model.evaluate(p, &w.core.iterate.x, false);
        w
    }

    #[test]
    fn the_model_derivatives_match_finite_differences() {
        // Recorded problems on the steep road (grade on every stage), the paper's problem and
        // the safe one (jerk rows, the terminal condition), truck and sedan, the hard and the
        // softened layouts, without and with each terminal cost and a forecast fade; at each, the
        // converged plan moved by a random step, with random multipliers (inequalities >= 0).
        let mut seed = 7u64;
        let mut checked = 0;
        for (vehicle, preset_name) in
            [(Vehicle::truck(), "paper-sqp"), (Vehicle::sedan(), "sqp"), (Vehicle::truck(), "sqp")]
        {
            let cfg = SimConfig {
                horizon: 2.0,
                window: Some((100.0, 112.0)),
                record_problems_every: 40,
                controller: settings::preset(preset_name).unwrap(),
                ..Default::default()
            };
            let mut planner = SqpPlanner::new(SqpSettings::default()).unwrap();
            let cycle = Cycle::standard("HWFET").unwrap();
            let run = simulate(&vehicle, &Road::steep(), &cycle, &cfg, &mut planner).unwrap();
            assert!(run.problems.len() >= 3);
            // Each terminal cost, the last with a forecast fade (stage-dependent tracking weights).
            let costs = [
                (None, None),
                (Some(TerminalCost::EnergyCredit { scale: 0.8 }), None),
                (Some(TerminalCost::EndSpeed { weight: 0.3 }), Some(0.7)),
            ];
            for (p, (cost, fade)) in run.problems.iter().flat_map(|p| costs.iter().map(move |c| (p, c))) {
                let p = &HorizonProblem { terminal_cost: *cost, tracking_fade: *fade, ..p.clone() };
                for soft in [false, true] {
                    let what = format!(
                        "{} {preset_name} soft {soft} at s0 {:.1}, {cost:?}, fade {fade:?}",
                        vehicle.name, p.s0
                    );
                    check_model_derivatives(p, soft, true, &mut seed, &what);
                    checked += 1;
                }
            }
        }
        assert!(checked >= 36, "{checked} states checked");
    }

    #[test]
    fn the_ev_model_derivatives_match_finite_differences() {
        // Battery-electric vehicles (battery power with its curvature in U, the regen rows),
        // without and with the energy credit (an EV's wheel-work value):
        // the bev-sedan on HWFET steep (grade on every stage) and the bev-van behind a leader
        // braking at 4 m/s^2 from 25 m/s to a stop on the steep road, so that the plans
        // regenerate at the power limit at speed and at the torque limit's fade near standstill.
        // The terminal row's multiplier is 0 here: its stopping distance is C1, not C2, where
        // the stop ends within the braking ramp, and the van's last plans straddle that (the
        // test above covers the row).
        let stop = Cycle::new("stop", vec![0.0, 10.0, 16.25, 30.0], vec![25.0, 25.0, 0.0, 0.0]).unwrap();
        let hwfet = Cycle::standard("HWFET").unwrap();
        let cases = [(Vehicle::bev_sedan(), &hwfet, (100.0, 112.0)), (Vehicle::bev_van(), &stop, (9.0, 22.0))];
        let mut seed = 11u64;
        let (mut checked, mut regen, mut torque_active, mut power_active, mut in_fade) = (0, 0, 0, 0, 0);
        for (vehicle, cycle, window) in cases {
            let cfg = SimConfig {
                horizon: 2.0,
                window: Some(window),
                record_problems_every: 20,
                // The `ev` preset's problem at w3 = 0.3 without a terminal cost, the closed loop
                // the tolerances were set on: its plans regenerate at both regen limits.
                controller: ControllerSettings {
                    weights: Weights { w3: 0.3, ..settings::EV_WEIGHTS },
                    terminal_cost: None,
                    ..settings::preset("ev").unwrap()
                },
                ..Default::default()
            };
            let mut planner = SqpPlanner::new(SqpSettings::default()).unwrap();
            let run = simulate(&vehicle, &Road::steep(), cycle, &cfg, &mut planner).unwrap();
            assert!(run.problems.len() >= 5);
            let costs = [None, Some(TerminalCost::EnergyCredit { scale: 1.0 })];
            for (p, cost) in run.problems.iter().flat_map(|p| costs.iter().map(move |c| (p, c))) {
                let p = &HorizonProblem { terminal_cost: *cost, ..p.clone() };
                for soft in [false, true] {
                    let what = format!("{} soft {soft} at s0 {:.1} v0 {:.2}, {cost:?}", vehicle.name, p.s0, p.v0);
                    let w = check_model_derivatives(p, soft, false, &mut seed, &what);
                    let lay = w.model.lay;
                    let sr = lay.stage_rows();
                    for i in 1..lay.n {
                        let e = w.model.stages[i];
                        regen += usize::from(e.u < -0.1);
                        in_fade += usize::from(e.r_t_vv != 0.0);
                        torque_active += usize::from(w.core.active[lay.row(i, row::U_LO)] && e.u < -0.1);
                        power_active += usize::from(w.core.active[lay.row(i, sr.regen())]);
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked >= 40, "{checked} states checked");
        let seen =
            format!("regen {regen}, torque row active {torque_active}, power row {power_active}, fade {in_fade}");
        assert!(regen > 0 && torque_active > 0 && power_active > 0 && in_fade > 0, "{seen}");
    }
}
