//! The TOML walker and the error locator: syntax errors in the product's words, named by the
//! key (and the inline table) they are in, and semantic errors located at their field by
//! looking its path up in the parsed document.

use crate::scenario::ScenarioError;
use crate::settings::FieldError;

use super::load::Validator;

/// A TOML syntax error in the product's words, with the field it is in where that can be
/// told from the text: duplicate keys and tables are named, with where they were first set; a
/// value that is not a TOML value says what values look like.
pub(super) fn syntax_message(
    text: &str,
    span: Option<std::ops::Range<usize>>,
    message: &str,
) -> (String, String) {
    let Some(span) = span else {
        return (String::new(), format!("not valid TOML: {}", message.trim()));
    };
    let start = floor_boundary(text, span.start);
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let line = &text[line_start..line_end];
    let line_no = text[..line_start].matches('\n').count() + 1;
    let table = table_above(text, line_start);
    let header = is_header(line);
    let own_key = (!header)
        .then(|| line_key(line))
        .flatten()
        .map(str::to_string);
    // A value still open at the error (an array or inline table not closed) owns the error,
    // whatever the parser stumbled on after it; else the line's own key.
    let open = open_value_key(text, line_start);
    let header = header && open.is_none();
    let table = open.as_ref().map_or(table, |(t, ..)| t.clone());
    // Where the value of the key that owns the error starts.
    let value_start = open.as_ref().map(|(.., v)| *v).or_else(|| {
        own_key
            .as_ref()
            .and_then(|_| line.find('=').map(|i| line_start + i + 1))
    });
    let key = open.map(|(_, k, _)| k).or_else(|| own_key.clone());
    let own_key = own_key.filter(|k| Some(k) == key.as_ref());
    let field = match (&key, table.is_empty()) {
        (Some(k), false) => format!("{table}.{k}"),
        (Some(k), true) => k.clone(),
        (None, _) if header => header_name(line.trim()).to_string(),
        (None, _) => String::new(),
    };
    let lower = message.to_lowercase();
    let message = if lower.contains("duplicate") {
        if header {
            let name = header_name(line.trim());
            let first = text
                .lines()
                .enumerate()
                .find(|(_, l)| is_header(l) && header_name(l.trim()) == name)
                .map(|(i, _)| i + 1)
                .filter(|&i| i != line_no);
            format!(
                "the table `{name}` is defined twice{}; merge the two",
                first.map_or(String::new(), |i| format!(" (first on line {i})"))
            )
        } else if let Some(inner) = value_start
            .filter(|&v| v < start)
            .and_then(|v| inline_duplicate(text, v, start))
        {
            // A key repeated inside an inline table: name it and the table it is in.
            let owner = field.clone();
            let field = format!("{owner}{}.{}", inner.path, inner.key);
            let first = inner.first.map_or(String::new(), |at| {
                let (l, c) = line_column(text, at);
                format!(" (first set on line {l}, column {c})")
            });
            return (
                field,
                format!(
                    "duplicate key `{}` in `{owner}{}`{first}: each key may be set once",
                    inner.key, inner.path
                ),
            );
        } else {
            let name = key.clone().unwrap_or_else(|| "?".into());
            let first = text[..line_start]
                .lines()
                .enumerate()
                .filter(|(_, l)| line_key(l) == Some(name.as_str()))
                .map(|(i, _)| i + 1)
                .last();
            format!(
                "duplicate key `{name}`{}{}: each key may be set once",
                if table.is_empty() {
                    String::new()
                } else {
                    format!(" in table `{table}`")
                },
                first.map_or(String::new(), |i| format!(" (first set on line {i})"))
            )
        }
    } else if own_key.is_some() {
        let value = line.split_once('=').map_or("", |(_, v)| v);
        let value = value.split('#').next().unwrap_or("").trim();
        if value.is_empty() {
            "no value after `=`: give a number, a quoted string, true or false, an array `[...]` or a table `{...}`".to_string()
        } else if !value.starts_with(|c: char| c.is_alphabetic()) {
            format!("not valid TOML: {}", message.trim())
        } else {
            format!(
                "`{}` is not a value: give a number, a quoted string, true or false, an array `[...]` or a table `{{...}}`",
                value.chars().take(40).collect::<String>()
            )
        }
    } else {
        format!("not valid TOML: {}", message.trim())
    };
    (field, message)
}

/// The key a `key = value` line sets (unquoted), if it is one.
fn line_key(line: &str) -> Option<&str> {
    let (k, _) = line.split_once('=')?;
    let key = k.trim().trim_matches('"');
    (!key.is_empty() && !key.contains(['[', '{', ','])).then_some(key)
}

