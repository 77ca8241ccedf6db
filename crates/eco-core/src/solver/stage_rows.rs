//! The per-stage rows of the SQP's two models, defined once: the horizon model
//! (`planner::sqp`) and the whole-window model (`optimum`) both plan stages i = 0..n-1 with the
//! state (S_i, V_i) (S_0, V_0 fixed), the brake B_i, one extra speed V_n, the apparent
//! acceleration A_i = (V_{i+1} - V_i) / dt and the traction U_i = A_i + B_i + R(V_i, ...), and
//! constrain them by the same rows. Each row reads value(x) <= ub; this module gives each row's
//! place in a stage, its bound, its value and its Jacobian entries (the rows are linear in the
//! variables except the traction rows, through R's d/dV = 2 k1 V and, on the window, the
//! grade's d/dS, and a battery-electric vehicle's regen rows), and the nonlinear rows' part of
//! the Lagrangian's Hessian (the traction rows' net multiplier, which weighs U's curvature,
//! and the regen rows').
//!
//! Rows, in this order:
//! - the kinematics S_{i+1} - S_i - dt (V_i + V_{i+1}) / 2 = 0, i = 0..n-2 (the equalities,
//!   first);
//! - stage 0: A_0 <= a_hi, -A_0 <= -a_lo, B_0 <= b_max, -B_0 <= 0, U_0 <= u_max, -U_0 <= 0,
//!   and with jerk rows A_0 - a_ref <= up_0, a_ref - A_0 <= down_0;
//! - each later stage: the gap band S_i + t_h V_i - sl_i <= SL_i - d_min and
//!   -(S_i + t_h V_i) - su_i <= d_max - SL_i, the speed 0 <= V_i <= v_max, and the same
//!   acceleration, brake and traction rows; with jerk rows A_i - A_{i-1} within [-down, up];
//!   with the band's slacks -sl_i <= 0, -su_i <= 0.
//!
//! A battery-electric vehicle may regenerate (U < 0) down to its regen limit (`ev`): its lower
//! traction row is the torque side -U_i - r_T(V_i) <= 0 (r_T with the low-speed fade; r_T = 0
//! without regen gives -U_i <= 0), and each stage, 0 included, ends with the power side
//! -V_i U_i <= P_r / M (after every other row of the stage).
//!
//! A model's own rows come after these: the window's fuel-floor rows (their places are here,
//! [`StageRows::floor`]), the horizon's terminal row (after every stage's).

use clarabel::algebra::CscMatrix;

use crate::problem::{GapBand, VehicleModel};
use crate::solver::sqp::StageEval;
use crate::sparse::Triplets;

/// Places of the rows in a stage's block.
pub(crate) mod row {
    /// Stage 0: A_0 <= a_hi.
    pub const A_HI0: usize = 0;
    /// Stage 0: -A_0 <= -a_lo.
    pub const A_LO0: usize = 1;
    /// Stage 0: B_0 <= b_max.
    pub const B_HI0: usize = 2;
    /// Stage 0: -B_0 <= 0.
    pub const B_LO0: usize = 3;
    /// Stage 0: U_0 <= u_max.
    pub const U_HI0: usize = 4;
    /// Stage 0: -U_0 <= 0.
    pub const U_LO0: usize = 5;
    /// Stage 0: A_0 - a_ref <= up_0 (with jerk rows).
    pub const J_HI0: usize = 6;
    /// Stage 0: a_ref - A_0 <= down_0 (with jerk rows).
    pub const J_LO0: usize = 7;

    /// S_i + t_h V_i - sl_i <= SL_i - d_min.
    pub const GAP_LO: usize = 0;
    /// -(S_i + t_h V_i) - su_i <= d_max - SL_i.
    pub const GAP_HI: usize = 1;
    /// V_i <= v_max.
    pub const V_HI: usize = 2;
    /// -V_i <= 0.
    pub const V_LO: usize = 3;
    /// A_i <= a_hi.
    pub const A_HI: usize = 4;
    /// -A_i <= -a_lo.
    pub const A_LO: usize = 5;
    /// B_i <= b_max.
    pub const B_HI: usize = 6;
    /// -B_i <= 0.
    pub const B_LO: usize = 7;
    /// U_i <= u_max.
    pub const U_HI: usize = 8;
    /// -U_i <= 0.
    pub const U_LO: usize = 9;
    /// A_i - A_{i-1} <= up (with jerk rows).
    pub const JERK_HI: usize = 10;
    /// A_{i-1} - A_i <= down (with jerk rows).
    pub const JERK_LO: usize = 11;
}

