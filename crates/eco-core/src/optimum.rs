//! The clairvoyant optimum: one problem over the whole window, with the leader's exact
//! trajectory from the cycle, giving the least fuel any controller can use under the limits
//! of the closed loop. Solved by the planners' SQP (`solver/sqp.rs`), warm-started
//! from a feasible trajectory (by default the QP planner's closed loop on the same window).
//!
//! Steps k = 0..K-1 of dt, as in the closed loop (K = (te - ts) / dt): the state (S_k, V_k)
//! before each step, the apparent acceleration A_k = (V_{k+1} - V_k) / dt executed in it,
//! S_{k+1} = S_k + V_k dt + A_k dt^2 / 2 (written S_k + dt (V_k + V_{k+1}) / 2), and
//! U_k = A_k + B_k + R(V_k, theta(S_k)), the grade at the decision positions. Limits, all
//! as the closed loop executes them: the gap band at every state k = 1..K-1, 0 <= V <= v_max,
//! a_min <= A <= a_max, 0 <= U <= u_max, 0 <= B <= b_max, and the jerk limit
//! |A_k - A_{k-1}| <= jerk_max dt with A_{-1} = 0 (the closed loop starts from a_prev = 0).
//!
//! Objective `Fuel`: sum_k max(F(V_k, U_k), idle) dt, the closed loop's floored fuel
//! accounting, written smoothly as sum_k (F_k + r_k) dt with r_k >= idle - F_k, r_k >= 0 (r is
//! the floor's top-up; an epigraph r_k >= F_k would put a nonlinear row in every traction step,
//! and its curvature there made the merit line search cut every step to 1/8). `Mpc`: the
//! planners' own objective over the window.
//!
//! The gap band is softened as the planners soften it: slacks below d_min and above d_max
//! under the planners' exact L1 penalties (`GapBand::penalty_below`, `penalty_above`, per
//! metre and state), so that the hard optimum comes back whenever one exists and every window
//! has a bound, also where no trajectory can keep the band (a leader faster than v_max pulls
//! away beyond d_max). The slacks are reported (`band_below_m`, `band_above_m`).
//!
//! Where the optimum's model and the closed loop's differ:
//! - a closed loop may brake beyond the comfort limits in an emergency; runs that do are not
//!   held to the bound;
//! - the closed loop executes u = max(0, a + R): the optimum may hold U above that (B > 0 and
//!   U > 0 at once) only where the floor makes it free; the reported fuel is always recomputed
//!   from (S, V, A) with the closed loop's accounting (`metrics.rs`), so it is never above the
//!   objective;

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use serde::{Deserialize, Serialize};

use crate::cycle::{Cycle, LeaderTrace};
use crate::error::{EcoError, Result};
use crate::metrics::{LeaderMetrics, RunMetrics};
use nalgebra::{Matrix4, SymmetricEigen};

use crate::interrupt::Interrupt;
use crate::planner::{PlanStatus, QpPlanner, QpSettings, SqpSettings};
use crate::problem::{GapBand, VehicleModel, Weights};
use crate::road::Road;
use crate::simulate::{simulate_interruptible, SimConfig, Trajectory};
use crate::solver::sqp::{violation_inf, SqpCore, SqpModel, StageEval};
use crate::solver::stage_rows::{self, row, StageBounds, StageLayout, StageRows, StageShape, TractionPattern};
use crate::sparse::{ClarabelSettings, Triplets};
use crate::vehicle::Vehicle;

/// What the whole-window problem minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum OptimumObjective {
    /// The fuel of the closed loop's accounting: sum of max(F, idle) dt (an epigraph).
    #[default]
    Fuel,
    /// The planners' objective (w1, w2, w3 of the settings) summed over the window.
    Mpc,
}

impl OptimumObjective {
    /// The objective's name: `fuel` or `mpc`.
    pub fn as_str(self) -> &'static str {
        match self {
            OptimumObjective::Fuel => "fuel",
            OptimumObjective::Mpc => "mpc",
        }
    }
    /// The objective of a name, `fuel` or `mpc`.
    ///
    /// Errors: [`EcoError::UnknownName`] for any other name.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "fuel" => Ok(OptimumObjective::Fuel),
            "mpc" => Ok(OptimumObjective::Mpc),
            _ => Err(EcoError::UnknownName { kind: "objective", name: s.into(), known: "fuel, mpc".into() }),
        }
    }
}

/// Settings of the whole-window solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OptimumSettings {
    /// What the window problem minimises. Default [`OptimumObjective::Fuel`].
    pub objective: OptimumObjective,
    /// With the fuel objective: a weight on sum (A_k^2 + B_k^2) (ml per (m/s^2)^2). Default
    /// 1e-2. The pure fuel problem is flat along the accelerations (F is affine in u, so in
    /// the discretisation its curvature there is about -c1 dt^2, i.e. slightly concave): the
    /// SQP then crawls (200 QPs to KKT 4e-3 on 60 s of HWFET). With 1e-2 it converges in 8
    /// iterations, and the fuel it finds is 0.06 % above the unregularised SQP's best after 200
    /// iterations; the term's value at the optimum is reported (`regularisation_ml`).
    pub regularisation: f64,
    /// The SQP (the planners' settings; here: up to 200 iterations, Clarabel at 1e-9).
    pub sqp: SqpSettings,
}

impl Default for OptimumSettings {
    fn default() -> Self {
        OptimumSettings {
            objective: OptimumObjective::Fuel,
            regularisation: 1e-2,
            sqp: SqpSettings {
                max_iterations: 200,
                clarabel: ClarabelSettings {
                    tolerance: 1e-9,
                    iterative_refinement: false,
                    max_iter: 200,
                    ..ClarabelSettings::default()
                },
                // Newton steps to round-off: the optimum's fuel is checked against its
                // objective to 1e-6 ml.
                chord_steps: false,
                linear_solve_accuracy: 0.0,
                // The bound runs to its tolerance or its iteration limit, never stopped early.
                stall_iterations: 0,
                ..SqpSettings::default()
            },
        }
    }
}

/// How the whole-window solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum OptimumStatus {
    /// KKT residual at most the tolerance.
    Converged,
    /// Iteration limit or a stalled line search; the result is the last iterate.
    MaxIterations,
    /// A QP of the SQP was infeasible: no trajectory keeps the limits from this iterate.
    Infeasible,
    /// The QP solver failed.
    Failed,
    /// The caller's stop request ended the solve; the result is the last accepted iterate
    /// (it keeps the limits to the reported `max_violation`, but is no bound).
    Interrupted,
}

