//! Where in a scenario file a field is, and short excerpts of it, for error messages: every
//! error names the field and its line, and quotes at most [`EXCERPT_CHARS`] characters of the
//! input, however large the file.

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
        let mut excerpt = excerpt(&line.chars().skip(skip).collect::<String>(), EXCERPT_CHARS);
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

/// `std[3]` -> (`std`, [3]).
fn split_indexes(part: &str) -> (&str, Vec<usize>) {
    let key_end = part.find('[').unwrap_or(part.len());
    let indexes = part[key_end..]
        .split(['[', ']'])
        .filter_map(|i| i.parse().ok())
        .collect();
    (&part[..key_end], indexes)
}

fn floor_boundary(text: &str, mut i: usize) -> usize {
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// At most `max` characters of `text`, marked with `...` where cut.
pub fn excerpt(text: &str, max: usize) -> String {
    let mut chars = text.chars();
    let cut: String = chars.by_ref().take(max).collect();
    if chars.next().is_some() {
        format!("{cut}...")
    } else {
        cut
    }
}
