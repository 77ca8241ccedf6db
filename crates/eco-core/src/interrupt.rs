//! A caller's "stop now" request, polled by every long computation (the closed loop, the
//! planners' solves, the whole-window optimum's SQP and its QPs). The core never touches
//! signals: a host (the Python bindings, a C caller) hands in a hook that looks at its own.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How often the hook itself is asked at most. The computations poll far more often (every
/// interior-point iteration, Newton step and closed-loop step), so a request is seen within
/// about this period of work: well inside the 0.2 s a user waits for Ctrl-C.
pub const POLL_PERIOD: Duration = Duration::from_millis(50);

type Hook = dyn Fn() -> bool + Send + Sync;

struct Inner {
    hook: Box<Hook>,
    last_poll: Mutex<Option<Instant>>,
    requested: AtomicBool,
}

/// A shared, cheap-to-poll stop request. Once the hook has said "stop", every later poll
/// says so too (the request latches).
#[derive(Clone)]
pub struct Interrupt(Option<Arc<Inner>>);

impl std::fmt::Debug for Interrupt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Interrupt({})", if self.0.is_some() { "hook" } else { "never" })
    }
}

impl Default for Interrupt {
    fn default() -> Self {
        Interrupt::never()
    }
}

impl Interrupt {
    /// No stop is ever requested.
    pub fn never() -> Self {
        Interrupt(None)
    }

    /// `hook()` returns true when the caller wants the computation stopped; it is called at
    /// most once per [`POLL_PERIOD`], from the thread doing the work.
    pub fn new(hook: impl Fn() -> bool + Send + Sync + 'static) -> Self {
        Interrupt(Some(Arc::new(Inner {
            hook: Box::new(hook),
            last_poll: Mutex::new(None),
            requested: AtomicBool::new(false),
        })))
    }

    /// Whether a stop has been requested (asks the hook if its period has passed).
    pub fn requested(&self) -> bool {
        let Some(inner) = &self.0 else { return false };
        if inner.requested.load(Ordering::Relaxed) {
            return true;
        }
        {
            // A poisoned lock only means another poll panicked: polling again is harmless.
            let mut last = inner.last_poll.lock().unwrap_or_else(|e| e.into_inner());
            let now = Instant::now();
            if last.is_some_and(|t| now.duration_since(t) < POLL_PERIOD) {
                return false;
            }
            *last = Some(now);
        }
        if (inner.hook)() {
            inner.requested.store(true, Ordering::Relaxed);
            return true;
        }
        false
    }

    /// Whether this can ever request a stop.
    pub fn is_active(&self) -> bool {
        self.0.is_some()
    }
}

/// Makes Clarabel end its interior-point iterations (status `CallbackTerminated`) once
/// `interrupt` requests a stop; no hook when it never can.
pub(crate) fn attach_to_clarabel(solver: &mut clarabel::solver::DefaultSolver<f64>, interrupt: &Interrupt) {
    if interrupt.is_active() {
        let i = interrupt.clone();
        solver.set_termination_callback(move |_info: &clarabel::solver::DefaultInfo<f64>| i.requested());
    } else {
        solver.unset_termination_callback();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;

    #[test]
    fn the_hook_is_asked_at_most_once_per_period_and_a_stop_latches() {
        let calls = Arc::new(AtomicUsize::new(0));
        let c = calls.clone();
        let i = Interrupt::new(move || c.fetch_add(1, Ordering::Relaxed) >= 1);
        assert!(!i.requested());
        for _ in 0..1000 {
            assert!(!i.requested());
        }
        assert_eq!(calls.load(Ordering::Relaxed), 1, "polled within the period");
        std::thread::sleep(POLL_PERIOD + Duration::from_millis(5));
        assert!(i.requested());
        assert!(i.clone().requested(), "a clone shares the request");
        assert_eq!(calls.load(Ordering::Relaxed), 2);
        assert!(!Interrupt::never().requested());
    }
}