/// The table byte `at` is in: the last `[header]` before it (empty for the top level).
fn table_above(text: &str, at: usize) -> String {
    text[..at]
        .lines()
        .rev()
        .find(|l| is_header(l))
        .map(|l| header_name(l.trim()).to_string())
        .unwrap_or_default()
}

/// The table and key of the last key before `line_start` if its value is still open there
/// (more `[` or `{` than closed, outside strings and comments), and where its value starts.
fn open_value_key(text: &str, line_start: usize) -> Option<(String, String, usize)> {
    let mut end = line_start;
    while end > 0 {
        // The line before `end` (which starts a line): text[offset..end - 1].
        let offset = text[..end - 1].rfind('\n').map_or(0, |i| i + 1);
        let l = &text[offset..end - 1];
        end = offset;
        let Some(key) = line_key(l) else { continue };
        let value_start = offset + l.find('=').map_or(0, |i| i + 1);
        let mut depth = 0i32;
        let (mut in_string, mut in_comment) = (false, false);
        for c in text[value_start..line_start.max(value_start)].chars() {
            match c {
                '\n' => in_comment = false,
                _ if in_comment => {}
                '"' => in_string = !in_string,
                _ if in_string => {}
                '#' => in_comment = true,
                '[' | '{' => depth += 1,
                ']' | '}' => depth -= 1,
                _ => {}
            }
        }
        // Keyed by the table the key is in (a `[name]` line inside the open value is not one).
        return (depth > 0).then(|| (table_above(text, offset), key.to_string(), value_start));
    }
    None
}

/// A key repeated inside an inline table of a value.
struct InlineDuplicate {
    /// From the value to the inline table that holds the key: `[1]`, `.a[0]`.
    path: String,
    /// The key.
    key: String,
    /// Where the table first set it.
    first: Option<usize>,
}

/// The inline-table key at byte `at` of the value that starts at `value_start`, the path to
/// its table, and where that table first set the key: a walk over arrays (by index) and
/// inline tables (by key), outside strings and comments.
fn inline_duplicate(text: &str, value_start: usize, at: usize) -> Option<InlineDuplicate> {
    enum Frame {
        Array(usize),
        /// The key whose value is being read, and every key set so far, with its offset.
        Table(Option<String>, Vec<(String, usize)>),
    }
    let bare = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
    // The key that starts at byte `i`: bare (dotted too), or a basic or literal string.
    let key_at = |i: usize| -> Option<(String, usize)> {
        let rest = &text[i..];
        let q = rest.chars().next()?;
        if q == '"' || q == '\'' {
            let mut escaped = false;
            for (k, c) in rest.char_indices().skip(1) {
                if q == '"' && c == '\\' && !escaped {
                    escaped = true;
                    continue;
                }
                if c == q && !escaped {
                    return Some((rest[1..k].to_string(), i));
                }
                escaped = false;
            }
            return None;
        }
        let end = rest
            .find(|c: char| !(bare(c) || c == '.'))
            .unwrap_or(rest.len());
        (end > 0).then(|| (rest[..end].to_string(), i))
    };
    let mut frames: Vec<Frame> = Vec::new();
    // The string being read (its quote) and whether its next character is escaped.
    let (mut quote, mut in_comment, mut escaped): (Option<char>, bool, bool) = (None, false, false);
    // Where the current key of the innermost table started.
    let mut key_start: Option<usize> = None;
    let value = &text[value_start..at];
    for (k, c) in value.char_indices() {
        let i = value_start + k;
        if in_comment {
            in_comment = c != '\n';
            continue;
        }
        if let Some(q) = quote {
            if q == '"' && c == '\\' && !escaped {
                escaped = true;
                continue;
            }
            if c == q && !escaped {
                quote = None;
            }
            escaped = false;
            continue;
        }
        let expecting_key = matches!(frames.last(), Some(Frame::Table(None, _)));
        match c {
            '#' => in_comment = true,
            '"' | '\'' => {
                if expecting_key && key_start.is_none() {
                    key_start = Some(i);
                }
                quote = Some(c);
            }
            '[' => frames.push(Frame::Array(0)),
            '{' => {
                frames.push(Frame::Table(None, Vec::new()));
                key_start = None;
            }
            ']' | '}' => {
                frames.pop();
            }
            ',' => match frames.last_mut() {
                Some(Frame::Array(n)) => *n += 1,
                Some(Frame::Table(key, _)) => {
                    *key = None;
                    key_start = None;
                }
                None => {}
            },
            '=' => {
                if let (Some(Frame::Table(key, seen)), Some((name, offset))) =
                    (frames.last_mut(), key_start.take().and_then(key_at))
                {
                    seen.push((name.clone(), offset));
                    *key = Some(name);
                }
            }
            c if expecting_key && key_start.is_none() && bare(c) => key_start = Some(i),
            _ => {}
        }
    }
    let (key, _) = key_at(at)?;
    let Some(Frame::Table(None, seen)) = frames.last() else {
        return None;
    };
    let first = seen.iter().find(|(k, _)| *k == key).map(|(_, o)| *o);
    let mut path = String::new();
    for f in &frames[..frames.len() - 1] {
        match f {
            Frame::Array(n) => path.push_str(&format!("[{n}]")),
            Frame::Table(Some(k), _) => path.push_str(&format!(".{k}")),
            Frame::Table(None, _) => {}
        }
    }
    Some(InlineDuplicate { path, key, first })
}