impl OptimumStatus {
    /// The status's name as results record it: `converged`, `max_iterations`, `infeasible`,
    /// `failed` or `interrupted`.
    pub fn as_str(self) -> &'static str {
        match self {
            OptimumStatus::Converged => "converged",
            OptimumStatus::MaxIterations => "max_iterations",
            OptimumStatus::Infeasible => "infeasible",
            OptimumStatus::Failed => "failed",
            OptimumStatus::Interrupted => "interrupted",
        }
    }
}

/// The whole-window problem's data (what an independent solver needs to build it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowProblem {
    /// Step length (s).
    pub dt: f64,
    /// Cycle time of each state k = 0..K-1 (s).
    pub time: Vec<f64>,
    /// Start position (m), d_init behind the leader.
    pub s0: f64,
    /// Start speed (m/s).
    pub v0: f64,
    /// The apparent acceleration before the first step (m/s^2); 0, as the closed loop starts.
    pub a_prev: f64,
    /// The leader's position at each state k = 0..K-1 (m), exact from the cycle.
    pub leader_s: Vec<f64>,
    /// The leader's speed at each state (m/s).
    pub leader_v: Vec<f64>,
    /// The gap band at every state k = 1..K-1, softened under its penalties (the planners').
    pub band: GapBand,
    /// Apparent-acceleration floor (m/s^2).
    pub a_min: f64,
    /// Apparent-acceleration ceiling (m/s^2).
    pub a_max: f64,
    /// Jerk limit |A_k - A_{k-1}| <= jerk_max dt (m/s^3).
    pub jerk_max: f64,
    /// The planners' weights (used by the `Mpc` objective).
    pub weights: Weights,
    /// The vehicle's model numbers.
    pub vehicle: VehicleModel,
    /// The road's grade profile, evaluated at the decision positions S_k.
    pub road: Road,
    /// What is minimised.
    pub objective: OptimumObjective,
    /// With the fuel objective, the weight of sum (A_k^2 + B_k^2) added to it (ml per
    /// (m/s^2)^2); see [`OptimumSettings::regularisation`].
    pub regularisation: f64,
}

impl WindowProblem {
    /// Number of steps K.
    pub fn steps(&self) -> usize {
        self.leader_s.len()
    }

    /// The problem of a window of `cycle` with the closed loop's conventions of `config`
    /// (dt, window, d_init, comfort limits, band, weights) and the objective and regularisation
    /// of `settings`, and the grid index of its start.
    pub fn new(
        vehicle: &Vehicle,
        road: &Road,
        cycle: &Cycle,
        config: &SimConfig,
        settings: &OptimumSettings,
    ) -> Result<(Self, LeaderTrace, usize)> {
        let (objective, regularisation) = (settings.objective, settings.regularisation);
        crate::error::non_negative("regularisation", regularisation)?;
        settings.sqp.validate()?;
        vehicle.validate()?;
        if vehicle.electric.is_some() {
            // Its model has the fuel polynomial and the idle floor, not the battery power and
            // the regen rows of the horizon problem.
            return Err(EcoError::param(
                "vehicle",
                "the whole-window optimum plans combustion vehicles only, not battery-electric ones",
            ));
        }
        config.validate()?;
        let dt = config.dt;
        let leader = LeaderTrace::from_cycle(cycle, dt)?;
        let (_, _, i0, steps) = leader.window(cycle, config.window, 3)?;
        if steps > crate::limits::MAX_WINDOW_STEPS {
            return Err(EcoError::param(
                "window",
                format!(
                    "the optimum's window holds {steps} steps of {dt} s; at most {} (README: Limits and failure \
                     behaviour)",
                    crate::limits::MAX_WINDOW_STEPS
                ),
            ));
        }
        let ctl = config.controller;
        let model = VehicleModel::from(vehicle);
        let s0 = leader.s[i0] - config.d_init;
        let v0 = leader.v[i0].min(vehicle.v_max);
        let range = i0..i0 + steps;
        Ok((
            WindowProblem {
                dt,
                time: leader.time[range.clone()].to_vec(),
                s0,
                v0,
                a_prev: 0.0,
                leader_s: leader.s[range.clone()].to_vec(),
                leader_v: leader.v[range].to_vec(),
                band: ctl.band,
                a_min: ctl.a_min,
                a_max: ctl.a_max,
                jerk_max: ctl.jerk_max,
                weights: ctl.weights,
                vehicle: model,
                road: road.clone(),
                objective,
                regularisation: if objective == OptimumObjective::Fuel { regularisation } else { 0.0 },
            },
            leader,
            i0,
        ))
    }
}

/// The optimum of a window: the trajectory, how the solve went, and the closed loop's
/// metrics of that trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimumResult {
    /// How the solve ended.
    pub status: OptimumStatus,
    /// The objective that was minimised.
    pub objective: OptimumObjective,
    /// SQP iterations (QPs and active-set Newton steps) and, of those, QPs.
    pub iterations: u32,
    /// Of the iterations, the QPs.
    pub qp_solves: u32,
    /// Interior-point iterations of the QP solver, summed over the QPs.
    pub qp_iterations: u32,
    /// KKT residual at the result: the largest of stationarity (scaled by 1 + the gradient's
    /// norm), feasibility and complementarity, each in the infinity norm.
    pub kkt_residual: f64,
    /// Worst violation of the problem's constraints at the result (m, m/s, m/s^2, ml/s);
    /// the softened band's slacks are not violations (they are `band_below_m`, `band_above_m`).
    pub max_violation: f64,
    /// The softened band's worst slack below d_min and above d_max (m; 0 where the band is
    /// kept), and the states with a slack above 1e-6 m.
    pub band_below_m: f64,
    /// The worst slack above d_max (m).
    pub band_above_m: f64,
    /// The states with a slack above 1e-6 m.
    pub band_violations: usize,
    /// The problem's objective at the result (ml for `Fuel`, with the regularisation).
    pub objective_value: f64,
    /// The regularisation term's value at the result (ml; 0 for `Mpc`).
    pub regularisation_ml: f64,
    /// Wall time of the SQP alone (s).
    pub solve_s: f64,
    /// Wall time of the warm start's closed loop (s).
    pub warm_start_s: f64,
    /// Fuel of the warm start (ml, closed-loop accounting).
    pub warm_start_fuel_ml: f64,
    /// The window ts..te (s of cycle time).
    pub window: (f64, f64),
    /// The optimum's metrics, computed exactly as a closed-loop run's.
    pub ego: RunMetrics,
    /// The leader's metrics over the same window.
    pub leader: LeaderMetrics,
    /// The optimum's trajectory, in the closed loop's record form.
    pub trajectory: Trajectory,
}