/// Which optional rows the stages carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StageRows {
    /// The jerk rows (2 a stage).
    pub jerk: bool,
    /// The gap band's slacks sl, su and their rows -sl <= 0, -su <= 0 (2 a later stage).
    pub slacks: bool,
    /// The window's fuel floor: two rows a stage, written by its model.
    pub floor: bool,
    /// A battery-electric vehicle's regen: the lower traction row is the torque side of the
    /// regen limit, and the power side is one more row a stage (stage 0 included).
    pub regen: bool,
}

impl StageRows {
    /// Rows of stage 0.
    pub fn count0(self) -> usize {
        6 + 2 * usize::from(self.jerk) + 2 * usize::from(self.floor) + usize::from(self.regen)
    }
    /// Rows of each later stage.
    pub fn count(self) -> usize {
        10 + 2 * usize::from(self.jerk)
            + 2 * usize::from(self.slacks)
            + 2 * usize::from(self.floor)
            + usize::from(self.regen)
    }
    /// The regen power row of stage 0 (with regen).
    pub fn regen0(self) -> usize {
        debug_assert!(self.regen);
        6 + 2 * usize::from(self.jerk) + 2 * usize::from(self.floor)
    }
    /// The regen power row of a later stage (with regen).
    pub fn regen(self) -> usize {
        debug_assert!(self.regen);
        10 + 2 * usize::from(self.jerk) + 2 * usize::from(self.slacks) + 2 * usize::from(self.floor)
    }
    /// The row -sl_i <= 0 (with slacks).
    pub fn sl_lo(self) -> usize {
        debug_assert!(self.slacks);
        10 + 2 * usize::from(self.jerk)
    }
    /// The row -su_i <= 0 (with slacks).
    pub fn su_lo(self) -> usize {
        self.sl_lo() + 1
    }
    /// The first floor row of stage 0 (the second follows it).
    pub fn floor0(self) -> usize {
        debug_assert!(self.floor);
        6 + 2 * usize::from(self.jerk)
    }
    /// The first floor row of a later stage (the second follows it).
    pub fn floor(self) -> usize {
        debug_assert!(self.floor);
        10 + 2 * usize::from(self.jerk) + 2 * usize::from(self.slacks)
    }
}

/// What sets a model's [`StageLayout`]: the stages, the optional rows and how many variables
/// come before stage 1's and with each stage.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StageShape {
    /// Stages n.
    pub n: usize,
    /// The optional rows.
    pub rows: StageRows,
    /// Variables before stage 1's: B_0 first, then any of stage 0's the model keeps.
    pub lead: usize,
    /// Variables a stage i >= 1: S_i, V_i, B_i, the slacks and any the model keeps.
    pub width: usize,
}

/// Where a model keeps the stage variables, stage by stage: B_0 first (column 0), then for
/// each stage i >= 1 from [`Self::base`] on S_i, V_i, B_i (and with slacks sl_i, su_i; a
/// model may keep more after them), and V_n last; the rows' places follow from
/// [`Self::stage_rows`].
pub(crate) trait StageLayout: Copy {
    /// The model's stages, rows and variables a stage.
    fn shape(self) -> StageShape;

    /// Stages n.
    fn n(self) -> usize {
        self.shape().n
    }
    /// The optional rows.
    fn stage_rows(self) -> StageRows {
        self.shape().rows
    }
    /// The first variable of stage i >= 1 (S_i).
    fn base(self, i: usize) -> usize {
        let shape = self.shape();
        shape.lead + shape.width * (i - 1)
    }
    /// Variables in all (V_n is the last).
    fn vars(self) -> usize {
        let shape = self.shape();
        shape.lead + shape.width * (shape.n - 1) + 1
    }

