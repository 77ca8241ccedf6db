//! The equality QP's KKT system solved stage by stage: a frontal LU along the horizon, in
//! the Riccati recursion's elimination order. Each stage's small dense front is factored
//! with row pivoting, so the factors need no regularisation.
//!
//! A horizon's KKT matrix couples each stage only with its neighbours. Each variable and each
//! row belongs to a stage (a kinematic row to the stage of the position it defines).
//! - From the last stage back, a stage's front holds its live unknowns (variables and active
//!   rows; an inactive row's multiplier is zero) and what the stage after it left over.
//! - All of it is eliminated but the "ports", the unknowns that reach back to the stage
//!   before (its speed and its kinematic row). The Schur complement on the ports goes into
//!   the front of the stage before, like the cost-to-go of a Riccati recursion.
//! - An unknown whose pivot is zero within its front is delayed to the next front, the way a
//!   multifrontal solver delays pivots. For example, the gap held on a stage whose speed is
//!   at its bound pins the position twice, and only the stages before can meet that (a
//!   Riccati recursion carries it as a state constraint).
//! - A variable pinned by an active simple bound (a brake off, a slack at zero) is solved
//!   outside the fronts, with its row. That halves the fronts.
//! - At stage 0 nothing is left to delay to. A front still singular there means dependent
//!   active rows: what is left gets the sparse LDL^T's regularisation, and the caller refines
//!   on the exact K. If even that fails, the caller uses its regularised LDL^T.
//! - A correction pass of the active set changes a few rows and keeps K's other values, so
//!   the fronts after the last changed stage are kept.
//!
//! The regularised sparse LDL^T alone pivots active rows on -1e-9 and carries pivots of
//! 1e9-1e11 through the whole horizon. At N = 1000 its first solve was ~3e-4 off, and each
//! solve needed 1-2 refinement steps. A front's pivots are its own entries, so round-off
//! stays at the scale of the stage.

use clarabel::algebra::CscMatrix;

use crate::solver::settings::KktSettings;
use crate::sparse::Ragged;

const NONE: usize = usize::MAX;

/// An entry of K's upper triangle: its slot in K's values and its two KKT indices (u32: the
/// lists are read in every factorisation, and at N = 1000 their size is what costs).
type Entry = (u32, u32, u32);

fn entry((slot, i, j): (usize, usize, usize)) -> Entry {
    (slot as u32, i as u32, j as u32)
}

/// One stage's front after its elimination: where its parts are stored.
#[derive(Debug, Clone, Copy, Default)]
struct Front {
    /// Size, and pivots taken (the last `size - pivots` rows and columns are passed on).
    size: usize,
    pivots: usize,
    /// Offsets of its rows' and columns' KKT indices (pivot order), of its matrix (LU in
    /// the leading block, L21 and U12 beside it, the Schur complement after), and of the
    /// forward solve's intermediate vector.
    index: usize,
    matrix: usize,
    y: usize,
    /// Whether it had to be regularised (dependent active rows).
    regularised: bool,
}

