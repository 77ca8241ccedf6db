//! The warm-start policy of the receding-horizon planners: how the previous plan's active set
//! is moved one stage to guess the next one's, where the end-of-horizon pattern starts and
//! whether it moves with the horizon's end, and how many correction passes a guess may take.

/// Passes a correction from a shifted active set may take, given the fixed budget
/// (`KktSettings::active_set_passes`) and the interior-point iterations of the planner's
/// last QP (0 before any; the planner keeps it with its warm start). A pass (one LDL^T and solve) costs
/// less than one interior-point iteration (about a third: Clarabel factors a larger system and
/// refines more), so up to as many passes as the last QP took iterations cost less than that
/// QP would; at N = 1000 it takes ~40, at N = 50 ~11. Callers give up early (too many rows
/// flagged to finish) only beyond the fixed budget: a join often fixes several rows.
pub(crate) fn correction_passes(fixed: usize, last_qp_iterations: usize) -> usize {
    fixed.max(last_qp_iterations)
}

/// Moves a plan's active set (or any value a row has: its multipliers) one stage earlier to
/// guess the next plan's. What happens early in a horizon is anchored in time (the leader's
/// and the road's events come one stage closer each step); what happens at its end is
/// anchored to the end (the tail coasts, the gap opens to its bound on the last stage) and
/// stays where it is. So stages before `split - 1` take the rows of the stage after them,
/// and the stages from `split - 1` on keep their own (stage `split - 1`'s pattern is
/// repeated); stage 0's row j takes row `stage0_from[j]` of stage 1. `split` is at most
/// N - 1: the last stage always keeps its rows, and with `split = N - 1` so does stage
/// N - 2. Repeating the last stage instead put the end pattern on two stages; at N = 200 the
/// correction then started with about 130 negative multipliers and 450 violated rows.
/// `row(i, k)` is the index of row k of stage i >= 1, `row0(j)` that of stage 0's row j.
pub(crate) fn shift_active_set<T: Copy>(
    rows: &mut [T],
    stages: usize,
    rows_per_stage: usize,
    row: impl Fn(usize, usize) -> usize,
    row0: impl Fn(usize) -> usize,
    stage0_from: &[usize],
    split: usize,
) {
    for (j, &from) in stage0_from.iter().enumerate() {
        rows[row0(j)] = rows[row(1, from)];
    }
    for i in 1..split.saturating_sub(1).min(stages.saturating_sub(2)) {
        for k in 0..rows_per_stage {
            rows[row(i, k)] = rows[row(i + 1, k)];
        }
    }
}

/// The first stage of the last run of stages with the same active rows, among stages
/// 1..=N-2 (the last stage has its own pattern): where the end of the horizon's pattern
/// starts (the start of the coasting tail, say).
pub(crate) fn end_pattern_start(
    active: &[bool],
    stages: usize,
    rows_per_stage: usize,
    row: impl Fn(usize, usize) -> usize,
) -> usize {
    if stages < 4 {
        return stages.saturating_sub(1);
    }
    let same = |i: usize, j: usize| (0..rows_per_stage).all(|k| active[row(i, k)] == active[row(j, k)]);
    let mut c = stages - 2;
    while c > 1 && same(c - 1, c) {
        c -= 1;
    }
    c
}

/// Whether the end-of-horizon pattern keeps its stage in the next plan (in a plan's own
/// stage numbers) rather than moving one stage earlier with time, given where it started in
/// the last three seeding plans (`older`, `last`, `now`; None before there were any). It is
/// taken to move as it did two plans before: a pattern that stays put, or moves with time,
/// repeats its move either way, but one that moves half a stage a plan alternates (the
/// truck's coasting tail at N = 1000 on HWFET from 100 s: it starts at 769, 769, 768, 767,
/// 767, 766, ...), and its last move is then the wrong guess in every plan. With only two
/// starts known, the last move is the guess.
pub(crate) fn end_pattern_held(older: Option<usize>, last: Option<usize>, now: usize) -> bool {
    match older {
        Some(older) => last == Some(older),
        None => last == Some(now),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shift_keeps_the_end_of_the_horizon_at_the_end() {
        // 5 stages of 2 rows (stage 0 has 1 row, taken from stage 1's row 1).
        let row = |i: usize, k: usize| 1 + 2 * (i - 1) + k;
        let mut active = vec![false, true, false, false, true, false, false, true, true];
        shift_active_set(&mut active, 5, 2, row, |_| 0, &[1], 4);
        // stage 0 <- stage 1 row 1; stage 1 <- 2, stage 2 <- 3; stage 3 and the last keep theirs.
        assert_eq!(active, vec![false, false, true, false, false, false, false, true, true]);
    }

    #[test]
    fn an_end_anchored_tail_keeps_its_length() {
        // 8 stages of 1 row: stages 1..=3 free, 4..=6 coasting (row active), stage 7 its own.
        let row = |i: usize, _k: usize| i;
        let mut active = vec![false, false, false, false, true, true, true, false];
        assert_eq!(end_pattern_start(&active, 8, 1, row), 4);
        // Anchored to the end from stage 4: stages 1 and 2 move, stage 3 is repeated.
        shift_active_set(&mut active, 8, 1, row, |_| 0, &[0], 4);
        assert_eq!(active, vec![false, false, false, false, true, true, true, false]);
        // Anchored in time: the coast starts a stage earlier.
        shift_active_set(&mut active, 8, 1, row, |_| 0, &[0], 7);
        assert_eq!(active, vec![false, false, false, true, true, true, true, false]);
    }

    #[test]
    fn the_end_pattern_moves_as_it_did_two_plans_before() {
        // Where the pattern starts plan after plan, and whether each next plan keeps it there.
        let predicted = |starts: &[usize]| -> Vec<bool> {
            (1..starts.len() - 1)
                .map(|k| {
                    let older = (k >= 2).then(|| starts[k - 2]);
                    end_pattern_held(older, Some(starts[k - 1]), starts[k])
                })
                .collect()
        };
        let actual = |starts: &[usize]| -> Vec<bool> { starts.windows(2).skip(1).map(|w| w[1] == w[0]).collect() };
        // Half a stage a plan: from the third plan on, every guess is right (the last move
        // alone, the rule before, was wrong in every one of them).
        let half = [769, 769, 768, 768, 767, 767, 766, 766];
        assert_eq!(predicted(&half)[1..], actual(&half)[1..]);
        // Anchored to the end, or in time: right from the second plan.
        for steady in [[300; 6], [305, 304, 303, 302, 301, 300]] {
            assert_eq!(predicted(&steady), actual(&steady));
        }
    }
}