    /// S_i, i in 1..n.
    fn s(self, i: usize) -> usize {
        self.base(i)
    }
    /// V_i, i in 1..=n (V_n is the extra speed after the last stage).
    fn v(self, i: usize) -> usize {
        if i == self.n() {
            self.vars() - 1
        } else {
            self.base(i) + 1
        }
    }
    /// B_i, i in 0..n.
    fn b(self, i: usize) -> usize {
        if i == 0 {
            0
        } else {
            self.base(i) + 2
        }
    }
    /// The slack below d_min at stage i in 1..n (with slacks).
    fn sl(self, i: usize) -> usize {
        debug_assert!(self.stage_rows().slacks);
        self.base(i) + 3
    }
    /// The slack above d_max at stage i in 1..n (with slacks).
    fn su(self, i: usize) -> usize {
        debug_assert!(self.stage_rows().slacks);
        self.base(i) + 4
    }

    /// The kinematic equalities, rows 0..n-1.
    fn eq_rows(self) -> usize {
        self.n() - 1
    }
    /// Rows of the table (the kinematics and every stage's); a model's own rows follow.
    fn table_rows(self) -> usize {
        let rows = self.stage_rows();
        self.eq_rows() + rows.count0() + rows.count() * (self.n() - 1)
    }
    /// Row k of stage 0.
    fn row0(self, k: usize) -> usize {
        self.eq_rows() + k
    }
    /// Row k of stage i >= 1.
    fn row(self, i: usize, k: usize) -> usize {
        let rows = self.stage_rows();
        self.eq_rows() + rows.count0() + rows.count() * (i - 1) + k
    }
    /// The traction rows (upper, lower) of stage i.
    fn u_rows(self, i: usize) -> (usize, usize) {
        if i == 0 {
            (self.row0(row::U_HI0), self.row0(row::U_LO0))
        } else {
            (self.row(i, row::U_HI), self.row(i, row::U_LO))
        }
    }
}

/// The bounds of stage i's acceleration and jerk rows, which differ between the models (the
/// horizon's acceleration bounds widen with the jerk limit, stage by stage).
#[derive(Debug, Clone, Copy)]
pub(crate) struct StageBounds {
    /// The acceleration's (lo, hi) (m/s^2).
    pub accel: (f64, f64),
    /// The jerk rows' (down, up) (m/s^2 a step): A_i - A_{i-1} in [-down, up]; at stage 0
    /// A_0 - a_ref in [-down, up] (see [`row_values`]).
    pub jerk: (f64, f64),
}

/// The upper bounds of the kinematics (0) and of the stage rows. `stage(i)` gives stage i's
/// acceleration and jerk bounds (the jerk ones are read only with jerk rows).
pub(crate) fn fill_bounds<L: StageLayout>(
    lay: L,
    band: &GapBand,
    vm: &VehicleModel,
    leader_s: &[f64],
    stage: impl Fn(usize) -> StageBounds,
    ub: &mut [f64],
) {
    let rows = lay.stage_rows();
    for r in 0..lay.eq_rows() {
        ub[r] = 0.0;
    }
    let b0 = stage(0);
    ub[lay.row0(row::A_HI0)] = b0.accel.1;
    ub[lay.row0(row::A_LO0)] = -b0.accel.0;
    ub[lay.row0(row::B_HI0)] = vm.b_max;
    ub[lay.row0(row::B_LO0)] = 0.0;
    ub[lay.row0(row::U_HI0)] = vm.u_max;
    ub[lay.row0(row::U_LO0)] = 0.0;
    if rows.jerk {
        ub[lay.row0(row::J_HI0)] = b0.jerk.1;
        ub[lay.row0(row::J_LO0)] = b0.jerk.0;
    }
    // An EV's regen power limit P_r / M (W/kg); the torque side's bound is the U_LO rows' 0.
    let regen_power = vm.electric.map_or(0.0, |ev| ev.regen_power_limit());
    if rows.regen {
        ub[lay.row0(rows.regen0())] = regen_power;
    }
    for i in 1..lay.n() {
        let r = |k| lay.row(i, k);
        let bi = stage(i);
        ub[r(row::GAP_LO)] = leader_s[i] - band.d_min;
        ub[r(row::GAP_HI)] = band.d_max - leader_s[i];
        ub[r(row::V_HI)] = vm.v_max;
        ub[r(row::V_LO)] = 0.0;
        ub[r(row::A_HI)] = bi.accel.1;
        ub[r(row::A_LO)] = -bi.accel.0;
        ub[r(row::B_HI)] = vm.b_max;
        ub[r(row::B_LO)] = 0.0;
        ub[r(row::U_HI)] = vm.u_max;
        ub[r(row::U_LO)] = 0.0;
        if rows.jerk {
            ub[r(row::JERK_HI)] = bi.jerk.1;
            ub[r(row::JERK_LO)] = bi.jerk.0;
        }
        if rows.slacks {
            ub[r(rows.sl_lo())] = 0.0;
            ub[r(rows.su_lo())] = 0.0;
        }
        if rows.regen {
            ub[r(rows.regen())] = regen_power;
        }
    }
}