/// The stage structure of one KKT pattern and the factors of its last factorisation.
pub(crate) struct StageKkt {
    stages: usize,
    /// KKT indices (variables first, then rows) of each stage: `members[member_start[s]..]`.
    members: Vec<usize>,
    member_start: Vec<usize>,
    nv: usize,
    /// Entries between stage s and s + 1: (slot, index in s, index in s + 1).
    coupling: Ragged<Entry>,
    /// The entries a stage's front assembles (within the stage, and with the next one):
    /// those between variables, and those of each row (`row_entries[a..b]` for its
    /// (row, a, b)), so that inactive rows cost nothing.
    front_vars: Ragged<Entry>,
    front_rows: Ragged<(u32, u32, u32)>,
    row_entries: Vec<Entry>,
    /// Off-diagonal entries of each KKT index's row and column: (slot, other index).
    adjacent: Ragged<(u32, u32)>,
    /// Slot of each index's diagonal entry (NONE if it has none).
    diagonal: Vec<usize>,
    /// Per factorisation: whether a KKT index is in a front (variables and active rows, but
    /// the pairs below).
    live: Vec<bool>,
    /// Whether an index is an active row or a variable (in a front or pinned).
    present: Vec<bool>,
    /// Variables pinned by an active simple bound, solved outside the fronts: (variable,
    /// row, coefficient, diagonal), and each one's other entries with present indices
    /// (`pinned_adjacent[pinned_start[k]..pinned_start[k + 1]]`: index, value).
    pinned: Vec<(usize, usize, f64, f64)>,
    pinned_adjacent: Vec<(usize, f64)>,
    pinned_start: Vec<usize>,
    /// Whether a variable is pinned.
    is_pinned: Vec<bool>,
    /// Whether an index is a port of its stage (it meets a live index of the stage before).
    port: Vec<bool>,
    fronts: Vec<Front>,
    /// Rows' and columns' KKT indices of every front, in pivot order.
    rows: Vec<usize>,
    cols: Vec<usize>,
    matrix: Vec<f64>,
    /// Work: position of a KKT index in the front being built, as a row and as a column.
    row_pos: Vec<u32>,
    col_pos: Vec<u32>,
    /// Work for a solve: the intermediate vectors, the solution.
    y: Vec<f64>,
    x: Vec<f64>,
    /// Each pinned variable's right-hand side after the pinned columns moved.
    pinned_rhs: Vec<f64>,
    /// Fronts the last factorisation had to regularise.
    pub regularised: usize,
    /// The stage of each KKT index.
    stage_of: Vec<usize>,
    /// Whether the fronts hold a complete factorisation (a later one may reuse them).
    complete: bool,
    /// A pivot is taken as zero below this, relative to the largest entry of its front
    /// (`KktSettings::pivot_floor`).
    pivot_floor: f64,
    /// Unknowns a front may pass on beyond its ports (`KktSettings::max_delayed_pivots`).
    max_delayed: usize,
}

impl StageKkt {
    /// The stage structure of the KKT matrix `kkt` (upper triangle, variables then rows),
    /// given the stage of every variable and of every row. None if the pattern couples
    /// stages that are not neighbours. `settings` gives the pivoting's floor and delays.
    pub fn new(kkt: &CscMatrix<f64>, var_stage: &[usize], row_stage: &[usize], settings: &KktSettings) -> Option<Self> {
        let nv = var_stage.len();
        let dim = nv + row_stage.len();
        if kkt.n != dim || kkt.nzval.len() >= u32::MAX as usize {
            return None;
        }
        let stage_of: Vec<usize> = var_stage.iter().chain(row_stage).copied().collect();
        let stages = stage_of.iter().copied().max()? + 1;
        let mut by_stage = vec![Vec::new(); stages];
        for (g, &s) in stage_of.iter().enumerate() {
            by_stage[s].push(g);
        }
        let mut member_start = vec![0];
        let mut members = Vec::with_capacity(dim);
        for b in &by_stage {
            members.extend_from_slice(b);
            member_start.push(members.len());
        }
        let mut inner = vec![Vec::new(); stages];
        let mut coupling = vec![Vec::new(); stages];
        let mut adjacent = vec![Vec::new(); dim];
        let mut diagonal = vec![NONE; dim];
        for col in 0..dim {
            for slot in kkt.colptr[col]..kkt.colptr[col + 1] {
                let row = kkt.rowval[slot];
                if row == col {
                    diagonal[row] = slot;
                } else {
                    adjacent[row].push((slot, col));
                    adjacent[col].push((slot, row));
                }
                let (br, bc) = (stage_of[row], stage_of[col]);
                if br == bc {
                    inner[br].push((slot, row, col));
                } else if br + 1 == bc {
                    coupling[br].push((slot, row, col));
                } else if bc + 1 == br {
                    coupling[bc].push((slot, col, row));
                } else {
                    return None;
                }
            }
        }
        let (mut front_vars, mut front_rows, mut row_entries) =
            (vec![Vec::new(); stages], vec![Vec::new(); stages], Vec::new());
        for st in 0..stages {
            let mut of_row: Vec<(usize, (usize, usize, usize))> = Vec::new();
            for &e in inner[st].iter().chain(coupling[st].iter()) {
                match (e.1 >= nv, e.2 >= nv) {
                    (false, false) => front_vars[st].push(e),
                    (true, _) => of_row.push((e.1, e)),
                    (false, true) => of_row.push((e.2, e)),
                }
            }
            of_row.sort_by_key(|&(g, _)| g);
            for chunk in of_row.chunk_by(|a, b| a.0 == b.0) {
                let a = row_entries.len();
                row_entries.extend(chunk.iter().map(|&(_, e)| e));
                front_rows[st].push((chunk[0].0, a, row_entries.len()));
            }
        }
        Some(StageKkt {
            front_vars: Ragged::from(front_vars.into_iter().map(|l| l.into_iter().map(entry).collect()).collect()),
            front_rows: Ragged::from(
                front_rows
                    .into_iter()
                    .map(|l| l.into_iter().map(|(g, a, b)| (g as u32, a as u32, b as u32)).collect())
                    .collect(),
            ),
            row_entries: row_entries.into_iter().map(entry).collect(),
            stages,
            members,
            member_start,
            nv,
            coupling: Ragged::from(coupling.iter().map(|l| l.iter().copied().map(entry).collect()).collect()),
            adjacent: Ragged::from(
                adjacent.into_iter().map(|l| l.into_iter().map(|(a, b)| (a as u32, b as u32)).collect()).collect(),
            ),
            diagonal,
            live: vec![false; dim],
            present: vec![false; dim],
            pinned: Vec::new(),
            pinned_adjacent: Vec::new(),
            pinned_start: vec![0],
            is_pinned: vec![false; nv],
            port: vec![false; dim],
            fronts: vec![Front::default(); stages],
            rows: Vec::with_capacity(2 * dim),
            cols: Vec::with_capacity(2 * dim),
            matrix: Vec::new(),
            row_pos: vec![u32::MAX; dim],
            col_pos: vec![u32::MAX; dim],
            y: vec![0.0; dim],
            x: vec![0.0; dim],
            pinned_rhs: Vec::new(),
            regularised: 0,
            stage_of,
            complete: false,
            pivot_floor: settings.pivot_floor,
            max_delayed: settings.max_delayed_pivots,
        })
    }

