//! What `aec` does when its standard output is closed or full.

/// SIGPIPE back to its default action (Rust programs start with it ignored): a closed stdout
/// (`aec test RUN | head -1`) ends the process as it ends other Unix tools, not with a panic.
#[cfg(unix)]
pub fn restore_sigpipe() {
    // SAFETY: signal(2) with a valid signal number and the default disposition; no handler
    // runs Rust code.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// SIGPIPE back to its default action (nothing to do off Unix).
#[cfg(not(unix))]
pub fn restore_sigpipe() {}

/// A print to stdout that fails (a full disk, `> /dev/full`) is the user's environment, not a
/// bug: one line naming it and exit 1, no panic message or backtrace. Any other panic keeps the
/// default report.
pub fn report_failed_prints() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if let Some(cause) = message.strip_prefix("failed printing to stdout: ") {
            eprintln!("error: cannot write to standard output: {cause}");
            std::process::exit(1);
        }
        default(info);
    }));
}
