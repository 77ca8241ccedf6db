//! How much of the SQP's work the warm start saves, as counts (no timing): on the closed
//! loops of `tests/common` (`WARM_START_LOOPS`), solved in order by one warm planner as in the
//! loop, how many plans need no interior-point QP (active-set Newton steps from the previous
//! plan's active set alone) and how many of those take one Newton step.
//!
//!     cargo bench -p eco-core --bench warm_start
//!
//! tests/sqp.rs checks that these warm plans reach the cold optimum; the counts here are the
//! performance side of the same runs (BENCHMARKS.md, "The warm start in counts").

#[path = "../tests/common/mod.rs"]
mod common;

use eco_core::*;

fn main() {
    println!("| closed loop | N | plans | softened | warm plans without a QP | of them in one Newton step |");
    println!("| --- | ---: | ---: | ---: | ---: | ---: |");
    for &name in common::WARM_START_LOOPS {
        let problems = common::warm_start_loop(name);
        let mut warm = SqpPlanner::new(SqpSettings::default()).expect("the default settings are valid");
        let mut plan = Plan::default();
        let (mut softened, mut without_qp, mut one_step) = (0, 0, 0);
        for (k, p) in problems.iter().enumerate() {
            warm.plan(p, &mut plan).expect("a recorded problem is valid");
            softened += usize::from(plan.status == PlanStatus::InfeasibleSoftened);
            // The first plan has nothing to start from.
            let newton = k > 0 && plan.qp_solves == 0;
            without_qp += usize::from(newton);
            one_step += usize::from(newton && plan.iterations == 1);
        }
        let n = problems.first().map_or(0, |p| p.stages());
        println!("| {name} | {n} | {} | {softened} | {without_qp} | {one_step} |", problems.len());
    }
}
