//! SIGINT and SIGTERM: at once until a command can stop cleanly, then a flag it checks.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::Context;

/// SIGINT and SIGTERM. Until a command reaches the part of its work that can stop cleanly
/// ([`Signals::stop_cleanly`]: a run's training loop, an evaluation's trials, a study's
/// members), the first signal ends the process at once, wherever it is (reading a config, a
/// FIFO, drawing figures): nothing is lost that a kill at that moment would not lose. From then
/// on the first sets a flag (the run checkpoints and exits) and a second one exits at once.
pub struct Signals {
    /// Set by the first signal once [`Signals::stop_cleanly`] was called.
    pub raised: Arc<AtomicBool>,
    which: Arc<AtomicUsize>,
    immediate: Arc<AtomicBool>,
}

impl Signals {
    /// Installs the handlers.
    #[cfg(unix)]
    pub fn install() -> anyhow::Result<Self> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let raised = Arc::new(AtomicBool::new(false));
        let which = Arc::new(AtomicUsize::new(0));
        let immediate = Arc::new(AtomicBool::new(true));
        for signal in [SIGINT, SIGTERM] {
            signal_hook::flag::register_conditional_shutdown(
                signal,
                128 + signal,
                Arc::clone(&immediate),
            )
            .context("installing the signal handlers")?;
            // Registered before the flag is set, so it sees the flag as the previous signal
            // left it.
            signal_hook::flag::register_conditional_shutdown(
                signal,
                128 + signal,
                Arc::clone(&raised),
            )
            .context("installing the signal handlers")?;
            signal_hook::flag::register_usize(signal, Arc::clone(&which), signal as usize)
                .context("installing the signal handlers")?;
            signal_hook::flag::register(signal, Arc::clone(&raised))
                .context("installing the signal handlers")?;
        }
        Ok(Self {
            raised,
            which,
            immediate,
        })
    }

    /// Installs nothing (no signals off Unix).
    #[cfg(not(unix))]
    pub fn install() -> anyhow::Result<Self> {
        Ok(Self {
            raised: Arc::new(AtomicBool::new(false)),
            which: Arc::new(AtomicUsize::new(0)),
            immediate: Arc::new(AtomicBool::new(true)),
        })
    }

    /// From now on the first signal only sets [`Signals::raised`]: the caller checks it and
    /// stops at its next safe point.
    pub fn stop_cleanly(&self) {
        self.immediate.store(false, Ordering::SeqCst);
    }

    /// Whether a signal asked the command to stop.
    pub fn is_raised(&self) -> bool {
        self.raised.load(Ordering::Relaxed)
    }

    /// The exit code of a run the signal stopped: 128 + the signal's number.
    pub fn exit_code(&self) -> ExitCode {
        let signal = self.which.load(Ordering::Relaxed);
        ExitCode::from(u8::try_from(128 + signal).unwrap_or(130))
    }
}
