//! Random mutations of a text file for the parser fuzz tests (issue #15),
//! shared by the task TOML, URDF and policy JSON tests through
//! `#[path = ...] mod mutate;`.
//!
//! A mutation is either a number replaced by an awkward value (non-finite,
//! huge, tiny, negative zero…) or a structural edit (bytes deleted, a line
//! duplicated, a snippet inserted). Positions are fractions of the text, so one
//! strategy serves seeds of any length.

#![allow(dead_code)]

use proptest::prelude::*;

/// Values a number may be replaced by that are not finite numbers.
pub const NON_FINITE: &[&str] = &["nan", "NaN", "inf", "-inf", "+inf", "1e999", "-1e999"];
/// Awkward finite values.
pub const AWKWARD: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1e308",
    "-1e308",
    "1e-320",
    "123456789012345678901234567890",
    "0.0000001",
    "2",
];
/// Snippets a structural mutation may insert.
pub const SNIPPETS: &[&str] = &[
    "\n", "[", "]", "{", "}", "\"", ",", "=", "<", ">", "/>", "nan", " ", "\n[x]\n", "-", "e",
    "\u{e9}", "\0",
];

/// One edit of a text.
#[derive(Clone, Debug)]
pub enum Mutation {
    /// The number at fraction `at` of the list of numbers becomes `value`.
    Number { at: f64, value: &'static str },
    /// The bytes from fraction `at` of the text, `len` of them, are removed.
    Delete { at: f64, len: usize },
    /// `text` is inserted at fraction `at`.
    Insert { at: f64, text: &'static str },
    /// The line at fraction `at` of the lines appears twice.
    DuplicateLine { at: f64 },
}

impl Mutation {
    /// Whether it leaves the structure alone and writes a non-finite number.
    pub fn is_non_finite_number(&self) -> bool {
        matches!(self, Mutation::Number { value, .. } if NON_FINITE.contains(value))
    }

    /// Whether it only replaces a number.
    pub fn is_number(&self) -> bool {
        matches!(self, Mutation::Number { .. })
    }
}

/// Any mutation.
pub fn mutation() -> impl Strategy<Value = Mutation> {
    let frac = 0.0..1.0f64;
    prop_oneof![
        3 => (frac.clone(), proptest::sample::select(NON_FINITE))
            .prop_map(|(at, value)| Mutation::Number { at, value }),
        2 => (frac.clone(), proptest::sample::select(AWKWARD))
            .prop_map(|(at, value)| Mutation::Number { at, value }),
        1 => (frac.clone(), 1..40usize).prop_map(|(at, len)| Mutation::Delete { at, len }),
        1 => (frac.clone(), proptest::sample::select(SNIPPETS))
            .prop_map(|(at, text)| Mutation::Insert { at, text }),
        1 => frac.prop_map(|at| Mutation::DuplicateLine { at }),
    ]
}

/// Number-only mutations, the last of them non-finite.
pub fn non_finite_numbers() -> impl Strategy<Value = Vec<Mutation>> {
    (
        (0.0..1.0f64, proptest::sample::select(NON_FINITE)),
        proptest::collection::vec((0.0..1.0f64, proptest::sample::select(AWKWARD)), 0..3),
    )
        .prop_map(|((at, value), rest)| {
            // The non-finite one last, so that no later edit overwrites it.
            let mut v: Vec<Mutation> = rest
                .into_iter()
                .map(|(at, value)| Mutation::Number { at, value })
                .collect();
            v.push(Mutation::Number { at, value });
            v
        })
}

/// The byte ranges of the numbers of `text` outside double-quoted strings
/// (when `skip_strings`) and outside `#` comments (when `skip_comments`): a
/// sign, digits, `.`, an exponent, preceded by neither a letter, a digit nor `_`.
pub fn numbers(text: &str, skip_strings: bool, skip_comments: bool) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = vec![];
    let (mut i, mut in_string, mut in_comment) = (0, false, false);
    while i < b.len() {
        let c = b[i];
        if in_comment {
            in_comment = c != b'\n';
            i += 1;
            continue;
        }
        if skip_strings && c == b'"' && (i == 0 || b[i - 1] != b'\\') {
            in_string = !in_string;
            i += 1;
            continue;
        }
        if in_string {
            i += 1;
            continue;
        }
        if skip_comments && c == b'#' {
            in_comment = true;
            i += 1;
            continue;
        }
        let prev_ok = i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        let starts = c.is_ascii_digit()
            || ((c == b'-' || c == b'+' || c == b'.')
                && b.get(i + 1).is_some_and(|d| d.is_ascii_digit()));
        if prev_ok && starts {
            let start = i;
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_digit()
                    || b[i] == b'.'
                    || ((b[i] == b'e' || b[i] == b'E')
                        && b.get(i + 1)
                            .is_some_and(|d| d.is_ascii_digit() || *d == b'-' || *d == b'+'))
                    || ((b[i] == b'-' || b[i] == b'+') && (b[i - 1] == b'e' || b[i - 1] == b'E')))
            {
                i += 1;
            }
            if i < b.len() && (b[i].is_ascii_alphabetic() || b[i] == b'_') {
                continue; // part of a name such as 2nd or 4dof
            }
            out.push((start, i));
        } else {
            i += 1;
        }
    }
    out
}

fn boundary(text: &str, at: f64) -> usize {
    let mut i = ((at * text.len() as f64) as usize).min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// `text` with the mutations applied in order; numbers are found as by
/// [`numbers`] with the same flags.
pub fn apply(
    text: &str,
    mutations: &[Mutation],
    skip_strings: bool,
    skip_comments: bool,
) -> String {
    let mut t = text.to_string();
    for m in mutations {
        match m {
            Mutation::Number { at, value } => {
                let nums = numbers(&t, skip_strings, skip_comments);
                if nums.is_empty() {
                    continue;
                }
                let k = ((at * nums.len() as f64) as usize).min(nums.len() - 1);
                let (s, e) = nums[k];
                t.replace_range(s..e, value);
            }
            Mutation::Delete { at, len } => {
                let s = boundary(&t, *at);
                let mut e = (s + len).min(t.len());
                while !t.is_char_boundary(e) {
                    e += 1;
                }
                t.replace_range(s..e, "");
            }
            Mutation::Insert { at, text } => {
                let s = boundary(&t, *at);
                t.insert_str(s, text);
            }
            Mutation::DuplicateLine { at } => {
                let lines: Vec<&str> = t.split_inclusive('\n').collect();
                if lines.is_empty() {
                    continue;
                }
                let k = ((at * lines.len() as f64) as usize).min(lines.len() - 1);
                let mut s = String::new();
                for (i, l) in lines.iter().enumerate() {
                    s.push_str(l);
                    if i == k {
                        s.push_str(l);
                        if !l.ends_with('\n') {
                            s.push('\n');
                        }
                    }
                }
                t = s;
            }
        }
    }
    t
}

/// Runs `f`, turning a panic into an `Err` with its message.
pub fn no_panic<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|p| {
        p.downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "a panic".into())
    })
}
