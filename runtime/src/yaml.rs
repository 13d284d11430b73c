//! YAML in: every file tagan reads (rig, bundle, capture set, topic map,
//! pose file, controller settings, lens files) is parsed by [`from_str`],
//! so each gets the parser's budget (nodes, nesting depth, alias
//! expansion: serde-saphyr's defaults refuse billion-laughs and
//! 100k-deep nesting) and an error of one line. YAML out: every number a
//! hand-written YAML text holds is spelt by [`number`].

use serde::de::DeserializeOwned;

/// Parses `text` as a `T`; the error is [`error_line`]'s one line, which
/// the loader prefixes with the file it read.
pub fn from_str<T: DeserializeOwned>(text: &str) -> Result<T, String> {
    serde_saphyr::from_str(text).map_err(|e| error_line(&e))
}

/// The parser's error as one line (`line 4 column 3: duplicate mapping
/// key: /a`): no source snippet, no `-->` excerpt or note lines, no hint
/// at parser options.
pub fn error_line(e: &serde_saphyr::Error) -> String {
    let full = e.without_snippet().to_string();
    let mut first = full.lines().next().unwrap_or_default();
    first = first.strip_prefix("error: ").unwrap_or(first);
    for tail in [", set DuplicateKeyPolicy", " at line "] {
        first = first.find(tail).map_or(first, |i| &first[..i]);
    }
    let located = first.starts_with("line ");
    match e.location().filter(|l| l.line() > 0 && !located) {
        Some(l) => format!("line {} column {}: {first}", l.line(), l.column()),
        None => first.to_string(),
    }
}

/// A number in its shortest round-trip form, spelt so that YAML 1.1
/// readers (PyYAML, OpenCV) take it as a float too: always a decimal point
/// before an exponent, and a signed exponent (`1.0e-7`, `1.5e+21`; a bare
/// `1e-7` is a string to YAML 1.1); `.nan`, `.inf`, `-.inf`.
pub fn number(v: f64) -> String {
    if v.is_nan() {
        return ".nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { ".inf" } else { "-.inf" }.into();
    }
    let s = format!("{v:?}");
    let Some(k) = s.find('e') else {
        return s;
    };
    let (mantissa, exp) = (&s[..k], &s[k + 1..]);
    let dot = if mantissa.contains('.') { "" } else { ".0" };
    let sign = if exp.starts_with('-') { "" } else { "+" };
    format!("{mantissa}{dot}e{sign}{exp}")
}

#[cfg(test)]
mod tests {
    use super::from_str;

    /// Every spelling reads back to the same bits, and carries YAML 1.1's
    /// float shape (a dot before the exponent, a signed exponent).
    #[test]
    fn numbers_read_back_exactly_and_as_yaml_1_1_floats() {
        for v in [
            0.0,
            -0.0,
            1.0,
            0.31,
            1e-7,
            -2.5e-12,
            1.5e21,
            1e300,
            5e-324,
            f64::MAX,
        ] {
            let s = super::number(v);
            let back: f64 = from_str(&s).unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{s}");
            if let Some(k) = s.find('e') {
                assert!(s[..k].contains('.'), "{s}");
                assert!(matches!(&s[k + 1..k + 2], "+" | "-"), "{s}");
            }
        }
        assert_eq!(super::number(1e-7), "1.0e-7");
        assert_eq!(super::number(1.5e21), "1.5e+21");
        assert_eq!(super::number(f64::NEG_INFINITY), "-.inf");
        let nan: f64 = from_str(&super::number(f64::NAN)).unwrap();
        assert!(nan.is_nan());
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Doc {
        a: f64,
        b: Option<serde_json::Value>,
    }

    /// Every refusal is one line with its place, whatever the cause: a
    /// bomb, deep nesting, a duplicate key, an unknown field.
    #[test]
    fn every_refusal_is_one_line_naming_its_place() {
        let laughs = (1..9).fold(
            "b: {l0: &a0 [x, x, x, x, x, x, x, x, x]".to_string(),
            |s, k| {
                format!(
                    "{s}, l{k}: &a{k} [{}]",
                    vec![format!("*a{}", k - 1); 9].join(", ")
                )
            },
        ) + "}\na: 1\n";
        let deep = format!("a: 1\nb: {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
        let cases = [
            (laughs, "budget"),
            (deep, "recursion"),
            ("a: 1\na: 2\n".to_string(), "duplicate"),
            ("a: 1\nc: 2\n".to_string(), "unknown field `c`"),
        ];
        for (text, what) in cases {
            let e = from_str::<Doc>(&text).unwrap_err();
            assert!(e.contains(what), "{what}: {e}");
            assert!(e.starts_with("line "), "{e}");
            assert_eq!(e.lines().count(), 1, "{e}");
        }
    }
}
