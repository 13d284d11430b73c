//! A cheap pre-scan of an XML text's element nesting, run before urdf-rs
//! parses a URDF: its XML tree is built, printed and read back by
//! functions that recurse once per nesting level, so a file nested tens of
//! thousands of elements deep overflows the stack (an abort, not an
//! error). Real URDFs nest a handful of levels.
//!
//! The scan follows the tokens of the parser urdf-rs reads with
//! (RustyXML): comments end at the first `-->`, CDATA at the first `]]>`,
//! processing instructions at the first `?>`, other `<!` declarations
//! (`DOCTYPE`) at the first `>`, and a tag at the first `>` outside a
//! quoted attribute value. Where the two could disagree the scan counts
//! deeper, never shallower.

/// The deepest element nesting a URDF may have (`<robot>` is level 1).
pub const MAX_URDF_DEPTH: usize = 256;

/// The 1-based line of the first start tag nested deeper than `limit`, if
/// any.
pub(super) fn too_deep(text: &str, limit: usize) -> Option<usize> {
    let b = text.as_bytes();
    let mut depth = 0usize;
    let mut i = 0;
    while let Some(off) = b[i..].iter().position(|&c| c == b'<') {
        i += off;
        let rest = &b[i..];
        i = if rest.starts_with(b"<!--") {
            skip_past(b, i + 4, b"-->")
        } else if rest.starts_with(b"<![CDATA[") {
            skip_past(b, i + 9, b"]]>")
        } else if rest.starts_with(b"<?") {
            skip_past(b, i + 2, b"?>")
        } else if rest.starts_with(b"<!") {
            skip_past(b, i + 2, b">")
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            tag_end(b, i + 2).0
        } else {
            let (end, self_closing) = tag_end(b, i + 1);
            if !self_closing {
                depth += 1;
                if depth > limit {
                    return Some(line_of(b, i));
                }
            }
            end
        };
    }
    None
}

/// The index just past the first `needle` at or after `from` (the end of
/// the text if there is none).
fn skip_past(b: &[u8], from: usize, needle: &[u8]) -> usize {
    b.get(from..)
        .and_then(|s| s.windows(needle.len()).position(|w| w == needle))
        .map_or(b.len(), |k| from + k + needle.len())
}

/// The index just past the `>` closing the tag whose name starts at
/// `from` (a `>` inside a quoted attribute value does not close it), and
/// whether the tag is self-closing (`/>`).
fn tag_end(b: &[u8], from: usize) -> (usize, bool) {
    let mut quote = None;
    for (k, &c) in b.iter().enumerate().skip(from) {
        match (quote, c) {
            (Some(q), _) if c == q => quote = None,
            (Some(_), _) => {}
            (None, b'"' | b'\'') => quote = Some(c),
            (None, b'>') => return (k + 1, b[k - 1] == b'/'),
            (None, _) => {}
        }
    }
    (b.len(), false)
}

/// The 1-based line of byte `at`.
fn line_of(b: &[u8], at: usize) -> usize {
    1 + b[..at].iter().filter(|&&c| c == b'\n').count()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nested(n: usize) -> String {
        format!("{}{}", "<x>".repeat(n), "</x>".repeat(n))
    }

    #[test]
    fn the_depth_is_counted_and_the_first_line_too_deep_named() {
        assert_eq!(too_deep(&nested(4), 4), None);
        assert_eq!(too_deep(&nested(5), 4), Some(1));
        let lines = "<a>\n<b>\n<c>\n</c></b></a>";
        assert_eq!(too_deep(lines, 2), Some(3));
        // Siblings do not add up: closing tags come back up.
        let wide = "<r>".to_string() + &"<x><y/></x>".repeat(1000) + "</r>";
        assert_eq!(too_deep(&wide, 2), None);
    }

    #[test]
    fn comments_cdata_instructions_declarations_and_quotes_are_not_tags() {
        let deep = "<x>".repeat(10);
        for hidden in [
            format!("<!-- {deep} -->"),
            format!("<![CDATA[ {deep} ]]>"),
            format!("<?pi {deep} ?>"),
            "<!DOCTYPE robot>".to_string(),
            format!("<y a=\"{deep}\" b='>' />"),
        ] {
            let text = format!("<?xml version=\"1.0\"?><r>{hidden}<z/></r>");
            assert_eq!(too_deep(&text, 2), None, "{text}");
        }
        // A `/>` inside a quoted value does not make the tag self-closing;
        // a `>` inside one does not end it.
        let quoted = "<a v=\"/>\"><b w='>'><c/></b></a>";
        assert_eq!(too_deep(quoted, 1), Some(1));
        assert_eq!(too_deep(quoted, 2), None);
        // A comment ends at its first `-->`: what follows is counted.
        assert_eq!(too_deep("<!-- a --><x><x><x>", 2), Some(1));
    }

    #[test]
    fn unterminated_constructs_end_the_scan_without_a_panic() {
        for text in ["<", "<!--", "<![CDATA[", "<?", "<!", "</", "<a b=\"", "<a"] {
            assert_eq!(too_deep(text, 1), None, "{text}");
        }
        // An unterminated start tag counts (the parser refuses it anyway).
        assert_eq!(too_deep("<a><b", 1), Some(1));
    }
}