/// Whether `line` is a table header, `[name]` or `[[name]]` (not a line of an array).
fn is_header(line: &str) -> bool {
    let t = line.trim_start();
    t.starts_with('[')
        && header_name(t)
            .chars()
            .next()
            .is_some_and(|c| c.is_alphabetic() || c == '_' || c == '"')
}

/// `name` of a `[name]` or `[[name]]` header line (comments dropped).
fn header_name(line: &str) -> &str {
    let line = line.split('#').next().unwrap_or("").trim();
    line.trim_matches(|c| c == '[' || c == ']').trim()
}

/// The largest char boundary of `text` at or before `i`.
fn floor_boundary(text: &str, i: usize) -> usize {
    let mut i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// A deserialisation message without Rust's type names: `invalid type: string "x", expected
/// f64` becomes `expected a number, found the string "x"`.
pub(super) fn plain_words(message: &str) -> String {
    let replace = [
        ("expected f64", "expected a number"),
        ("expected usize", "expected a whole number >= 0"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected i64", "expected a whole number"),
        ("expected a boolean", "expected true or false"),
        ("expected a string", "expected a quoted string"),
        ("expected a sequence", "expected an array `[...]`"),
        ("expected a map", "expected a table"),
        ("wanted string or table", "expected a quoted string"),
        ("invalid type: floating point", "found the number"),
        ("invalid type: integer", "found the whole number"),
        ("invalid type: string", "found the string"),
        ("invalid type: boolean", "found"),
        ("invalid type: sequence", "found an array"),
        ("invalid type: map", "found a table"),
        ("invalid value: integer", "found"),
        ("invalid length", "found a length of"),
        ("unknown variant", "unknown value"),
    ];
    let mut out = message.trim().to_string();
    for (from, to) in replace {
        out = out.replace(from, to);
    }
    // `found X, expected Y` reads better as `expected Y, found X`.
    if let Some((found, expected)) = out.split_once(", expected ")
        && found.starts_with("found")
    {
        out = format!("expected {expected}, {found}");
    }
    out
}

/// Line and column (1-based, in characters) of byte `offset` in `text`.
pub(super) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// A step of a field path.
#[derive(Clone)]
pub(super) enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

impl Validator<'_> {
    pub(super) fn error(&self, steps: &[Step], message: String) -> ScenarioError {
        let mut field = String::new();
        for step in steps {
            match step {
                Step::Key(k) => {
                    if !field.is_empty() {
                        field.push('.');
                    }
                    field.push_str(k);
                }
                Step::Index(i) => field.push_str(&format!("[{i}]")),
            }
        }
        let (line, column) = self
            .lookup(steps)
            .0
            .map_or((1, 1), |s| line_column(self.text, s));
        ScenarioError {
            file: self.path.to_path_buf(),
            line,
            column,
            field,
            message,
        }
    }

    /// Where `steps` leads in the document: the byte offset of its deepest part present, and
    /// whether the whole path is there and is an array.
    pub(super) fn lookup(&self, steps: &[Step]) -> (Option<usize>, bool) {
        let Ok(table) = toml::de::DeTable::parse(self.text) else {
            return (None, false);
        };
        let root = toml::de::DeValue::Table(table.into_inner());
        let mut node = &root;
        let mut best = None;
        for step in steps {
            let next = match step {
                Step::Key(k) => node.get(*k),
                Step::Index(i) => node.get(*i),
            };
            match next {
                Some(n) => {
                    node = n.get_ref();
                    best = Some(n.span().start);
                }
                None => return (best, false),
            }
        }
        (best, matches!(node, toml::de::DeValue::Array(_)))
    }

    /// The error of a settings table's field, located in the file (at the array element when
    /// the file gives an array, at the one number otherwise).
    pub(super) fn field_error(&self, table: &str, e: FieldError) -> ScenarioError {
        let mut steps = vec![Step::Key(table), Step::Key(e.field)];
        if let Some(i) = e.index
            && self.lookup(&steps).1
        {
            steps.push(Step::Index(i));
        }
        self.error(&steps, e.message)
    }
}