/// The values of the kinematics and the stage rows at `x` with its stage evaluation `e`, from
/// the fixed start (s0, v0); stage 0's jerk rows read A_0 - `a_ref`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn row_values<L: StageLayout>(
    lay: L,
    dt: f64,
    time_headway: f64,
    (s0, v0): (f64, f64),
    a_ref: f64,
    x: &[f64],
    e: &[StageEval],
    val: &mut [f64],
) {
    let (n, rows) = (lay.n(), lay.stage_rows());
    for i in 0..n - 1 {
        let (s_i, v_i) = if i == 0 { (s0, v0) } else { (x[lay.s(i)], x[lay.v(i)]) };
        val[i] = x[lay.s(i + 1)] - s_i - 0.5 * dt * (v_i + x[lay.v(i + 1)]);
    }
    let e0 = e[0];
    val[lay.row0(row::A_HI0)] = e0.a;
    val[lay.row0(row::A_LO0)] = -e0.a;
    val[lay.row0(row::B_HI0)] = e0.b;
    val[lay.row0(row::B_LO0)] = -e0.b;
    val[lay.row0(row::U_HI0)] = e0.u;
    val[lay.row0(row::U_LO0)] = -e0.u - e0.r_t;
    if rows.jerk {
        val[lay.row0(row::J_HI0)] = e0.a - a_ref;
        val[lay.row0(row::J_LO0)] = a_ref - e0.a;
    }
    if rows.regen {
        val[lay.row0(rows.regen0())] = -e0.v * e0.u;
    }
    for i in 1..n {
        let s = e[i];
        let r = |k| lay.row(i, k);
        let sv = x[lay.s(i)] + time_headway * s.v;
        let (sl, su) = if rows.slacks { (x[lay.sl(i)], x[lay.su(i)]) } else { (0.0, 0.0) };
        val[r(row::GAP_LO)] = sv - sl;
        val[r(row::GAP_HI)] = -sv - su;
        val[r(row::V_HI)] = s.v;
        val[r(row::V_LO)] = -s.v;
        val[r(row::A_HI)] = s.a;
        val[r(row::A_LO)] = -s.a;
        val[r(row::B_HI)] = s.b;
        val[r(row::B_LO)] = -s.b;
        val[r(row::U_HI)] = s.u;
        val[r(row::U_LO)] = -s.u - s.r_t;
        if rows.jerk {
            val[r(row::JERK_HI)] = s.a - e[i - 1].a;
            val[r(row::JERK_LO)] = e[i - 1].a - s.a;
        }
        if rows.slacks {
            val[r(rows.sl_lo())] = -sl;
            val[r(rows.su_lo())] = -su;
        }
        if rows.regen {
            val[r(rows.regen())] = -s.v * s.u;
        }
    }
}

