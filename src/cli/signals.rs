//! Stopping on request: Ctrl-C (SIGINT) and SIGTERM (what `scancel`, `kubectl delete`, a
//! CI's cancel button and `kill` send) are handled alike. The first asks the command to
//! finish the work under way, write what is done and remove its temporaries, then exit
//! 128 + the signal's number (130, 143); a second leaves at once with that code.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Whether a stop was asked for, and by which signal.
#[derive(Clone)]
pub(super) struct Stop {
    asked: Arc<AtomicBool>,
    signal: Arc<AtomicUsize>,
    what: &'static str,
    told: Arc<AtomicBool>,
}

const SIGINT: usize = 2;

impl Stop {
    /// Handles SIGINT and SIGTERM from now on; `what` names the work a first signal lets
    /// finish, in the message.
    pub(super) fn on_signals(what: &'static str) -> Stop {
        let stop = Stop {
            asked: Arc::new(AtomicBool::new(false)),
            signal: Arc::new(AtomicUsize::new(0)),
            what,
            told: Arc::new(AtomicBool::new(false)),
        };
        stop.register();
        stop
    }

    #[cfg(unix)]
    fn register(&self) {
        use signal_hook::consts::{SIGINT, SIGTERM};
        use signal_hook::flag;
        for sig in [SIGINT, SIGTERM] {
            // the order matters: a second signal finds the flag already set and exits
            let _ = flag::register_conditional_shutdown(sig, 128 + sig, self.asked.clone());
            let _ = flag::register_usize(sig, self.signal.clone(), sig as usize);
            let _ = flag::register(sig, self.asked.clone());
        }
    }

    #[cfg(not(unix))]
    fn register(&self) {
        let (asked, signal) = (self.asked.clone(), self.signal.clone());
        let _ = ctrlc::set_handler(move || {
            if asked.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            signal.store(SIGINT, Ordering::SeqCst);
        });
    }

    /// Whether a stop was asked for; the first time it is seen, says so on stderr.
    pub(super) fn requested(&self) -> bool {
        let asked = self.asked.load(Ordering::SeqCst);
        if asked && !self.told.swap(true, Ordering::SeqCst) {
            let name = if self.signal.load(Ordering::SeqCst) == SIGINT {
                "Ctrl-C"
            } else {
                "SIGTERM"
            };
            eprintln!(
                "\ninterrupted ({name}): finishing {} (again to quit now)",
                self.what
            );
        }
        asked
    }

    /// The exit code of a stopped command: 128 + the signal (130 for SIGINT, 143 for SIGTERM).
    pub(super) fn exit_code(&self) -> u8 {
        match self.signal.load(Ordering::SeqCst) {
            0 => 130,
            s => (128 + s).min(255) as u8,
        }
    }
}
