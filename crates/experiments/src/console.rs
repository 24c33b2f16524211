//! Printing without panics: `println!` and `eprintln!` panic when their stream
//! is closed (`ofc solve … | head`). Standard output goes through [`say`], which
//! turns a closed pipe into [`ExperimentError::BrokenPipe`] (the command then
//! ends quietly with status 141); notes and warnings on standard error are
//! dropped if it is closed.

use std::io::Write;

use crate::error::ExperimentError;

/// Writes one line to standard output.
pub fn say(args: std::fmt::Arguments<'_>) -> Result<(), ExperimentError> {
    let mut out = std::io::stdout().lock();
    out.write_fmt(args)
        .and_then(|()| out.write_all(b"\n"))
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::BrokenPipe => ExperimentError::BrokenPipe,
            _ => ExperimentError::Io {
                path: "<standard output>".into(),
                message: e.to_string(),
            },
        })
}

/// Writes text (ending lines included) to standard output.
pub fn say_text(text: &str) -> Result<(), ExperimentError> {
    say(format_args!("{}", text.trim_end_matches('\n')))
}

/// One line of progress on standard error (dropped if it is closed).
pub fn note(args: std::fmt::Arguments<'_>) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(args).and_then(|()| err.write_all(b"\n"));
}

/// `warning: …` on standard error (dropped if it is closed).
pub fn warn(args: std::fmt::Arguments<'_>) {
    note(format_args!("warning: {args}"));
}

/// A number for people: fixed with `digits` decimals in the usual range,
/// scientific beyond it (a cost of 1e300 does not print 300 digits).
pub fn num(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        format!("{x}")
    } else if x != 0.0 && (x.abs() >= 1e6 || x.abs() < 10f64.powi(-(digits as i32))) {
        format!("{x:.3e}")
    } else {
        format!("{x:.digits$}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn numbers_stay_short() {
        assert_eq!(super::num(185.136762, 4), "185.1368");
        assert_eq!(super::num(1e300, 4), "1.000e300");
        assert_eq!(super::num(2.5e-9, 4), "2.500e-9");
        assert_eq!(super::num(0.0, 2), "0.00");
        assert_eq!(super::num(f64::NAN, 2), "NaN");
    }
}