/// The traction rows' nonlinear Jacobian entries of a stage i >= 1: d U_i / d V_i in the rows
/// (U_HI, U_LO), and with a grade read at the positions d U_i / d S_i; with regen, the power
/// row's entries.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct TractionSlots {
    /// A slots of d U_i / d V_i (upper row, lower row).
    pub dv: (usize, usize),
    /// A slots of d U_i / d S_i (upper row, lower row), if U depends on S_i.
    pub ds: Option<(usize, usize)>,
    /// A slots of the regen power row's d/dV_i, d/dV_{i+1}, d/dB_i (with regen).
    pub power: Option<[usize; 3]>,
}

/// The table's nonlinear Jacobian entries: the traction rows' of stages 1..n, and with regen
/// the power row's d/dV_1, d/dB_0 at stage 0 (V_0 = v0 is the problem's, so they change
/// from plan to plan).
#[derive(Debug, Clone, Default)]
pub(crate) struct TractionPattern {
    /// Stages 1..n.
    pub stages: Vec<TractionSlots>,
    /// Stage 0's power row (with regen).
    pub power0: Option<(usize, usize)>,
}

/// Pushes the Jacobian pattern of the kinematics and the stage rows, with the values of their
/// constant entries (the traction rows' d/dV_i and d/dS_i as 0, to be written by
/// [`write_traction_jacobian`]). `traction_ds`: U depends on S_i (a grade read at the
/// positions). Returns the handles of the nonlinear entries, for [`traction_slots`].
pub(crate) fn push_pattern<L: StageLayout>(
    lay: L,
    dt: f64,
    time_headway: f64,
    traction_ds: bool,
    at: &mut Triplets,
) -> TractionPattern {
    let (n, rows, th) = (lay.n(), lay.stage_rows(), time_headway);
    for i in 0..n - 1 {
        at.push(i, lay.s(i + 1), 1.0);
        if i > 0 {
            at.push(i, lay.s(i), -1.0);
            at.push(i, lay.v(i), -0.5 * dt);
        }
        at.push(i, lay.v(i + 1), -0.5 * dt);
    }
    let inv = 1.0 / dt;
    // Stage 0: V_0 is fixed, so A_0 = (V_1 - v0) / dt and U_0 depends on V_1 and B_0 alone.
    at.push(lay.row0(row::A_HI0), lay.v(1), inv);
    at.push(lay.row0(row::A_LO0), lay.v(1), -inv);
    at.push(lay.row0(row::B_HI0), lay.b(0), 1.0);
    at.push(lay.row0(row::B_LO0), lay.b(0), -1.0);
    at.push(lay.row0(row::U_HI0), lay.v(1), inv);
    at.push(lay.row0(row::U_HI0), lay.b(0), 1.0);
    at.push(lay.row0(row::U_LO0), lay.v(1), -inv);
    at.push(lay.row0(row::U_LO0), lay.b(0), -1.0);
    if rows.jerk {
        at.push(lay.row0(row::J_HI0), lay.v(1), inv);
        at.push(lay.row0(row::J_LO0), lay.v(1), -inv);
    }
    let power0 = rows.regen.then(|| {
        let r = lay.row0(rows.regen0());
        (at.push(r, lay.v(1), 0.0), at.push(r, lay.b(0), 0.0))
    });
    let mut handles = Vec::with_capacity(n - 1);
    for i in 1..n {
        let row = |k| lay.row(i, k);
        for (k, sign) in [(row::GAP_LO, 1.0), (row::GAP_HI, -1.0)] {
            at.push(row(k), lay.s(i), sign);
            at.push(row(k), lay.v(i), sign * th);
        }
        if rows.slacks {
            at.push(row(row::GAP_LO), lay.sl(i), -1.0);
            at.push(row(row::GAP_HI), lay.su(i), -1.0);
            at.push(row(rows.sl_lo()), lay.sl(i), -1.0);
            at.push(row(rows.su_lo()), lay.su(i), -1.0);
        }
        at.push(row(row::V_HI), lay.v(i), 1.0);
        at.push(row(row::V_LO), lay.v(i), -1.0);
        for (k, sign) in [(row::A_HI, 1.0), (row::A_LO, -1.0)] {
            at.push(row(k), lay.v(i + 1), sign * inv);
            at.push(row(k), lay.v(i), -sign * inv);
        }
        at.push(row(row::B_HI), lay.b(i), 1.0);
        at.push(row(row::B_LO), lay.b(i), -1.0);
        let mut traction = [(0, None); 2];
        for (t, (k, sign)) in [(row::U_HI, 1.0), (row::U_LO, -1.0)].into_iter().enumerate() {
            at.push(row(k), lay.v(i + 1), sign * inv);
            at.push(row(k), lay.b(i), sign);
            let dv = at.push(row(k), lay.v(i), -sign * inv);
            let ds = traction_ds.then(|| at.push(row(k), lay.s(i), 0.0));
            traction[t] = (dv, ds);
        }
        if rows.jerk {
            // A_i - A_{i-1} = (V_{i+1} - 2 V_i + V_{i-1}) / dt, V_0 fixed.
            for (k, sign) in [(row::JERK_HI, 1.0), (row::JERK_LO, -1.0)] {
                at.push(row(k), lay.v(i + 1), sign * inv);
                at.push(row(k), lay.v(i), -2.0 * sign * inv);
                if i > 1 {
                    at.push(row(k), lay.v(i - 1), sign * inv);
                }
            }
        }
        let power = rows.regen.then(|| {
            let r = row(rows.regen());
            [at.push(r, lay.v(i), 0.0), at.push(r, lay.v(i + 1), 0.0), at.push(r, lay.b(i), 0.0)]
        });
        let [(hi, hi_s), (lo, lo_s)] = traction;
        handles.push(TractionSlots { dv: (hi, lo), ds: hi_s.zip(lo_s), power });
    }
    TractionPattern { stages: handles, power0 }
}