/// The optimum of a window, warm-started from the QP planner's closed loop on it.
pub fn optimum(
    vehicle: &Vehicle,
    road: &Road,
    cycle: &Cycle,
    config: &SimConfig,
    settings: &OptimumSettings,
) -> Result<OptimumResult> {
    optimum_interruptible(vehicle, road, cycle, config, settings, &Interrupt::never())
}

/// As [`optimum`], polling `interrupt` throughout: during the warm start's closed loop the
/// stop is an [`EcoError::Interrupted`]; during the SQP (its iterations, Newton steps and
/// interior-point iterations) the result is the last accepted iterate, status `Interrupted`.
pub fn optimum_interruptible(
    vehicle: &Vehicle,
    road: &Road,
    cycle: &Cycle,
    config: &SimConfig,
    settings: &OptimumSettings,
    interrupt: &Interrupt,
) -> Result<OptimumResult> {
    // Validate the window and start before running the warm start.
    WindowProblem::new(vehicle, road, cycle, config, settings)?;
    let started = Instant::now();
    let mut qp = QpPlanner::new(QpSettings::default())?;
    let warm = simulate_interruptible(vehicle, road, cycle, config, &mut qp, &mut |_, _| true, interrupt)?;
    let warm_s = started.elapsed().as_secs_f64();
    let mut r = optimum_from(vehicle, road, cycle, config, settings, &warm.trajectory, interrupt)?;
    r.warm_start_s = warm_s;
    Ok(r)
}

/// The optimum of a window from a given start trajectory (a closed loop's record on the same
/// window: its v, a and b per step are used), polling `interrupt` (see
/// [`optimum_interruptible`]; [`Interrupt::never`] for none).
pub fn optimum_from(
    vehicle: &Vehicle,
    road: &Road,
    cycle: &Cycle,
    config: &SimConfig,
    settings: &OptimumSettings,
    start: &Trajectory,
    interrupt: &Interrupt,
) -> Result<OptimumResult> {
    let (p, leader, i0) = WindowProblem::new(vehicle, road, cycle, config, settings)?;
    let k = p.steps();
    if start.v.len() != k || start.a.len() != k || start.b.len() != k {
        return Err(EcoError::param(
            "start",
            format!("the start trajectory has {} steps, the window {k}", start.v.len()),
        ));
    }
    if start.v.iter().chain(&start.a).chain(&start.b).any(|x| !x.is_finite()) {
        return Err(EcoError::param("start", "the start trajectory holds a non-finite value"));
    }
    let started = Instant::now();
    let mut ws = WindowSolver::new(&p, &settings.sqp)?;
    ws.initialise(&p, start);
    // A diagnostic (ECOTRAJ_SQP_TRACE, read by the core): each iteration's step, KKT parts,
    // active-set changes and Newton outcome, and the model's convexification.
    ws.model.trace = ws.core.trace;
    ws.core.set_interrupt(interrupt);
    let warm_fuel = start.fuel_rate.iter().sum::<f64>() * p.dt;
    let run = ws.core.run(&mut ws.model, &p, None, true);
    let solve_s = started.elapsed().as_secs_f64();
    let status = if run.interrupted && run.status != PlanStatus::Converged {
        OptimumStatus::Interrupted
    } else if run.infeasible {
        OptimumStatus::Infeasible
    } else {
        match run.status {
            PlanStatus::Converged => OptimumStatus::Converged,
            PlanStatus::Failed => OptimumStatus::Failed,
            _ => OptimumStatus::MaxIterations,
        }
    };
    let lay = ws.model.lay;
    let max_violation = violation_inf(lay.eq_rows(), ws.core.values(), ws.core.upper());
    let objective_value = ws.model.objective(&p, &ws.core.iterate.x, false);
    let regularisation_ml = p.regularisation * ws.model.stages.iter().map(|e| e.a * e.a + e.b * e.b).sum::<f64>();
    let (below, above): (Vec<f64>, Vec<f64>) =
        (1..k).map(|i| (ws.core.iterate.x[lay.sl(i)], ws.core.iterate.x[lay.su(i)])).unzip();
    let worst = |x: &[f64]| x.iter().fold(0.0f64, |m, &y| m.max(y));
    let band_violations = below.iter().zip(&above).filter(|(b, a)| b.max(**a) > 1e-6).count();
    let traj = ws.trajectory(&p, vehicle, road);
    let x = &ws.core.iterate.x;
    let s_end = x[lay.s(k - 1)] + 0.5 * p.dt * (x[lay.v(k - 1)] + x[lay.v(k)]);
    let leader_metrics = LeaderMetrics::compute(vehicle, road, &leader, i0, k);
    let ego = RunMetrics::compute(&traj, p.dt, s_end, &config.controller, leader_metrics.travel.l_per_100km);
    Ok(OptimumResult {
        status,
        objective: settings.objective,
        iterations: run.iterations,
        qp_solves: run.qp_solves,
        qp_iterations: run.qp_iterations,
        kkt_residual: run.kkt,
        max_violation,
        band_below_m: worst(&below),
        band_above_m: worst(&above),
        band_violations,
        objective_value,
        regularisation_ml,
        solve_s,
        warm_start_s: 0.0,
        warm_start_fuel_ml: warm_fuel,
        window: (p.time[0], p.time[0] + k as f64 * p.dt),
        ego,
        leader: leader_metrics,
        trajectory: traj,
    })
}

/// Variables: stage 0 holds B_0 (and r_0); stage i >= 1 holds S_i, V_i, B_i, the band's
/// slacks sigma_below_i, sigma_above_i (and r_i); V_K last. The (V, B) part is ordered as the
/// planner's, so its Hessian is the same band. Rows: the shared table's
/// (`solver::stage_rows`, with the jerk rows and the band's slacks), and with the fuel
/// objective two more a stage, the floor idle - F - r <= 0 and -r <= 0.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    /// With the floor top-ups r (fuel objective).
    epi: bool,
}

impl StageLayout for Layout {
    /// B_0 (and r_0) first; S, V, B, the two slacks (and r) a stage.
    fn shape(self) -> StageShape {
        let epi = usize::from(self.epi);
        let rows = StageRows { jerk: true, slacks: true, floor: self.epi, regen: false };
        StageShape { n: self.n, rows, lead: 1 + epi, width: 5 + epi }
    }
}