    /// Factors K (its values in `kkt`, the rows marked `active`; an inactive row's column
    /// holds only its -1). What is still singular at stage 0 (dependent active rows) gets
    /// `regularisation` on its diagonal. False if even then a pivot is zero.
    /// With `from`, K's values are those of the last factorisation and its active rows
    /// changed only in stages before `from` (see [`StageKkt::first_front_changed`]): the
    /// fronts after it are kept, as they depend only on the stages from theirs on. A
    /// correction pass of the active set that moves a row at stage k then refactors k + 1
    /// stages, not the horizon.
    pub fn factor(&mut self, kkt: &CscMatrix<f64>, active: &[bool], regularisation: f64, from: Option<usize>) -> bool {
        self.set_live(kkt, active);
        let start = match from {
            Some(f) if self.complete && f + 1 < self.stages => f,
            _ => self.stages - 1,
        };
        self.complete = false;
        let (mut y, mut last) = (0, None::<Front>);
        if start + 1 < self.stages {
            // The fronts are stored from the last stage back: cut after front start + 1's.
            let f = self.fronts[start];
            self.rows.truncate(f.index);
            self.cols.truncate(f.index);
            self.matrix.truncate(f.matrix);
            (y, last) = (f.y, Some(self.fronts[start + 1]));
        } else {
            self.rows.clear();
            self.cols.clear();
            self.matrix.clear();
        }
        for s in (0..=start).rev() {
            let index = self.rows.len();
            let members = self.member_start[s]..self.member_start[s + 1];
            // The front's order: the stage's own unknowns but its ports, then what the stage
            // after passed on, then the ports (never eliminated here).
            for pass in [false, true] {
                if pass {
                    if let Some(f) = last {
                        let (a, b) = (f.index + f.pivots, f.index + f.size);
                        self.rows.extend_from_within(a..b);
                        self.cols.extend_from_within(a..b);
                    }
                }
                for k in members.clone() {
                    let g = self.members[k];
                    if self.live[g] && self.port[g] == pass {
                        self.rows.push(g);
                        self.cols.push(g);
                    }
                }
            }
            let size = self.rows.len() - index;
            let ports = self.members[members].iter().filter(|&&g| self.live[g] && self.port[g]).count();
            let eliminable = size - ports;
            for k in 0..size {
                self.row_pos[self.rows[index + k]] = k as u32;
                self.col_pos[self.cols[index + k]] = k as u32;
            }
            let matrix = self.matrix.len();
            self.matrix.resize(matrix + size * size, 0.0);
            let a = &mut self.matrix[matrix..];
            // Entries between variables, then those of each active row (most rows are not).
            let by_row = &self.front_rows[s];
            let rows = by_row
                .iter()
                .filter(|&&(g, ..)| self.live[g as usize])
                .flat_map(|&(_, a, b)| &self.row_entries[a as usize..b as usize]);
            let mut stale = false;
            for &(slot, i, j) in self.front_vars[s].iter().chain(rows) {
                let (slot, i, j) = (slot as usize, i as usize, j as usize);
                if !self.live[i] || !self.live[j] {
                    continue;
                }
                // Both ends must be in this front. A front kept from the last factorisation
                // may have eliminated an index that the changed rows now reach (its ports
                // were decided on the old rows): then every front is redone.
                let here = |x: usize| {
                    let k = self.row_pos[x] as usize;
                    k < size && self.rows[index + k] == x
                };
                if !here(i) || !here(j) {
                    stale = true;
                    break;
                }
                let v = kkt.nzval[slot];
                a[self.row_pos[i] as usize * size + self.col_pos[j] as usize] += v;
                if i != j {
                    a[self.row_pos[j] as usize * size + self.col_pos[i] as usize] += v;
                }
            }
            if stale {
                return from.is_some() && self.factor(kkt, active, regularisation, None);
            }
            if let Some(f) = last {
                // The Schur complement the front after left.
                let (p, n) = (f.pivots, f.size);
                let (before, now) = self.matrix.split_at_mut(matrix);
                let schur = &before[f.matrix..f.matrix + n * n];
                for r in p..n {
                    let ar = self.row_pos[self.rows[f.index + r]] as usize;
                    for c in p..n {
                        now[ar * size + self.col_pos[self.cols[f.index + c]] as usize] += schur[r * n + c];
                    }
                }
            }
            let a = &mut self.matrix[matrix..];
            let floor = self.pivot_floor * a[..size * size].iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let (rows, cols) = (&mut self.rows[index..], &mut self.cols[index..]);
            let mut pivots = partial_lu(a, size, 0, eliminable, rows, cols, floor);
            let mut regularised = false;
            // Pivots left with nothing to delay them to (stage 0), or delays piling up:
            // dependent active rows. Regularise what is left, as the sparse LDL^T would the
            // whole matrix; the caller's refinement on the exact K does the rest.
            if pivots < eliminable && (s == 0 || size - pivots > ports + self.max_delayed) {
                for i in pivots..eliminable {
                    for j in pivots..eliminable {
                        if rows[i] == cols[j] {
                            a[i * size + j] += if rows[i] < self.nv { regularisation } else { -regularisation };
                        }
                    }
                }
                regularised = true;
                pivots = partial_lu(a, size, pivots, eliminable, rows, cols, 0.0);
                if pivots < eliminable {
                    return false;
                }
            }
            let front = Front { size, pivots, index, matrix, y, regularised };
            y += pivots;
            self.fronts[s] = front;
            last = Some(front);
        }
        self.regularised = self.fronts.iter().filter(|f| f.regularised).count();
        self.complete = true;
        true
    }