/// The traction rows' handles of [`push_pattern`] as slots of the assembled matrix (`slot`
/// from [`Triplets::to_csc`]).
pub(crate) fn traction_slots(handles: &TractionPattern, slot: &[usize]) -> TractionPattern {
    let stages = handles
        .stages
        .iter()
        .map(|h| TractionSlots {
            dv: (slot[h.dv.0], slot[h.dv.1]),
            ds: h.ds.map(|(hi, lo)| (slot[hi], slot[lo])),
            power: h.power.map(|p| p.map(|k| slot[k])),
        })
        .collect();
    TractionPattern { stages, power0: handles.power0.map(|(v, b)| (slot[v], slot[b])) }
}

/// Writes the nonlinear rows' entries at the evaluation `e`: d U_i / d V_i = -1/dt + 2 k1 V_i
/// in the traction rows of stages 1..n (the lower row's less r_T'(V_i)), d U_i / d S_i =
/// `u_s(i)` where U depends on S_i, and the regen power rows' -d(V_i U_i).
pub(crate) fn write_traction_jacobian(
    slots: &TractionPattern,
    e: &[StageEval],
    dt: f64,
    k1: f64,
    u_s: impl Fn(usize) -> f64,
    a: &mut CscMatrix<f64>,
) {
    let inv = 1.0 / dt;
    for (k, t) in slots.stages.iter().enumerate() {
        let i = k + 1;
        let s = e[i];
        let d = -inv + 2.0 * k1 * s.v;
        a.nzval[t.dv.0] = d;
        a.nzval[t.dv.1] = -d - s.r_t_v;
        if let Some((hi, lo)) = t.ds {
            let u_s = u_s(i);
            a.nzval[hi] = u_s;
            a.nzval[lo] = -u_s;
        }
        if let Some([pv, pn, pb]) = t.power {
            a.nzval[pv] = -(s.u + s.v * d);
            a.nzval[pn] = -s.v * inv;
            a.nzval[pb] = -s.v;
        }
    }
    if let Some((pn, pb)) = slots.power0 {
        a.nzval[pn] = -e[0].v * inv;
        a.nzval[pb] = -e[0].v;
    }
}