impl Layout {
    fn r(self, i: usize) -> usize {
        debug_assert!(self.epi);
        if i == 0 {
            1
        } else {
            self.base(i) + 5
        }
    }
    /// The variables of stage i's Hessian block (S_i, V_i, V_{i+1}, B_i); S_0 and V_0 are
    /// fixed.
    fn block_vars(self, i: usize) -> [Option<usize>; BLOCK] {
        if i == 0 {
            [None, None, Some(self.v(1)), Some(self.b(0))]
        } else {
            [Some(self.s(i)), Some(self.v(i)), Some(self.v(i + 1)), Some(self.b(i))]
        }
    }
    /// The variables of kinematics row i (S_{i+1} = S_i + dt (V_i + V_{i+1}) / 2) in the order
    /// (S_i, V_i, V_{i+1}, S_{i+1}), and their coefficients.
    fn kin_vars(self, i: usize) -> [Option<usize>; BLOCK] {
        if i == 0 {
            [None, None, Some(self.v(1)), Some(self.s(1))]
        } else {
            [Some(self.s(i)), Some(self.v(i)), Some(self.v(i + 1)), Some(self.s(i + 1))]
        }
    }
    fn b_lo_row(self, i: usize) -> usize {
        if i == 0 {
            self.row0(row::B_LO0)
        } else {
            self.row(i, row::B_LO)
        }
    }
    fn floor_row(self, i: usize) -> usize {
        if i == 0 {
            self.row0(self.stage_rows().floor0())
        } else {
            self.row(i, self.stage_rows().floor())
        }
    }
    fn r_lo_row(self, i: usize) -> usize {
        self.floor_row(i) + 1
    }
}

/// The (row, col) pairs, row <= col, of a stage block.
const BLOCK_ENTRIES: [(usize, usize); 10] =
    [(0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3)];

/// Per stage beyond `StageEval`: the position, d U / d S and d^2 U / d S^2.
#[derive(Debug, Clone, Copy, Default)]
struct StageExtra {
    s: f64,
    u_s: f64,
    u_ss: f64,
}

/// A slots of the floor row's (-F) nonlinear Jacobian entries of stage i: d/dV_i, d/dV_{i+1},
/// d/dB_i, d/dS_i (the first and last for i >= 1).
type FloorSlots = [usize; 4];

/// The variables of stage i's Hessian block: S_i, V_i, V_{i+1}, B_i (stage 0: V_1, B_0 only).
const BLOCK: usize = 4;
/// A traction or brake at most this (m/s^2) is taken as held at its lower bound by the
/// Hessian's rearrangements (`WindowModel::hessian`).
const PINNED: f64 = 1e-6;
/// ... and its bound's multiplier above this (ml per m/s^2; 1e-8 let weakly active bounds
/// flip between iterations on sedan NYCTRUCK steep).
const PINNED_Z: f64 = 1e-6;

struct WindowModel {
    lay: Layout,
    /// P slot of each (row <= col) entry of each stage's block (`block_entry` order).
    block_slots: Vec<[usize; 10]>,
    /// P slots of kinematics row i's outer product over (S_i, V_i, V_{i+1}, S_{i+1}).
    kin_slots: Vec<[usize; 10]>,
    /// Log the Hessian's convexification (with `ECOTRAJ_SQP_TRACE`).
    trace: bool,
    /// A slots of the traction rows' d U_i / d V_i and d U_i / d S_i, i in 1..n.
    traction: TractionPattern,
    /// A slots of the floor rows' entries (fuel objective), i in 0..n.
    floor: Vec<FloorSlots>,
    stages: Vec<StageEval>,
    stages_trial: Vec<StageEval>,
    extra: Vec<StageExtra>,
    extra_trial: Vec<StageExtra>,
}

struct WindowSolver {
    core: SqpCore,
    model: WindowModel,
}

impl WindowSolver {
    fn new(p: &WindowProblem, st: &SqpSettings) -> Result<Self> {
        let n = p.steps();
        let lay = Layout { n, epi: p.objective == OptimumObjective::Fuel };
        let (nv, nr) = (lay.vars(), lay.table_rows());
        let (dt, th) = (p.dt, p.band.time_headway);

        let mut pt = Triplets::new(nv, nv);
        let mut handles = vec![[usize::MAX; 10]; n];
        for (i, h) in handles.iter_mut().enumerate() {
            let vars = lay.block_vars(i);
            for (e, &(r, c)) in BLOCK_ENTRIES.iter().enumerate() {
                if let (Some(a), Some(b)) = (vars[r], vars[c]) {
                    h[e] = pt.push(a.min(b), a.max(b), 0.0);
                }
            }
            if lay.epi {
                pt.push(lay.r(i), lay.r(i), 0.0);
            }
            if i > 0 {
                pt.push(lay.sl(i), lay.sl(i), 0.0);
                pt.push(lay.su(i), lay.su(i), 0.0);
            }
        }
        let mut kin_handles = vec![[usize::MAX; 10]; n - 1];
        for (i, h) in kin_handles.iter_mut().enumerate() {
            let vars = lay.kin_vars(i);
            for (e, &(r, c)) in BLOCK_ENTRIES.iter().enumerate() {
                if let (Some(a), Some(b)) = (vars[r], vars[c]) {
                    h[e] = pt.push(a.min(b), a.max(b), 0.0);
                }
            }
        }
        let (pm, pslot) = pt.to_csc();
        let map = |h: &[usize; 10]| h.map(|k| if k == usize::MAX { usize::MAX } else { pslot[k] });
        let block_slots = handles.iter().map(map).collect();
        let kin_slots = kin_handles.iter().map(map).collect();

        let mut at = Triplets::new(nr, nv);
        let traction = stage_rows::push_pattern(lay, dt, th, true, &mut at);
        // The floor rows: idle - F_i - r_i <= 0 (F through V_i, V_{i+1}, B_i, S_i) and -r_i <= 0.
        let mut floor_handles = vec![[0usize; 4]; n];
        if lay.epi {
            for (i, h) in floor_handles.iter_mut().enumerate() {
                let r = lay.floor_row(i);
                if i > 0 {
                    h[0] = at.push(r, lay.v(i), 0.0);
                }
                h[1] = at.push(r, lay.v(i + 1), 0.0);
                h[2] = at.push(r, lay.b(i), 0.0);
                if i > 0 {
                    h[3] = at.push(r, lay.s(i), 0.0);
                }
                at.push(r, lay.r(i), -1.0);
                at.push(lay.r_lo_row(i), lay.r(i), -1.0);
            }
        }
        let (am, aslot) = at.to_csc();
        let traction = stage_rows::traction_slots(&traction, &aslot);
        let floor = floor_handles
            .iter()
            .enumerate()
            .map(|(i, h)| {
                if !lay.epi {
                    [0; 4]
                } else if i == 0 {
                    [0, aslot[h[1]], aslot[h[2]], 0]
                } else {
                    h.map(|k| aslot[k])
                }
            })
            .collect();

        let mut p0 = pm.clone();
        for k in 0..p0.n {
            for j in p0.colptr[k]..p0.colptr[k + 1] {
                if p0.rowval[j] == k {
                    p0.nzval[j] = 1.0;
                }
            }
        }
        let core = SqpCore::new(pm, &p0, am, lay.eq_rows(), st, None)?;
        Ok(WindowSolver {
            core,
            model: WindowModel {
                lay,
                block_slots,
                kin_slots,
                trace: false,
                traction,
                floor,
                stages: vec![StageEval::default(); n],
                stages_trial: vec![StageEval::default(); n],
                extra: vec![StageExtra::default(); n],
                extra_trial: vec![StageExtra::default(); n],
            },
        })
    }