    /// The first front (from the last stage back) a factorisation must redo when the active
    /// rows change from `old` to `new` and K's values do not: a row's change reaches its
    /// stage's front and, through the ports, the next stage's.
    pub fn first_front_changed(&self, old: &[bool], new: &[bool]) -> usize {
        let changed = old.iter().zip(new).enumerate().filter(|(_, (a, b))| a != b);
        let last = changed.map(|(r, _)| self.stage_of[self.nv + r]).max().unwrap_or(0);
        (last + 1).min(self.stages - 1)
    }

    /// b = K^-1 b with the last factors (full KKT indexing; an inactive row's unknown is
    /// minus its right-hand side, its equation being -y = b).
    pub fn solve(&mut self, b: &mut [f64]) {
        // Pinned variables first, from their rows; their columns moved to the right (b's
        // entries are updated in place from here on: a row's is read only once it is final).
        for (k, &(v, r, c, _)) in self.pinned.iter().enumerate() {
            let xv = b[r] / c;
            self.x[v] = xv;
            for &(other, value) in &self.pinned_adjacent[self.pinned_start[k]..self.pinned_start[k + 1]] {
                b[other] -= value * xv;
            }
        }
        self.pinned_rhs.clear();
        for &(v, ..) in &self.pinned {
            self.pinned_rhs.push(b[v]);
        }
        // Forward, from the last stage: y = L^-1 b on a front's pivot rows, and its other
        // rows' right-hand side updated for the front before.
        for s in (0..self.stages).rev() {
            let f = self.fronts[s];
            let (n, p) = (f.size, f.pivots);
            let a = &self.matrix[f.matrix..f.matrix + n * n];
            let rows = &self.rows[f.index..f.index + n];
            let y = &mut self.y[f.y..f.y + p];
            for k in 0..p {
                let mut acc = b[rows[k]];
                for j in 0..k {
                    acc -= a[k * n + j] * y[j];
                }
                y[k] = acc;
            }
            for r in p..n {
                let mut acc = 0.0;
                for j in 0..p {
                    acc += a[r * n + j] * y[j];
                }
                b[rows[r]] -= acc;
            }
        }
        // Back, from stage 0: a front's passed-on unknowns were solved by the fronts before.
        for s in 0..self.stages {
            let f = self.fronts[s];
            let (n, p) = (f.size, f.pivots);
            let a = &self.matrix[f.matrix..f.matrix + n * n];
            let cols = &self.cols[f.index..f.index + n];
            let y = &self.y[f.y..f.y + p];
            for k in (0..p).rev() {
                let mut acc = y[k];
                for j in k + 1..n {
                    acc -= a[k * n + j] * self.x[cols[j]];
                }
                self.x[cols[k]] = acc / a[k * n + k];
            }
        }
        // A pinned row's multiplier from its variable's stationarity.
        for (k, &(v, r, c, kvv)) in self.pinned.iter().enumerate() {
            let mut acc = self.pinned_rhs[k] - kvv * self.x[v];
            for &(other, value) in &self.pinned_adjacent[self.pinned_start[k]..self.pinned_start[k + 1]] {
                if !(other < self.nv && self.is_pinned[other]) {
                    acc -= value * self.x[other];
                }
            }
            self.x[r] = acc / c;
        }
        for (g, out) in b.iter_mut().enumerate() {
            *out = if self.present[g] { self.x[g] } else { -*out };
        }
    }

