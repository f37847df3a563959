//! Text that came from a user (a scenario's name, a key of a file, a path, a child's log line),
//! made safe to print: [`printable`] is the one function every report, message and title
//! passes such a string through; [`excerpt`] cuts one short for a message.

use std::borrow::Cow;

/// `text` with every control character escaped as Rust writes it (`\n`, `\t`, `\0`,
/// `\u{1b}`), and the bidirectional overrides and isolates as well (`\u{202e}`: they reorder
/// what a terminal or an editor shows), so that a string from a file cannot move the cursor,
/// clear a terminal, end a line of a report or hide a part of itself. Everything else, other
/// scripts included, is kept as it is; text without such a character is returned as it is.
pub fn printable(text: &str) -> Cow<'_, str> {
    if !text.chars().any(needs_escape) {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if needs_escape(c) {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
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

/// A control character (Unicode's Cc: C0, DEL, C1), or a bidirectional mark, embedding,
/// override or isolate.
fn needs_escape(c: char) -> bool {
    c.is_control()
        || matches!(
            c,
            '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}'
        )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped_and_everything_else_kept() {
        assert_eq!(
            printable("a\u{1b}[31mred\0\nline\ttab\u{7f}\u{9b}"),
            "a\\u{1b}[31mred\\0\\nline\\ttab\\u{7f}\\u{9b}"
        );
        assert_eq!(printable("x\u{202e}gnp.exe"), "x\\u{202e}gnp.exe");
        // Nothing to escape: the same text, not a copy.
        assert!(matches!(
            printable("case2-hrntsmc+faults"),
            Cow::Borrowed(_)
        ));
        assert_eq!(
            printable("Pendel ü 振り子 \\ \"q\""),
            "Pendel ü 振り子 \\ \"q\""
        );
    }
}