    /// The start iterate from a closed loop's record: speeds by its accelerations, positions
    /// by the kinematics (so the equalities hold), brakes as recorded, r at the floored rate.
    fn initialise(&mut self, p: &WindowProblem, start: &Trajectory) {
        let lay = self.model.lay;
        let n = lay.n;
        let x = &mut self.core.iterate.x;
        let (mut s, mut v) = (p.s0, p.v0);
        for i in 0..n {
            let vn = (v + start.a[i] * p.dt).max(0.0);
            x[lay.b(i)] = start.b[i].max(0.0);
            x[lay.v(i + 1)] = vn;
            if i + 1 < n {
                s += 0.5 * p.dt * (v + vn);
                x[lay.s(i + 1)] = s;
            }
            v = vn;
        }
        // The slacks the start needs, their bounds' multipliers at the penalty where zero.
        let th = p.band.time_headway;
        for i in 1..n {
            let term = p.leader_s[i] - x[lay.s(i)] - th * x[lay.v(i)];
            x[lay.sl(i)] = p.band.below(term);
            x[lay.su(i)] = p.band.above(term);
        }
        let z = &mut self.core.iterate.z;
        z.iter_mut().for_each(|z| *z = 0.0);
        for i in 1..n {
            z[lay.row(i, lay.stage_rows().sl_lo())] = p.band.penalty_below;
            z[lay.row(i, lay.stage_rows().su_lo())] = p.band.penalty_above;
        }
        if lay.epi {
            // r at the floor's top-up, and the multipliers r's stationarity implies (dt on
            // the binding side).
            self.model.evaluate(p, x, false);
            let idle = p.vehicle.fuel.idle_rate;
            for i in 0..n {
                let f = self.model.stages[i].energy.f;
                x[lay.r(i)] = (idle - f).max(0.0);
                z[if f < idle { lay.floor_row(i) } else { lay.r_lo_row(i) }] = p.dt;
            }
        }
    }

    /// The result as a closed-loop record: the state before each step and what it executes,
    /// with the closed loop's actuation and floored fuel accounting.
    fn trajectory(&self, p: &WindowProblem, vehicle: &Vehicle, road: &Road) -> Trajectory {
        let n = self.model.lay.n;
        let mut t = Trajectory::with_capacity(n);
        let th = p.band.time_headway;
        // Elevation step by step (from s = 0 at every state it cost a second on HWFET's
        // window, and made Ctrl-C wait for it).
        let mut h = road.elevation(self.model.extra[0].s);
        for i in 0..n {
            let e = self.model.stages[i];
            let s = self.model.extra[i].s;
            if i > 0 {
                h += road.elevation_change(self.model.extra[i - 1].s, s);
            }
            let theta = road.grade(s);
            let (u, b) = vehicle.actuation(e.v, e.a, theta);
            t.time.push(p.time[i]);
            t.s.push(s);
            t.v.push(e.v);
            t.a.push(e.a);
            t.u.push(u);
            t.b.push(b);
            t.fuel_rate.push(vehicle.fuel.floored_rate(e.v, u));
            t.gap.push(p.leader_s[i] - s);
            t.headway_term.push(p.leader_s[i] - s - th * e.v);
            t.leader_s.push(p.leader_s[i]);
            t.leader_v.push(p.leader_v[i]);
            t.grade.push(theta);
            t.elevation.push(h);
            t.status.push(PlanStatus::Converged);
            t.iterations.push(0);
            t.qp_solves.push(0);
            t.kkt_residual.push(f64::NAN);
            t.emergency.push(false);
            t.clamped.push(false);
        }
        t
    }
}

/// The weights of the smooth part of the objective: the fuel objective is dt F per step.
fn objective_weights(p: &WindowProblem) -> Weights {
    match p.objective {
        OptimumObjective::Fuel => Weights { w1: 0.0, w2: p.regularisation, w3: p.dt },
        OptimumObjective::Mpc => p.weights,
    }
}

/// First scale of the curvature along a pinned bound, and how many tenfold steps are tried.
const AUG_START: f64 = 1e-3;
const AUG_STEPS: usize = 8;
/// Curvature along the kinematics rows (ml per m^2).
const KIN_CURVATURE: f64 = 1e-3;