    /// Which indices take part (every variable, and the active rows), which of them are
    /// pinned pairs (an active row with a single entry, on a variable: a simple bound held,
    /// a brake off or a slack at zero, 2-4 a stage), and which are ports. A pinned pair is
    /// solved outside the fronts (the variable from its row, the row's multiplier from the
    /// variable's stationarity), which halves their size.
    fn set_live(&mut self, kkt: &CscMatrix<f64>, active: &[bool]) {
        let nv = self.nv;
        for (g, present) in self.present.iter_mut().enumerate() {
            *present = g < nv || active[g - nv];
        }
        self.live.copy_from_slice(&self.present);
        self.is_pinned.iter_mut().for_each(|p| *p = false);
        self.pinned.clear();
        self.pinned_adjacent.clear();
        self.pinned_start.truncate(1);
        for r in nv..self.live.len() {
            if !self.present[r] || self.adjacent[r].len() != 1 {
                continue;
            }
            let (slot, v) = (self.adjacent[r][0].0 as usize, self.adjacent[r][0].1 as usize);
            let c = kkt.nzval[slot];
            if v >= nv || self.is_pinned[v] || c == 0.0 {
                continue;
            }
            self.is_pinned[v] = true;
            self.live[v] = false;
            self.live[r] = false;
            let kvv = if self.diagonal[v] == NONE { 0.0 } else { kkt.nzval[self.diagonal[v]] };
            self.pinned.push((v, r, c, kvv));
            for &(slot, other) in &self.adjacent[v] {
                let (slot, other) = (slot as usize, other as usize);
                if other != r && self.present[other] {
                    self.pinned_adjacent.push((other, kkt.nzval[slot]));
                }
            }
            self.pinned_start.push(self.pinned_adjacent.len());
        }
        self.port.iter_mut().for_each(|p| *p = false);
        for s in 0..self.stages.saturating_sub(1) {
            for &(_, i, j) in &self.coupling[s] {
                let (i, j) = (i as usize, j as usize);
                if self.live[i] && self.live[j] {
                    self.port[j] = true;
                }
            }
        }
    }
}

