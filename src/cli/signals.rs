//! Stopping on request: Ctrl-C (SIGINT) and SIGTERM (what `scancel`, `kubectl delete`, a
//! CI's cancel button and `kill` send) are handled alike, by one handler installed when the
//! binary starts. While a command that can stop cleanly runs (a [`Stop`] is alive: the
//! reference suite, the sweep), the first signal asks it to finish the work under way and
//! write what is done, then exit 128 + the signal's number (130, 143). Otherwise — any other
//! command, or a second signal — the handler removes every output temporary not yet moved
//! into place and exits with that code at once: no command leaves its hidden files behind.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

const SIGINT: usize = 2;

/// The handler's state: whether a stop was asked for, by which signal, and how many
/// [`Stop`]s are alive.
struct State {
    asked: AtomicBool,
    signal: AtomicUsize,
    graceful: AtomicUsize,
}

fn state() -> &'static State {
    static S: OnceLock<State> = OnceLock::new();
    S.get_or_init(|| State {
        asked: AtomicBool::new(false),
        signal: AtomicUsize::new(0),
        graceful: AtomicUsize::new(0),
    })
}

/// What a signal does: ask a graceful command to stop (the first time), or clean up and
/// leave.
fn on_signal(sig: usize) {
    let s = state();
    if s.graceful.load(Ordering::SeqCst) > 0 && !s.asked.swap(true, Ordering::SeqCst) {
        s.signal.store(sig, Ordering::SeqCst);
        return;
    }
    let removed = crate::image::io::remove_temporaries();
    if removed > 0 {
        eprintln!("\ninterrupted: {removed} unfinished output file(s) removed");
    }
    std::process::exit(128 + sig as i32);
}

/// Installs the handler (once, when the binary starts).
pub(super) fn install() {
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGINT, SIGTERM};
        if let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) {
            std::thread::spawn(move || {
                for sig in signals.forever() {
                    on_signal(sig as usize);
                }
            });
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrlc::set_handler(|| on_signal(SIGINT));
    }
}

/// A command that stops cleanly on a first signal, while it is alive.
pub(super) struct Stop {
    what: &'static str,
    told: AtomicBool,
}

impl Stop {
    /// From now until it is dropped, a first SIGINT or SIGTERM asks the command to stop;
    /// `what` names the work it lets finish, in the message.
    pub(super) fn on_signals(what: &'static str) -> Stop {
        let s = state();
        s.asked.store(false, Ordering::SeqCst);
        s.graceful.fetch_add(1, Ordering::SeqCst);
        Stop {
            what,
            told: AtomicBool::new(false),
        }
    }

    /// Whether a stop was asked for; the first time it is seen, says so on stderr.
    pub(super) fn requested(&self) -> bool {
        let s = state();
        let asked = s.asked.load(Ordering::SeqCst);
        if asked && !self.told.swap(true, Ordering::SeqCst) {
            let name = if s.signal.load(Ordering::SeqCst) == SIGINT {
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
        match state().signal.load(Ordering::SeqCst) {
            0 => 130,
            s => (128 + s).min(255) as u8,
        }
    }
}

impl Drop for Stop {
    fn drop(&mut self) {
        state().graceful.fetch_sub(1, Ordering::SeqCst);
    }
}