impl WindowModel {
    /// Stage i's block of the Lagrangian's Hessian in (S_i, V_i, V_{i+1}, B_i): stage i's
    /// objective and rows (traction U_i, the floor's -F_i) depend on nothing else, so the
    /// Hessian is the sum of these blocks. Exactly (`exact`) it is
    ///
    /// ```text
    ///   fw [F_vv e_v e_v' + F_vu (e_v g' + g e_v')] + (fw F_u + zu) diag(U_SS, 2 k1, 0, 0)
    ///   + 2 w1 e_v e_v' + 2 w2 [(e_3 - e_2)(e_3 - e_2)' / dt^2 + e_4 e_4']
    /// ```
    ///
    /// with g = grad U_i = (U_S, -1/dt + 2 k1 V_i, 1/dt, 1), fw the fuel's weight net of the
    /// floor row's multiplier and zu the traction rows' net multiplier. The fuel's bilinear term
    /// F_vu (e_v g' + g e_v') makes every block indefinite. For the QPs it is rearranged, the
    /// first three exactly on the active set:
    /// - at U_i = 0 (coasting, braking) the step keeps g'd = 0, and a term a g' + g a' is then
    ///   invisible to it (it only shifts the traction row's multiplier by a'd): the bilinear
    ///   term is of that form and is left out;
    /// - at B_i = 0 (traction) the same holds for its e_4 part, which is left out;
    /// - its (V_i, V_{i+1}) part fw F_vu / dt [[-2, 1], [1, 0]] is -(V_{i+1} - V_i)^2 plus
    ///   V_{i+1}^2 - V_i^2, which telescopes: each stage hands tau_i V_i^2 back to stage i - 1
    ///   (whose V_{i+1} it is) and keeps a concave term along the acceleration that the
    ///   acceleration weight outweighs (the sum is unchanged);
    /// - the grade's terms in S_i: (S_i, S_i) is taken in absolute value and the coupling of
    ///   S_i to V_i left out. They are tiny (about 1e-7 and 1e-5 on the steep road) but
    ///   indefinite, and projecting a block that holds them onto the cone moved its
    ///   near-singular (V_i, V_{i+1}) part: the SQP crawled (200 QPs on 130 s of NYCC steep).
    fn block(&self, p: &WindowProblem, z: &[f64], i: usize, exact: bool) -> Matrix4<f64> {
        let lay = self.lay;
        let k1 = p.vehicle.k1;
        let dt = p.dt;
        let w = objective_weights(p);
        let (w1, w2, w3) = (w.w1, w.w2, w.w3);
        let c2 = 2.0 * w2 / (dt * dt);
        // The floor row holds -F: its multiplier takes the fuel's curvature off (z <= dt).
        let fw = |i: usize| if lay.epi { (w3 - z[lay.floor_row(i)]).clamp(0.0, w3) } else { w3 };
        let tau = |i: usize| {
            if i == 0 || i >= lay.n || (!exact && self.u_pinned(z, i)) {
                0.0
            } else {
                fw(i) * self.stages[i].energy.f_vu / dt
            }
        };
        let (e, x) = (self.stages[i], self.extra[i]);
        let zu = stage_rows::traction_multiplier(lay, z, i);
        let mut h = Matrix4::<f64>::zeros();
        h[(1, 1)] += tau(i);
        h[(2, 2)] -= tau(i + 1);
        // Acceleration and brake weights.
        h[(1, 1)] += c2;
        h[(2, 2)] += c2;
        h[(1, 2)] -= c2;
        h[(2, 1)] -= c2;
        h[(3, 3)] += 2.0 * w2;
        if i > 0 {
            let fw = fw(i);
            h[(1, 1)] += 2.0 * w1 + fw * e.energy.f_vv;
            if exact || !self.u_pinned(z, i) {
                let mut g = self.grad_u(p, i);
                if !exact {
                    g[0] = 0.0;
                }
                if !exact && self.b_pinned(z, i) {
                    g[3] = 0.0;
                }
                for k in 0..BLOCK {
                    h[(1, k)] += fw * e.energy.f_vu * g[k];
                    h[(k, 1)] += fw * e.energy.f_vu * g[k];
                }
            }
            let cu = fw * e.energy.f_u + zu;
            h[(0, 0)] += if exact { cu * x.u_ss } else { (cu * x.u_ss).abs() };
            h[(1, 1)] += cu * 2.0 * k1;
        } else {
            // S_0 and V_0 are fixed: stage 0's block is (V_1, B_0) alone.
            for k in 0..BLOCK {
                for j in 0..2 {
                    h[(j, k)] = 0.0;
                    h[(k, j)] = 0.0;
                }
            }
        }
        h
    }

    /// Whether stage i's traction (brake) is held at zero: at most `PINNED` with its lower
    /// bound's multiplier above `PINNED_Z` (the active set's view: a bound that only touches
    /// zero, multiplier 0, is free, and treating it as held made the Newton steps inexact).
    fn u_pinned(&self, z: &[f64], i: usize) -> bool {
        self.stages[i].u <= PINNED && z[self.lay.u_rows(i).1] > PINNED_Z
    }

    fn b_pinned(&self, z: &[f64], i: usize) -> bool {
        self.stages[i].b <= PINNED && z[self.lay.b_lo_row(i)] > PINNED_Z
    }

    /// grad U_i over (S_i, V_i, V_{i+1}, B_i) (stage 0: V_1 and B_0 only).
    fn grad_u(&self, p: &WindowProblem, i: usize) -> [f64; BLOCK] {
        let dt = p.dt;
        if i == 0 {
            [0.0, 0.0, 1.0 / dt, 1.0]
        } else {
            [self.extra[i].u_s, -1.0 / dt + 2.0 * p.vehicle.k1 * self.stages[i].v, 1.0 / dt, 1.0]
        }
    }
}

fn outer(a: &[f64; BLOCK]) -> Matrix4<f64> {
    let v = nalgebra::Vector4::from_column_slice(a);
    v * v.transpose()
}

/// Adds a stage block's upper triangle into P through its slots.
fn add_block(pm: &mut CscMatrix<f64>, slots: &[usize; 10], h: &Matrix4<f64>) {
    for (k, &(r, c)) in BLOCK_ENTRIES.iter().enumerate() {
        if slots[k] != usize::MAX {
            pm.nzval[slots[k]] += h[(r, c)];
        }
    }
}

impl SqpModel for WindowModel {
    type Problem = WindowProblem;

    /// The table's bounds (`stage_rows::fill_bounds`: the comfort limits on every stage, the
    /// jerk rows A_k - A_{k-1} within jerk_max dt, A_{-1} = a_prev) and the floor rows'.
    fn bounds(&self, p: &WindowProblem, ub: &mut [f64]) {
        let lay = self.lay;
        let vm = &p.vehicle;
        let jerk = p.jerk_max * p.dt;
        let stage = |_| StageBounds { accel: (p.a_min, p.a_max), jerk: (jerk, jerk) };
        stage_rows::fill_bounds(lay, &p.band, vm, &p.leader_s, stage, ub);
        if lay.epi {
            for i in 0..lay.n {
                ub[lay.floor_row(i)] = -vm.fuel.idle_rate;
                ub[lay.r_lo_row(i)] = 0.0;
            }
        }
    }

    fn evaluate(&mut self, p: &WindowProblem, x: &[f64], trial: bool) {
        let lay = self.lay;
        let (out, ext) =
            if trial { (&mut self.stages_trial, &mut self.extra_trial) } else { (&mut self.stages, &mut self.extra) };
        let vm = &p.vehicle;
        for i in 0..lay.n {
            let (s, v) = if i == 0 { (p.s0, p.v0) } else { (x[lay.s(i)], x[lay.v(i)]) };
            let v_next = x[lay.v(i + 1)];
            let b = x[lay.b(i)];
            let a = (v_next - v) / p.dt;
            let theta = p.road.grade(s);
            let u = a + b + vm.resistance(v, theta);
            let (u_s, u_ss) = if i == 0 {
                (0.0, 0.0)
            } else {
                let (d1, d2) = (p.road.grade_derivative(s), p.road.grade_second_derivative(s));
                let (r1, r2) = vm.resistance_grade_derivatives(theta);
                (r1 * d1, r2 * d1 * d1 + r1 * d2)
            };
            out[i] = StageEval::at(vm, v, a, b, u);
            ext[i] = StageExtra { s, u_s, u_ss };
        }
    }