/// Gaussian elimination with partial (row) pivoting of the leading `eliminable` rows and
/// columns of the n x n row-major front `a` (the first `start` pivots taken), swapping
/// `rows` and `cols` (its KKT indices) along. A column with no pivot above `floor` among
/// the eliminable rows left is moved behind them (delayed); returns the pivots taken, p.
/// Then a holds L (unit, below the diagonal) and U of the leading p x p block, L21 and U12
/// beside it, and the Schur complement on the trailing rows and columns.
fn partial_lu(
    a: &mut [f64],
    n: usize,
    start: usize,
    eliminable: usize,
    rows: &mut [usize],
    cols: &mut [usize],
    floor: f64,
) -> usize {
    let a = &mut a[..n * n];
    let (mut k, mut end) = (start, eliminable);
    while k < end {
        let (mut pi, mut best) = (k, 0.0f64);
        for i in k..eliminable {
            let v = a[i * n + k].abs();
            if v > best {
                (pi, best) = (i, v);
            }
        }
        // (A NaN front has no pivot either.)
        if best <= floor || !best.is_finite() {
            // No pivot in this column: delay it behind the eliminable ones still to do.
            end -= 1;
            if end != k {
                for row in a.chunks_exact_mut(n) {
                    row.swap(k, end);
                }
                cols.swap(k, end);
            }
            continue;
        }
        if pi != k {
            let (head, tail) = a.split_at_mut(pi * n);
            head[k * n..(k + 1) * n].swap_with_slice(&mut tail[..n]);
            rows.swap(k, pi);
        }
        let (head, tail) = a.split_at_mut((k + 1) * n);
        let pivot_row = &head[k * n..];
        let inv = 1.0 / pivot_row[k];
        for row in tail.chunks_exact_mut(n) {
            let l = row[k] * inv;
            row[k] = l;
            if l != 0.0 {
                for (x, p) in row[k + 1..].iter_mut().zip(&pivot_row[k + 1..]) {
                    *x -= l * p;
                }
            }
        }
        k += 1;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::Triplets;

    /// A horizon-like KKT system: per stage a position s_i, a speed v_i (curvature 1 + i/10),
    /// the kinematic row s_i - s_{i-1} - (v_{i-1} + v_i)/2 = .. (in stage i's block), and one
    /// inequality row per stage on v_i - v_{i+1} (active on even stages, but stage `flip`
    /// the other way round). With `pinned`,
    /// active rows of their own also hold s_4, v_4 and v_3: with the stages before fixed,
    /// the fronts of stages 4 and 3 are over-determined (only s_2 and v_2 can meet the
    /// kinematic rows), so pivots must be delayed to stage 2's front.
    /// Returns K, its dense copy, the stages of its variables and rows, and the active rows.
    #[allow(clippy::type_complexity)]
    fn horizon_kkt(
        n: usize,
        pinned: bool,
        flip: Option<usize>,
    ) -> (CscMatrix<f64>, Vec<Vec<f64>>, Vec<usize>, Vec<usize>, Vec<bool>) {
        let extra = if pinned { 3 } else { 0 };
        let (nv, nr) = (2 * n, 2 * n - 1 + extra);
        let s = |i: usize| 2 * i;
        let v = |i: usize| 2 * i + 1;
        let kin = |i: usize| nv + i - 1; // i in 1..n
        let ineq = |i: usize| nv + n - 1 + i; // i in 0..n
        let mut active: Vec<bool> = (0..nr).map(|r| r < n - 1 || r >= 2 * n - 1 || (r - (n - 1)) % 2 == 0).collect();
        if let Some(i) = flip {
            active[ineq(i) - nv] ^= true;
        }
        let mut t = Triplets::new(nv + nr, nv + nr);
        let mut dense = vec![vec![0.0; nv + nr]; nv + nr];
        let mut push = |r: usize, c: usize, x: f64| {
            let (r, c) = (r.min(c), r.max(c));
            t.push(r, c, x);
            dense[r][c] += x;
            if r != c {
                dense[c][r] += x;
            }
        };
        for i in 0..n {
            // s_0 has no kinematic row of its own: curvature keeps K nonsingular.
            push(s(i), s(i), if i == 0 { 2.0 } else { 0.0 });
            push(v(i), v(i), 1.0 + i as f64 / 10.0);
            if i + 1 < n {
                push(v(i), v(i + 1), 0.3);
            }
        }
        for i in 1..n {
            push(s(i), kin(i), 1.0);
            push(s(i - 1), kin(i), -1.0);
            push(v(i - 1), kin(i), -0.5);
            push(v(i), kin(i), -0.5);
            push(kin(i), kin(i), 0.0);
        }
        for i in 0..n {
            let r = ineq(i);
            let on = active[r - nv];
            push(v(i), r, if on { 1.0 } else { 0.0 });
            if i + 1 < n {
                push(v(i + 1), r, if on { -1.0 } else { 0.0 });
            }
            push(r, r, if on { 0.0 } else { -1.0 });
        }
        let mut row_stage: Vec<usize> = (1..n).collect();
        row_stage.extend(0..n);
        if pinned {
            for (k, (stage, var)) in [(4, s(4)), (4, v(4)), (3, v(3))].into_iter().enumerate() {
                let r = nv + 2 * n - 1 + k;
                push(var, r, 1.0);
                push(r, r, 0.0);
                row_stage.push(stage);
            }
        }
        let (k, _) = t.to_csc();
        let var_stage: Vec<usize> = (0..nv).map(|g| g / 2).collect();
        (k, dense, var_stage, row_stage, active)
    }

    #[test]
    fn matches_a_dense_solve_of_a_horizon_kkt() {
        for pinned in [false, true] {
            let (k, dense, var_stage, row_stage, active) = horizon_kkt(7, pinned, None);
            let mut st = StageKkt::new(&k, &var_stage, &row_stage, &KktSettings::default()).expect("block tridiagonal");
            assert!(st.factor(&k, &active, 0.0, None));
            assert_eq!(st.regularised, 0);
            let rhs: Vec<f64> = (0..k.n).map(|g| ((g * 7 % 5) as f64 - 2.0) * 0.7).collect();
            let mut x = rhs.clone();
            st.solve(&mut x);
            for (r, row) in dense.iter().enumerate() {
                let kx: f64 = row.iter().zip(&x).map(|(a, b)| a * b).sum();
                assert!((kx - rhs[r]).abs() < 1e-12, "pinned {pinned}, row {r}: {kx} against {}", rhs[r]);
            }
            // A row moved at stage 2 (K's other values kept): fronts 3.. are kept and only
            // 3, 2, 1, 0 redone; the solution is that of the new system.
            let (k2, dense2, _, _, active2) = horizon_kkt(7, pinned, Some(2));
            let from = st.first_front_changed(&active, &active2);
            assert_eq!(from, 3);
            assert!(st.factor(&k2, &active2, 0.0, Some(from)));
            let mut x2 = rhs.clone();
            st.solve(&mut x2);
            for (r, row) in dense2.iter().enumerate() {
                let kx: f64 = row.iter().zip(&x2).map(|(a, b)| a * b).sum();
                assert!(
                    (kx - rhs[r]).abs() < 1e-12,
                    "partly refactored, pinned {pinned}, row {r}: {kx} against {}",
                    rhs[r]
                );
            }
            assert!(x2 != x, "the moved row changed the solution");
            // Non-neighbouring stages coupled: refused.
            let mut far = row_stage.clone();
            far[0] = 6;
            assert!(StageKkt::new(&k, &var_stage, &far, &KktSettings::default()).is_none());
        }
    }

    #[test]
    fn a_singular_system_is_refused() {
        // One stage: [[0, 1], [1, 0]] factors; [[0, 0], [0, 0]] (an active row on a variable
        // with no curvature and no coefficient) cannot.
        let mut t = Triplets::new(2, 2);
        t.push(0, 0, 0.0);
        t.push(0, 1, 1.0);
        t.push(1, 1, 0.0);
        let (mut k, _) = t.to_csc();
        let mut st = StageKkt::new(&k, &[0], &[0], &KktSettings::default()).unwrap();
        assert!(st.factor(&k, &[true], 0.0, None));
        let mut x = vec![2.0, 3.0];
        st.solve(&mut x);
        assert_eq!(x, vec![3.0, 2.0]);
        k.nzval[1] = 0.0;
        assert!(!st.factor(&k, &[true], 0.0, None));
        // Regularised, it factors.
        assert!(st.factor(&k, &[true], 1e-9, None) && st.regularised == 1);
    }
}
