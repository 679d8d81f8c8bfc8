//! JUnit XML, what CI systems (GitLab, Jenkins, GitHub's test reporters, Azure, Buildkite)
//! display: one `<testsuite>`, one `<testcase>` per scene; a threshold exceeded or a missing
//! render is a `<failure>`, a render that cannot be read an `<error>`.

use std::fmt::Write;

use super::{Status, Verdict};

/// `s` escaped for XML text and attributes (and stripped of the characters XML 1.0 cannot
/// hold).
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            '\t' | '\n' | '\r' => o.push(c),
            c if (c as u32) < 0x20 => {}
            c => o.push(c),
        }
    }
    o
}

/// The document for `verdicts` (in order), naming the suite `suite`; `extra` are the files
/// of the renders folder no scene claims (`file: why`), listed in the suite's output. A
/// warning is a passing case with `WARNING …` lines in its output; a failure's body ends
/// with its hints.
pub fn xml(suite: &str, verdicts: &[Verdict], extra: &[String]) -> String {
    let count = |s: Status| verdicts.iter().filter(|v| v.status == s).count();
    let failures = count(Status::Fail) + count(Status::Missing);
    let errors = count(Status::Error);
    let time: f64 = verdicts.iter().map(|v| v.seconds).sum();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<testsuites name=\"refshade verify\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" time=\"{time:.3}\">",
        verdicts.len()
    );
    let _ = writeln!(
        x,
        "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"0\" time=\"{time:.3}\">",
        esc(suite),
        verdicts.len()
    );
    for v in verdicts {
        let _ = write!(
            x,
            "    <testcase classname=\"refshade.verify\" name=\"{}\" time=\"{:.3}\"",
            esc(&v.name),
            v.seconds
        );
        let mut lines = v.failures.clone();
        lines.extend(v.hints.iter().map(|h| format!("hint: {}", h.message)));
        let body = lines.join("\n");
        match v.status {
            Status::Pass | Status::Warn => x.push_str(">\n"),
            Status::Fail | Status::Missing => {
                let kind = if v.status == Status::Fail {
                    "threshold"
                } else {
                    "missing"
                };
                let _ = writeln!(
                    x,
                    ">\n      <failure type=\"{kind}\" message=\"{}\">{}</failure>",
                    esc(v.failures.first().map_or("", |s| s.as_str())),
                    esc(&body)
                );
            }
            Status::Error => {
                let _ = writeln!(
                    x,
                    ">\n      <error type=\"unreadable\" message=\"{}\">{}</error>",
                    esc(v.failures.first().map_or("", |s| s.as_str())),
                    esc(&body)
                );
            }
        }
        let figures: Vec<String> = v
            .warnings
            .iter()
            .map(|w| format!("WARNING {w}"))
            .chain(v.figures.iter().map(|(k, f)| format!("{k} = {f:.6e}")))
            .collect();
        if !figures.is_empty() {
            let _ = writeln!(
                x,
                "      <system-out>{}</system-out>",
                esc(&figures.join("\n"))
            );
        }
        x.push_str("    </testcase>\n");
    }
    if !extra.is_empty() {
        let _ = writeln!(
            x,
            "    <system-out>files of the renders folder no scene claims (not verified):\n{}</system-out>",
            esc(&extra.join("\n"))
        );
    }
    x.push_str("  </testsuite>\n</testsuites>\n");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(name: &str, status: Status, failures: &[&str]) -> Verdict {
        Verdict {
            name: name.into(),
            status,
            render: None,
            failures: failures.iter().map(|s| s.to_string()).collect(),
            figures: [("rmse", 0.5)].into_iter().collect(),
            pixels: None,
            default_gate: None,
            warnings: Vec::new(),
            hints: Vec::new(),
            baseline: None,
            thresholds: Default::default(),
            reading: None,
            comparison: None,
            thumbnails: None,
            seconds: 0.25,
        }
    }

    #[test]
    fn one_case_per_scene_with_failures_and_errors_counted() {
        let x = xml(
            "refs <A&B>",
            &[
                v("a", Status::Pass, &[]),
                v("b", Status::Fail, &["flip = 0.2 > 0.1", "rmse = 1 > 0.5"]),
                v("c", Status::Missing, &["no render c.exr or c.png"]),
                v("d", Status::Error, &["d.png: cannot decode"]),
            ],
            &["stray.png".into()],
        );
        assert!(x.starts_with("<?xml version=\"1.0\""));
        assert!(x.contains("tests=\"4\" failures=\"2\" errors=\"1\""));
        assert!(x.contains("name=\"refs &lt;A&amp;B&gt;\""));
        assert_eq!(x.matches("<testcase ").count(), 4);
        assert!(x.contains("<failure type=\"threshold\" message=\"flip = 0.2 &gt; 0.1\">"));
        assert!(x.contains("<failure type=\"missing\""));
        assert!(x.contains("<error type=\"unreadable\""));
        assert!(x.contains("stray.png"));
        // balanced: every element opened is closed
        for tag in [
            "testsuites",
            "testsuite",
            "testcase",
            "failure",
            "error",
            "system-out",
        ] {
            assert_eq!(
                x.matches(&format!("<{tag}")).count() - if tag == "testsuite" { 1 } else { 0 },
                x.matches(&format!("</{tag}>")).count(),
                "{tag}"
            );
        }
        assert_eq!(esc("a\u{1}b'"), "ab&apos;");
    }
}