    fn objective(&self, p: &WindowProblem, x: &[f64], trial: bool) -> f64 {
        let lay = self.lay;
        let e = if trial { &self.stages_trial } else { &self.stages };
        let w = objective_weights(p);
        let mut f = 0.0;
        for i in 0..lay.n {
            let s = e[i];
            let dv = s.v - p.leader_v[i];
            f += w.w1 * dv * dv + w.w2 * (s.a * s.a + s.b * s.b) + w.w3 * s.energy.f;
            if lay.epi {
                f += p.dt * x[lay.r(i)];
            }
            if i > 0 {
                f += stage_rows::band_penalty(lay, p.band.penalties(), x, i);
            }
        }
        f
    }

    fn constraints(&self, p: &WindowProblem, x: &[f64], trial: bool, val: &mut [f64]) {
        let lay = self.lay;
        let e = if trial { &self.stages_trial } else { &self.stages };
        stage_rows::row_values(lay, p.dt, p.band.time_headway, (p.s0, p.v0), p.a_prev, x, e, val);
        if lay.epi {
            for (i, s) in e.iter().enumerate().take(lay.n) {
                let r = x[lay.r(i)];
                val[lay.floor_row(i)] = -s.energy.f - r;
                val[lay.r_lo_row(i)] = -r;
            }
        }
    }

    fn gradient(&self, p: &WindowProblem, _x: &[f64], g: &mut [f64]) {
        let lay = self.lay;
        g.iter_mut().for_each(|x| *x = 0.0);
        let w = objective_weights(p);
        if lay.epi {
            for i in 0..lay.n {
                g[lay.r(i)] = p.dt;
            }
        }
        stage_rows::band_penalty_gradient(lay, p.band.penalties(), g);
        let dt = p.dt;
        let k1 = p.vehicle.k1;
        for i in 0..lay.n {
            let s = self.stages[i];
            g[lay.v(i + 1)] += 2.0 * w.w2 * s.a / dt + w.w3 * s.energy.f_u / dt;
            g[lay.b(i)] += 2.0 * w.w2 * s.b + w.w3 * s.energy.f_u;
            if i > 0 {
                let pdu = -1.0 / dt + 2.0 * k1 * s.v;
                g[lay.v(i)] += 2.0 * w.w1 * (s.v - p.leader_v[i]) - 2.0 * w.w2 * s.a / dt
                    + w.w3 * (s.energy.f_v + s.energy.f_u * pdu);
                g[lay.s(i)] += w.w3 * s.energy.f_u * self.extra[i].u_s;
            }
        }
    }

    /// The traction rows' entries (`stage_rows::write_traction_jacobian`, with the grade's
    /// d U / d S) and the floor rows' -grad F.
    fn jacobian(&self, p: &WindowProblem, a: &mut CscMatrix<f64>) {
        let lay = self.lay;
        let k1 = p.vehicle.k1;
        stage_rows::write_traction_jacobian(&self.traction, &self.stages, p.dt, k1, |i| self.extra[i].u_s, a);
        if !lay.epi {
            return;
        }
        let inv = 1.0 / p.dt;
        for i in 0..lay.n {
            let e = self.stages[i];
            let j = self.floor[i];
            if i > 0 {
                let d = -inv + 2.0 * k1 * e.v;
                a.nzval[j[0]] = -(e.energy.f_v + e.energy.f_u * d);
                a.nzval[j[3]] = -e.energy.f_u * self.extra[i].u_s;
            }
            a.nzval[j[1]] = -e.energy.f_u * inv;
            a.nzval[j[2]] = -e.energy.f_u;
        }
    }

    /// The Lagrangian's Hessian, a sum of stage blocks ([`WindowModel::block`]).
    ///
    /// For a Newton step on an active set: exact (grade terms included; the active-set step
    /// needs no convexity, only a positive definite reduced Hessian, and converges
    /// quadratically).
    ///
    /// For a QP: positive semidefinite block by block, each block changed as little as the
    /// stage needs: as it is when semidefinite; else with curvature mu a a' along the bound
    /// the stage is pinned to (B_i = 0 in traction, U_i = 0 coasting or braking), mu the
    /// smallest of 1e-3 * 10^k that suffices (such a term changes the QP's step only if the
    /// row leaves the active set: a'd is the row's residual); else projected onto the cone.
    /// Plus 1e-3 a a' along each kinematics row (always active, linear: exact), which gives
    /// the positions some curvature. The planner's convexification of the whole (V, B)
    /// band, used here before, had to grow with the worst stage of a stop-and-go window and
    /// over-damped every other stage: the SQP crawled, linearly (200 QPs without converging
    /// on NYCC, 12 on the same 130 s with these blocks).
    fn hessian(&mut self, p: &WindowProblem, z: &[f64], pm: &mut CscMatrix<f64>, newton: bool) {
        let lay = self.lay;
        pm.nzval.iter_mut().for_each(|x| *x = 0.0);
        if newton {
            for i in 0..lay.n {
                let h = self.block(p, z, i, true);
                add_block(pm, &self.block_slots[i], &h);
            }
            return;
        }
        let (mut pinned, mut projected) = (0usize, 0usize);
        for i in 0..lay.n {
            let mut h = self.block(p, z, i, false);
            if !is_psd(&h) {
                let pin = if self.u_pinned(z, i) {
                    Some(outer(&self.grad_u(p, i)))
                } else if self.b_pinned(z, i) {
                    Some(outer(&[0.0, 0.0, 0.0, 1.0]))
                } else {
                    None
                };
                let base = h;
                let mut done = false;
                if let Some(pin) = pin {
                    let mut mu = AUG_START;
                    for _ in 0..AUG_STEPS {
                        h = base + pin * mu;
                        if is_psd(&h) {
                            done = true;
                            pinned += 1;
                            break;
                        }
                        mu *= 10.0;
                    }
                }
                if !done {
                    projected += 1;
                    project_psd(&mut h);
                }
            }
            add_block(pm, &self.block_slots[i], &h);
        }
        let half = -0.5 * p.dt;
        for (i, slots) in self.kin_slots.iter().enumerate() {
            let a = if i == 0 { [0.0, 0.0, half, 1.0] } else { [-1.0, half, half, 1.0] };
            add_block(pm, slots, &(KIN_CURVATURE * outer(&a)));
        }
        if self.trace {
            eprintln!("  hessian: {pinned} blocks convexified along their pinned bound, {projected} projected");
        }
    }