/// The regen rows' part of the Lagrangian's Hessian at stage i >= 1 beyond the traction
/// rows' net multiplier (which weighs U's 2 k1): the torque row's -z r_T''(V_i) and the
/// power row's z times the Hessian of -V_i U_i, as the (V_i, V_i), (V_i, V_{i+1}) and
/// (V_i, B_i) entries (with regen; U's other second derivatives are 0).
pub(crate) fn regen_hessian<L: StageLayout>(lay: L, e: &StageEval, dt: f64, k1: f64, z: &[f64], i: usize) -> [f64; 3] {
    let rows = lay.stage_rows();
    debug_assert!(rows.regen && i >= 1);
    let (z_t, z_p) = (z[lay.u_rows(i).1], z[lay.row(i, rows.regen())]);
    let pdu = -1.0 / dt + 2.0 * k1 * e.v;
    [-z_t * e.r_t_vv - z_p * (2.0 * pdu + 2.0 * k1 * e.v), -z_p / dt, -z_p]
}

/// The traction rows' net multiplier z_U_hi - z_U_lo at stage i: U's curvature enters the
/// Lagrangian's Hessian weighted by it (the other rows of the table are linear).
pub(crate) fn traction_multiplier<L: StageLayout>(lay: L, z: &[f64], i: usize) -> f64 {
    let (hi, lo) = lay.u_rows(i);
    z[hi] - z[lo]
}

/// The band's exact L1 penalty at stage i >= 1: `below` per metre of sl_i, `above` per metre
/// of su_i.
pub(crate) fn band_penalty<L: StageLayout>(lay: L, (below, above): (f64, f64), x: &[f64], i: usize) -> f64 {
    below * x[lay.sl(i)] + above * x[lay.su(i)]
}

/// The penalty's gradient in the slacks (with slacks).
pub(crate) fn band_penalty_gradient<L: StageLayout>(lay: L, (below, above): (f64, f64), g: &mut [f64]) {
    for i in 1..lay.n() {
        g[lay.sl(i)] = below;
        g[lay.su(i)] = above;
    }
}

