//! After the children have stopped: the facts, the report and the verdict.

use std::collections::BTreeMap;

/// The links that lost anything, with their counts (`"3 on truth@monitor, 256 on
/// recorder_queue"`), or `None` if nothing was lost.
pub(super) fn losses(dropped: &BTreeMap<String, u64>) -> Option<String> {
    let lost: Vec<String> = dropped
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(link, n)| format!("{n} on {link}"))
        .collect();
    (!lost.is_empty()).then(|| lost.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn losses_name_every_link_that_lost_anything() {
        let mut dropped = BTreeMap::from([
            ("truth@monitor".to_owned(), 0),
            ("recorder_queue".to_owned(), 0),
        ]);
        assert_eq!(losses(&dropped), None);
        dropped.insert("recorder_queue".to_owned(), 4605);
        dropped.insert("command@plant".to_owned(), 2);
        assert_eq!(
            losses(&dropped).as_deref(),
            Some("2 on command@plant, 4605 on recorder_queue")
        );
    }
}