    fn accept_trial(&mut self) {
        std::mem::swap(&mut self.stages, &mut self.stages_trial);
        std::mem::swap(&mut self.extra, &mut self.extra_trial);
    }

    /// The band's slacks at their least values given S and V (as the planner's): the gap rows
    /// hold exactly and no slack is below zero, so the reported objective never gains from a
    /// slack within the QP's tolerance.
    fn clean_point(&self, p: &WindowProblem, x: &mut [f64]) {
        let lay = self.lay;
        let th = p.band.time_headway;
        for i in 1..lay.n {
            let term = p.leader_s[i] - x[lay.s(i)] - th * x[lay.v(i)];
            x[lay.sl(i)] = p.band.below(term);
            x[lay.su(i)] = p.band.above(term);
        }
    }

    /// The slack bounds' multipliers consistent with the penalties (slack stationarity exact).
    fn clean_multipliers(&self, p: &WindowProblem, z: &mut [f64]) {
        stage_rows::clean_band_multipliers(self.lay, p.band.penalties(), None, z);
    }

    /// The slacks' columns do not count in the stationarity scale (their gradient is the
    /// penalty).
    fn scales_stationarity(&self, col: usize) -> bool {
        let (lay, shape) = (self.lay, self.lay.shape());
        let slack = col >= shape.lead && col < lay.v(lay.n) && (3..=4).contains(&((col - shape.lead) % shape.width));
        !slack
    }
}

/// Whether a symmetric block is positive semidefinite (to round-off: a Cholesky
/// factorisation with a tiny diagonal shift succeeds).
fn is_psd(h: &Matrix4<f64>) -> bool {
    let scale = h.diagonal().iter().fold(0.0f64, |m, x| m.max(x.abs()));
    (*h + Matrix4::identity() * (1e-12 * (1.0 + scale))).cholesky().is_some()
}

/// Projects a symmetric block onto the positive semidefinite cone (negative eigenvalues set
/// to zero); a block that is already semidefinite (a Cholesky factorisation of it with a
/// tiny shift succeeds) is left exactly as it is.
fn project_psd(h: &mut Matrix4<f64>) {
    if is_psd(h) {
        return;
    }
    let eig = SymmetricEigen::new(*h);
    let mut d = eig.eigenvalues;
    d.iter_mut().for_each(|l| *l = l.max(0.0));
    *h = eig.eigenvectors * Matrix4::from_diagonal(&d) * eig.eigenvectors.transpose();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::sqp::derivative_check;

    #[test]
    fn layout_indices_are_distinct_and_dense() {
        for epi in [false, true] {
            let lay = Layout { n: 6, epi };
            let mut seen = vec![false; lay.vars()];
            for i in 0..lay.n {
                let mut idx = vec![lay.b(i)];
                if i > 0 {
                    idx.extend([lay.s(i), lay.v(i), lay.sl(i), lay.su(i)]);
                }
                if epi {
                    idx.push(lay.r(i));
                }
                for k in idx {
                    assert!(!seen[k]);
                    seen[k] = true;
                }
            }
            assert!(!seen[lay.v(lay.n)]);
            seen[lay.v(lay.n)] = true;
            assert!(seen.iter().all(|&s| s));
            // The stationarity scale leaves out exactly the band's slacks.
            let model = WindowModel {
                lay,
                block_slots: vec![],
                kin_slots: vec![],
                trace: false,
                traction: TractionPattern::default(),
                floor: vec![],
                stages: vec![],
                stages_trial: vec![],
                extra: vec![],
                extra_trial: vec![],
            };
            let slacks: Vec<usize> = (1..lay.n).flat_map(|i| [lay.sl(i), lay.su(i)]).collect();
            for col in 0..lay.vars() {
                assert_eq!(model.scales_stationarity(col), !slacks.contains(&col), "column {col}");
            }
        }
    }

    #[test]
    fn the_window_model_derivatives_match_finite_differences() {
        // 6 s windows on the steep road (the grade moves with the positions), truck and sedan,
        // both objectives (the fuel epigraph and the MPC's), at the QP closed loop's start
        // moved by a random step, with random multipliers (inequalities >= 0).
        let mut seed = 11u64;
        let mut uniform = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let cycle = Cycle::standard("HWFET").unwrap();
        for vehicle in [Vehicle::truck(), Vehicle::sedan()] {
            for objective in [OptimumObjective::Fuel, OptimumObjective::Mpc] {
                for start in [100.0, 300.0] {
                    let config = SimConfig { window: Some((start, start + 6.0)), ..Default::default() };
                    let settings = OptimumSettings { objective, regularisation: 1e-2, ..Default::default() };
                    let (p, _, _) = WindowProblem::new(&vehicle, &Road::steep(), &cycle, &config, &settings).unwrap();
                    let mut qp = QpPlanner::new(QpSettings::default()).unwrap();
                    let warm = crate::simulate(&vehicle, &Road::steep(), &cycle, &config, &mut qp).unwrap();
                    let st = OptimumSettings::default().sqp;
                    let mut ws = WindowSolver::new(&p, &st).unwrap();
                    ws.initialise(&p, &warm.trajectory);
                    let eq = ws.model.lay.eq_rows();
                    let x: Vec<f64> = ws.core.iterate.x.iter().map(|v| v + 0.2 * (uniform() - 0.5)).collect();
                    let mut z: Vec<f64> = (0..ws.core.iterate.z.len())
                        .map(|r| if r < eq { 20.0 * (uniform() - 0.5) } else { 10.0 * uniform() })
                        .collect();
                    if ws.model.lay.epi {
                        // A floor row's multiplier lies in [0, w3] at any KKT point (it takes
                        // the fuel's curvature off, and the model clamps it there).
                        let w3 = objective_weights(&p).w3;
                        for i in 0..p.steps() {
                            z[ws.model.lay.floor_row(i)] = w3 * uniform();
                        }
                    }
                    let (eg, ej, eh) = derivative_check::errors(&mut ws.model, &p, &mut ws.core, &x, &z, 1e-5);
                    let what = format!("{} {objective:?} from {start} s", vehicle.name);
                    assert!(eg < 1e-6, "{what}: gradient off by {eg:.2e}");
                    assert!(ej < 1e-6, "{what}: Jacobian off by {ej:.2e}");
                    assert!(eh < 1e-5, "{what}: Hessian off by {eh:.2e}");
                }
            }
        }
    }
}
