//! Printing to a closed or failing stdout. `println!` panics when stdout cannot be written:
//! `surfmap log info LOG --json | head` closes the pipe early, a full disk fails a redirect. A
//! closed pipe ends the command quietly, with exit status 141 (128 + SIGPIPE, what a shell sees
//! of a tool killed by the signal); any other stdout failure is one error line and status 2.
//! Nothing else about panics changes: a bug's panic still prints and unwinds as before.

use std::any::Any;
use std::process::ExitCode;

/// The message of std's panic when `print!`/`println!` fail ("failed printing to stdout: ...").
fn stdout_failure(payload: &(dyn Any + Send)) -> Option<&str> {
    let text = payload
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| payload.downcast_ref::<&str>().copied())?;
    text.starts_with("failed printing to stdout")
        .then_some(text)
}

/// Whether the failure is a closed pipe (EPIPE).
fn is_closed_pipe(message: &str) -> bool {
    message.contains("Broken pipe") || message.contains("os error 32")
}

/// Install a panic hook that prints a stdout failure as one line (nothing for a closed pipe)
/// and leaves every other panic to the default hook.
pub fn install_hook() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| match stdout_failure(info.payload()) {
        Some(m) if is_closed_pipe(m) => {}
        Some(m) => eprintln!("surfmap: error: {m}"),
        None => default(info),
    }));
}

/// The exit status of a command that panicked with `payload`, if that was a stdout failure
/// (141 for a closed pipe, 2 otherwise); None for any other panic.
pub fn exit_code(payload: &(dyn Any + Send)) -> Option<ExitCode> {
    stdout_failure(payload).map(|m| ExitCode::from(if is_closed_pipe(m) { 141 } else { 2 }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_stdout_failures_are_recognised() {
        let pipe: Box<dyn Any + Send> =
            Box::new("failed printing to stdout: Broken pipe (os error 32)".to_string());
        assert_eq!(exit_code(pipe.as_ref()), Some(ExitCode::from(141)));
        let full: Box<dyn Any + Send> = Box::new(
            "failed printing to stdout: No space left on device (os error 28)".to_string(),
        );
        assert_eq!(exit_code(full.as_ref()), Some(ExitCode::from(2)));
        let bug: Box<dyn Any + Send> = Box::new("index out of bounds");
        assert_eq!(exit_code(bug.as_ref()), None);
    }
}