/// The gap rows' and the slack rows' multipliers made consistent with the penalties
/// (`below`, `above`): the gap rows' within [0, penalty], the slack rows' the rest, so that
/// the slacks' stationarity holds exactly. `terminal`: a row that shares the last stage's
/// slack below d_min (the horizon's softened terminal condition) and the penalty with it.
pub(crate) fn clean_band_multipliers<L: StageLayout>(
    lay: L,
    (below, above): (f64, f64),
    terminal: Option<usize>,
    z: &mut [f64],
) {
    let rows = lay.stage_rows();
    for i in 1..lay.n() {
        let (glo, ghi) = (lay.row(i, row::GAP_LO), lay.row(i, row::GAP_HI));
        z[glo] = z[glo].clamp(0.0, below);
        z[ghi] = z[ghi].clamp(0.0, above);
        let mut shared = z[glo];
        if let Some(t) = terminal.filter(|_| i == lay.n() - 1) {
            z[t] = z[t].clamp(0.0, below - z[glo]);
            shared += z[t];
        }
        z[lay.row(i, rows.sl_lo())] = below - shared;
        z[lay.row(i, rows.su_lo())] = above - z[ghi];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A horizon-like layout: B_0, then S_i, V_i, B_i (and sl_i, su_i) a stage, V_n last.
    #[derive(Debug, Clone, Copy)]
    struct TestLayout {
        n: usize,
        rows: StageRows,
    }

    impl StageLayout for TestLayout {
        fn shape(self) -> StageShape {
            StageShape { n: self.n, rows: self.rows, lead: 1, width: 3 + 2 * usize::from(self.rows.slacks) }
        }
    }

    /// The stage quantities at `x` as the models evaluate them: A_i = (V_{i+1} - V_i) / dt and
    /// U_i = A_i + B_i + k1 V_i^2 + `grade` (a grade part fixed per stage); with regen a
    /// smooth stand-in for the regen torque limit, r_T(V) = 0.5 + 0.01 V^2 (the model's own
    /// is tested in `ev`).
    fn evaluate(lay: TestLayout, dt: f64, k1: f64, grade: f64, (v0, x): (f64, &[f64])) -> Vec<StageEval> {
        (0..lay.n)
            .map(|i| {
                let v = if i == 0 { v0 } else { x[lay.v(i)] };
                let (a, b) = ((x[lay.v(i + 1)] - v) / dt, x[lay.b(i)]);
                let (r_t, r_t_v) = if lay.rows.regen { (0.5 + 0.01 * v * v, 0.02 * v) } else { (0.0, 0.0) };
                StageEval { v, a, b, u: a + b + k1 * v * v + grade, r_t, r_t_v, ..StageEval::default() }
            })
            .collect()
    }

    proptest! {
        /// The table's Jacobian (its pattern's constant entries and the traction rows' written
        /// ones) is the derivative of its row values, at random points of random layouts.
        #[test]
        fn the_jacobian_is_the_rows_derivative(
            n in 2usize..7,
            jerk in any::<bool>(),
            slacks in any::<bool>(),
            regen in any::<bool>(),
            xs in proptest::collection::vec(-5.0f64..30.0, 40),
            dt in 0.05f64..0.5,
            th in 0.0f64..3.0,
            k1 in 0.0f64..2e-3,
            grade in -0.5f64..0.5,
            (s0, v0, a_ref) in (-100.0f64..100.0, 0.0f64..30.0, -3.0f64..2.0),
        ) {
            let lay = TestLayout { n, rows: StageRows { jerk, slacks, floor: false, regen } };
            let (nv, nr) = (lay.vars(), lay.table_rows());
            let x: Vec<f64> = xs.iter().cycle().take(nv).copied().collect();
            let mut at = Triplets::new(nr, nv);
            let handles = push_pattern(lay, dt, th, false, &mut at);
            let (mut a, slot) = at.to_csc();
            let slots = traction_slots(&handles, &slot);
            write_traction_jacobian(&slots, &evaluate(lay, dt, k1, grade, (v0, &x)), dt, k1, |_| 0.0, &mut a);
            let values = |x: &[f64]| {
                let mut val = vec![0.0; nr];
                row_values(lay, dt, th, (s0, v0), a_ref, x, &evaluate(lay, dt, k1, grade, (v0, x)), &mut val);
                val
            };
            let h = 1e-6;
            for j in 0..nv {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[j] += h;
                xm[j] -= h;
                let (vp, vm) = (values(&xp), values(&xm));
                let mut column = vec![0.0; nr];
                for k in a.colptr[j]..a.colptr[j + 1] {
                    column[a.rowval[k]] = a.nzval[k];
                }
                for r in 0..nr {
                    let fd = (vp[r] - vm[r]) / (2.0 * h);
                    prop_assert!((column[r] - fd).abs() <= 1e-5 * (1.0 + fd.abs()),
                        "row {r}, column {j}: {} against {fd} ({lay:?})", column[r]);
                }
            }
        }
    }

    #[test]
    fn each_row_has_its_own_place_in_a_stage() {
        for flags in 0..16u8 {
            let rows = StageRows {
                jerk: flags & 1 != 0,
                slacks: flags & 2 != 0,
                floor: flags & 4 != 0,
                regen: flags & 8 != 0,
            };
            let mut stage = vec![row::GAP_LO, row::GAP_HI, row::V_HI, row::V_LO, row::A_HI, row::A_LO];
            stage.extend([row::B_HI, row::B_LO, row::U_HI, row::U_LO]);
            let mut stage0 = vec![row::A_HI0, row::A_LO0, row::B_HI0, row::B_LO0, row::U_HI0, row::U_LO0];
            if rows.jerk {
                stage.extend([row::JERK_HI, row::JERK_LO]);
                stage0.extend([row::J_HI0, row::J_LO0]);
            }
            if rows.slacks {
                stage.extend([rows.sl_lo(), rows.su_lo()]);
            }
            if rows.floor {
                stage.extend([rows.floor(), rows.floor() + 1]);
                stage0.extend([rows.floor0(), rows.floor0() + 1]);
            }
            if rows.regen {
                stage.push(rows.regen());
                stage0.push(rows.regen0());
            }
            for (places, count) in [(stage, rows.count()), (stage0, rows.count0())] {
                let mut sorted = places.clone();
                sorted.sort_unstable();
                assert_eq!(sorted, (0..count).collect::<Vec<_>>(), "{rows:?}: {places:?}");
            }
        }
    }
}
