//! Where each key of a block-style YAML text is: the line of every mapping
//! key by its dotted path (`offset.max_total_rad`), and of every block
//! sequence item (`filter.model.gravity[2]`). The settings file's errors
//! found after parsing (a value out of range, an unknown camera) name their
//! line through it, and the parser's errors (which give a line) name their
//! field. Flow collections (`[0, 0, -9.81]`) are one entry at their key's
//! line.

/// The key paths of a YAML text and their lines (1-based).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct KeyLines {
    /// (path, line, whether its value is written on its line).
    entries: Vec<(String, usize, bool)>,
}

impl KeyLines {
    /// Indexes `text`.
    pub fn of(text: &str) -> KeyLines {
        let mut entries = Vec::new();
        // Open mappings: (indent, path of the key), innermost last.
        let mut stack: Vec<(usize, String)> = Vec::new();
        // Items seen per sequence path.
        let mut items: Vec<(String, usize)> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = strip_comment(raw);
            let body = line.trim_start();
            if body.is_empty() || body.starts_with("---") {
                continue;
            }
            let indent = line.len() - body.len();
            if body == "-" || body.starts_with("- ") {
                stack.retain(|(d, _)| *d <= indent);
                let parent = stack.last().map(|(_, p)| p.clone()).unwrap_or_default();
                let n = next_index(&mut items, &parent);
                entries.push((format!("{parent}[{n}]"), i + 1, true));
                continue;
            }
            let Some(key) = key_of(body) else {
                continue;
            };
            stack.retain(|(d, _)| *d < indent);
            let path = match stack.last() {
                Some((_, p)) => format!("{p}.{key}"),
                None => key.to_string(),
            };
            let inline = value_on(text, i + 1).is_some();
            entries.push((path.clone(), i + 1, inline));
            stack.push((indent, path));
        }
        KeyLines { entries }
    }

    /// Whether `text` holds nothing but blank lines and comments.
    pub fn is_blank(text: &str) -> bool {
        text.lines().all(|l| strip_comment(l).trim().is_empty())
    }

    /// The line of `path`; a path inside a flow collection
    /// (`gravity: [0, 0, -9.81]`, `offset: {max_step_rad: 1}`) is its
    /// collection's line. `None`: not in the text.
    pub fn line_of(&self, path: &str) -> Option<usize> {
        let find = |p: &str| self.entries.iter().find(|e| e.0 == p);
        if let Some(e) = find(path) {
            return Some(e.1);
        }
        let mut p = path;
        while let Some(i) = p.rfind(['.', '[']) {
            p = &p[..i];
            if let Some(e) = find(p) {
                return e.2.then_some(e.1);
            }
        }
        None
    }

    /// The path of the key (or item) written on `line`, if any.
    pub fn path_at(&self, line: usize) -> Option<&str> {
        self.entries
            .iter()
            .rev()
            .find(|e| e.1 == line)
            .map(|e| e.0.as_str())
    }
}

/// The value written on `line` (1-based) after its key or item dash, if
/// any: what a type error is about.
pub fn value_on(text: &str, line: usize) -> Option<&str> {
    let body = strip_comment(text.lines().nth(line.checked_sub(1)?)?).trim();
    let value = match body.strip_prefix("- ") {
        Some(item) => item,
        None => &body[body.find(": ")? + 2..],
    };
    Some(value.trim()).filter(|v| !v.is_empty())
}

/// The next item index of the sequence at `parent`.
fn next_index(items: &mut Vec<(String, usize)>, parent: &str) -> usize {
    match items.iter_mut().find(|(p, _)| p == parent) {
        Some((_, n)) => {
            *n += 1;
            *n
        }
        None => {
            items.push((parent.to_string(), 0));
            0
        }
    }
}

/// The mapping key a line starts with (`key:` followed by a space or the
/// end), unquoted.
fn key_of(body: &str) -> Option<&str> {
    let (key, rest) = if let Some(q) = body.strip_prefix('"') {
        let end = q.find('"')?;
        (&q[..end], q[end + 1..].strip_prefix(':')?)
    } else if let Some(q) = body.strip_prefix('\'') {
        let end = q.find('\'')?;
        (&q[..end], q[end + 1..].strip_prefix(':')?)
    } else {
        let end = body
            .find(": ")
            .or_else(|| body.strip_suffix(':').map(str::len))?;
        (&body[..end], &body[end + 1..])
    };
    let plain = !key.is_empty() && !key.starts_with(['{', '[', '&', '*', '!', '?']);
    (plain && (rest.is_empty() || rest.starts_with(' '))).then_some(key.trim_end())
}

/// The line without a trailing `# comment` (a `#` at the start or after a
/// space, outside quotes).
fn strip_comment(line: &str) -> &str {
    let (mut single, mut double) = (false, false);
    let mut prev = ' ';
    for (i, c) in line.char_indices() {
        match c {
            '\'' if !double => single = !single,
            '"' if !single => double = !double,
            '#' if !single && !double && prev.is_whitespace() => return &line[..i],
            _ => {}
        }
        prev = c;
    }
    line
}
