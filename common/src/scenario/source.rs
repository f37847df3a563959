//! Where in a scenario file a field is, and short excerpts of it, for error messages: every
//! error names the field and its line, and quotes at most [`EXCERPT_CHARS`] characters of the
//! input, however large the file.

// With the other text helpers (`safety` cuts text too); `scenario::excerpt` still names it.
pub use crate::text::excerpt;
use toml::de::{DeTable, DeValue};

/// Most characters of the input an error message quotes.
pub const EXCERPT_CHARS: usize = 60;

/// The text of a scenario file, parsed with spans where it parses.
pub(super) struct Source<'a> {
    text: &'a str,
    table: Option<toml::Spanned<DeTable<'a>>>,
}

impl<'a> Source<'a> {
    pub(super) fn new(text: &'a str) -> Self {
        Self {
            text,
            table: DeTable::parse(text).ok(),
        }
    }

    /// The 1-based line of byte `offset`.
    pub(super) fn line_at(&self, offset: usize) -> usize {
        let end = offset.min(self.text.len());
        self.text[..floor_boundary(self.text, end)]
            .lines()
            .count()
            .max(1)
            + usize::from(self.text[..end].ends_with('\n'))
    }

    /// The 1-based column (in characters) of byte `offset`, and at most [`EXCERPT_CHARS`]
    /// characters of its line around it.
    pub(super) fn around(&self, offset: usize) -> (usize, String) {
        let offset = floor_boundary(self.text, offset.min(self.text.len()));
        let start = self.text[..offset].rfind('\n').map_or(0, |i| i + 1);
        let end = self.text[offset..]
            .find('\n')
            .map_or(self.text.len(), |i| offset + i);
        let column = self.text[start..offset].chars().count() + 1;
        let line = &self.text[start..end];
        // Keep the offending character in view: start the excerpt a little before it.
        let skip = column.saturating_sub(EXCERPT_CHARS / 2 + 1);
        let mut excerpt = quoted(&line.chars().skip(skip).collect::<String>());
        if skip > 0 {
            excerpt = format!("...{excerpt}");
        }
        (column, excerpt)
    }

    /// The line where `path` (`controller.r1`, `faults.noise.std[3]`) is set in the file, or
    /// that of its deepest part that is (`[controller]` for a key that is not there); `None`
    /// if the file does not mention it (it comes from the `base` preset).
    pub(super) fn line_of(&self, path: &str) -> Option<usize> {
        let table = self.table.as_ref()?;
        let mut value: Option<&DeValue> = None;
        let mut tab: &DeTable = table.get_ref();
        let mut offset = None;
        for part in path.split('.').filter(|p| !p.is_empty()) {
            let (key, indexes) = split_indexes(part);
            if let Some(v) = value {
                let DeValue::Table(t) = v else { break };
                tab = t;
            }
            let Some((k, v)) = tab.iter().find(|(k, _)| k.get_ref().as_ref() == key) else {
                break;
            };
            offset = Some(k.span().start);
            let mut v = v;
            for i in indexes {
                let DeValue::Array(a) = v.get_ref() else {
                    break;
                };
                let Some(e) = a.get(i) else { break };
                offset = Some(e.span().start);
                v = e;
            }
            value = Some(v.get_ref());
        }
        offset.map(|o| self.line_at(o))
    }

    /// The first key of the table at `path` whose value is not a number (what a "expected
    /// f64" error inside a tagged table such as `[controller]` is about).
    pub(super) fn non_number_in(&self, path: &str) -> Option<String> {
        let mut tab: &DeTable = self.table.as_ref()?.get_ref();
        for part in path.split('.').filter(|p| !p.is_empty()) {
            let (_, v) = tab.iter().find(|(k, _)| k.get_ref().as_ref() == part)?;
            let DeValue::Table(t) = v.get_ref() else {
                return None;
            };
            tab = t;
        }
        tab.iter()
            .find(|(k, v)| {
                k.get_ref().as_ref() != "kind"
                    && !matches!(v.get_ref(), DeValue::Integer(_) | DeValue::Float(_))
            })
            .map(|(k, _)| format!("{path}.{}", k.get_ref()))
    }
}

/// `std[3]` -> (`std`, [3]): the trailing `[N]` groups are indexes, the rest is the key (which
/// may hold brackets of its own: a quoted key such as `"\u{1b}[2J"`).
fn split_indexes(part: &str) -> (&str, Vec<usize>) {
    let mut key = part;
    let mut indexes = Vec::new();
    while let Some(rest) = key.strip_suffix(']')
        && let Some((k, i)) = rest.rsplit_once('[')
        && let Ok(i) = i.parse()
    {
        indexes.push(i);
        key = k;
    }
    indexes.reverse();
    (key, indexes)
}

fn floor_boundary(text: &str, mut i: usize) -> usize {
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// What an error quotes of one piece of the input (a key, a line): at most [`EXCERPT_CHARS`]
/// characters of it, its control characters escaped ([`crate::text::printable`]).
pub(super) fn quoted(text: &str) -> String {
    crate::text::printable(&excerpt(text, EXCERPT_CHARS)).into_owned()
}

/// A parser's message with every part it quotes from the input (between backticks or double
/// quotes: ``unknown field `KEY` ``, `string "VALUE"`) cut to [`EXCERPT_CHARS`] characters, and
/// its control characters escaped: the parser quotes a 900 000-character key whole.
pub(super) fn shorten_quotes(message: &str) -> String {
    let mut out = String::with_capacity(message.len().min(1024));
    // The open quote's delimiter and the characters kept of it so far.
    let mut open: Option<(char, usize)> = None;
    let mut escaped = false;
    for c in message.chars() {
        match open {
            None => {
                out.push(c);
                if c == '`' || c == '"' {
                    open = Some((c, 0));
                }
            }
            Some((delim, kept)) => {
                let closes = c == delim && !escaped;
                escaped = delim == '"' && c == '\\' && !escaped;
                if closes {
                    if kept > EXCERPT_CHARS {
                        out.push_str("...");
                    }
                    out.push(c);
                    open = None;
                } else {
                    if kept < EXCERPT_CHARS {
                        out.push(c);
                    }
                    open = Some((delim, kept + 1));
                }
            }
        }
    }
    if open.is_some_and(|(_, kept)| kept > EXCERPT_CHARS) {
        out.push_str("...");
    }
    crate::text::printable(&out).into_owned()
}
