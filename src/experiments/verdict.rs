//! Verdicts, computed from checks on measured numbers — never written by hand.
//!
//! A claim is **supported** when every one of its checks passes, **not supported** when one
//! fails, and **inconclusive** when a figure a check needs could not be measured (NaN, an
//! empty series). The thresholds are part of each experiment's statement, fixed before
//! its numbers were seen, and printed beside them.

use serde::Serialize;

/// The outcome of a claim.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Every check passed.
    Supported,
    /// A check failed.
    #[serde(rename = "not supported")]
    NotSupported,
    /// A figure could not be measured.
    Inconclusive,
}

impl Verdict {
    /// As written in the JSON and the page.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Supported => "supported",
            Verdict::NotSupported => "not supported",
            Verdict::Inconclusive => "inconclusive",
        }
    }
}

/// One test of a measured value.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// What is tested, with its threshold, in words.
    pub what: String,
    /// The measured value (NaN: could not be measured).
    pub value: f64,
    /// `None`: could not be decided.
    pub passed: Option<bool>,
}

fn decided(what: String, value: f64, ok: bool) -> Check {
    Check {
        what,
        value,
        passed: value.is_finite().then_some(ok),
    }
}

impl Check {
    /// `value ≤ limit`.
    pub fn at_most(what: impl Into<String>, value: f64, limit: f64) -> Check {
        let w = format!("{} ≤ {limit}", what.into());
        decided(w, value, value <= limit)
    }

    /// `value ≥ limit`.
    pub fn at_least(what: impl Into<String>, value: f64, limit: f64) -> Check {
        let w = format!("{} ≥ {limit}", what.into());
        decided(w, value, value >= limit)
    }

    /// `|value − target| ≤ tol`.
    pub fn within(what: impl Into<String>, value: f64, target: f64, tol: f64) -> Check {
        let w = format!("|{} − {target}| ≤ {tol}", what.into());
        decided(w, value, (value - target).abs() <= tol)
    }

    /// `|value / target − 1| ≤ rel`.
    pub fn relative(what: impl Into<String>, value: f64, target: f64, rel: f64) -> Check {
        let w = format!("{} within {}% of {target:.4}", what.into(), rel * 100.0);
        decided(w, value, (value / target - 1.0).abs() <= rel)
    }

    /// Every step of `series` rises (`rising`) or falls, strictly. The value reported is
    /// the number of steps that go the wrong way.
    pub fn monotonic(what: impl Into<String>, series: &[f64], rising: bool) -> Check {
        let w = format!(
            "{} {} at every step",
            what.into(),
            if rising { "rises" } else { "falls" }
        );
        if series.len() < 2 || series.iter().any(|v| !v.is_finite()) {
            return Check {
                what: w,
                value: f64::NAN,
                passed: None,
            };
        }
        let wrong = series
            .windows(2)
            .filter(|p| if rising { p[1] <= p[0] } else { p[1] >= p[0] })
            .count();
        decided(w, wrong as f64, wrong == 0)
    }
}

/// The verdict of a set of checks: inconclusive if any is undecided, otherwise supported
/// exactly when all passed. No checks at all is inconclusive.
pub fn verdict(checks: &[Check]) -> Verdict {
    if checks.is_empty() || checks.iter().any(|c| c.passed.is_none()) {
        Verdict::Inconclusive
    } else if checks.iter().all(|c| c.passed == Some(true)) {
        Verdict::Supported
    } else {
        Verdict::NotSupported
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_decide_as_written() {
        assert_eq!(Check::at_most("x", 1.0, 1.0).passed, Some(true));
        assert_eq!(Check::at_most("x", 1.0 + 1e-12, 1.0).passed, Some(false));
        assert_eq!(Check::at_least("x", 0.5, 0.6).passed, Some(false));
        assert_eq!(Check::within("k", 4.4, 4.0, 0.5).passed, Some(true));
        assert_eq!(Check::within("k", 3.4, 4.0, 0.5).passed, Some(false));
        assert_eq!(Check::relative("a", 1.1, 1.0, 0.15).passed, Some(true));
        assert_eq!(Check::relative("a", 1.2, 1.0, 0.15).passed, Some(false));
        assert_eq!(Check::at_most("x", f64::NAN, 1.0).passed, None);
        assert!(Check::at_least("kink", 2.0, 1.5).what.contains("≥ 1.5"));
    }

    #[test]
    fn monotonic_counts_the_wrong_steps() {
        let c = Check::monotonic("e", &[3.0, 2.0, 1.0], false);
        assert_eq!((c.value, c.passed), (0.0, Some(true)));
        let c = Check::monotonic("e", &[3.0, 2.0, 2.0, 2.5], false);
        assert_eq!((c.value, c.passed), (2.0, Some(false)));
        assert_eq!(Check::monotonic("e", &[1.0, 2.0], true).passed, Some(true));
        assert_eq!(Check::monotonic("e", &[1.0], true).passed, None);
        assert_eq!(Check::monotonic("e", &[1.0, f64::NAN], true).passed, None);
    }

    #[test]
    fn verdicts_combine_checks() {
        let yes = Check::at_most("a", 0.0, 1.0);
        let no = Check::at_most("b", 2.0, 1.0);
        let unknown = Check::at_most("c", f64::NAN, 1.0);
        assert_eq!(verdict(std::slice::from_ref(&yes)), Verdict::Supported);
        assert_eq!(verdict(&[yes.clone(), no.clone()]), Verdict::NotSupported);
        assert_eq!(verdict(&[no, unknown.clone()]), Verdict::Inconclusive);
        assert_eq!(verdict(&[yes, unknown]), Verdict::Inconclusive);
        assert_eq!(verdict(&[]), Verdict::Inconclusive);
        assert_eq!(
            serde_json::to_string(&Verdict::NotSupported).unwrap(),
            "\"not supported\""
        );
    }
}
