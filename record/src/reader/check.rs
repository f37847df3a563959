//! What a full read is checked against, once every chunk is in: the data section's CRC and the
//! summary's statistics ([`Counts`], what was read); and what zero CRCs leave unchecked.

use std::collections::BTreeMap;

use super::error::ReadError;
use super::run_file::RunFile;
use crate::Topic;
use crate::parse::Decoder;

/// Messages read, per topic and in all.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counts {
    /// Messages decoded per topic (every topic present, possibly 0).
    pub per_topic: BTreeMap<Topic, u64>,
    /// Messages on channels this build does not know.
    pub other: u64,
    /// Chunks read.
    pub chunks: usize,
    /// The chunks read whose CRC is zero (MCAP's "not computed"), by position in the file
    /// (0 = first) and byte offset: nothing but the data section's CRC checked their bytes.
    pub zero_crc_chunks: Vec<(usize, u64)>,
}

impl Counts {
    /// Messages decoded per topic name (`/truth`, …).
    pub fn by_name(&self) -> BTreeMap<String, u64> {
        self.per_topic
            .iter()
            .map(|(t, n)| (t.name().to_owned(), *n))
            .collect()
    }

    /// All messages decoded.
    pub fn total(&self) -> u64 {
        self.per_topic.values().sum()
    }
}

impl RunFile {
    /// What the file's CRCs leave unchecked, from [`data_crc_is_zero`](Self::data_crc_is_zero)
    /// and the zero chunk CRCs in `counts` (what [`for_each`](Self::for_each) returned); `None`
    /// when every CRC is there. In a file of this harness
    /// ([`written_by_this_harness`](Self::written_by_this_harness)), which computes every
    /// one, a zero CRC was put there after the file was written.
    pub fn unchecked(&self, counts: &Counts) -> Option<String> {
        let zero = &counts.zero_crc_chunks;
        if zero.is_empty() && !self.data_crc_is_zero() {
            return None;
        }
        let mut where_ = Vec::new();
        if !zero.is_empty() {
            let listed: Vec<String> = zero
                .iter()
                .take(5)
                .map(|(i, at)| format!("chunk {i} at byte {at}"))
                .collect();
            let more = zero.len() - listed.len();
            where_.push(format!(
                "{} of {} chunks ({}{})",
                zero.len(),
                counts.chunks,
                listed.join(", "),
                if more > 0 {
                    format!(", … and {more} more")
                } else {
                    String::new()
                }
            ));
        }
        if self.data_crc_is_zero() {
            where_.push("the data section (its DataEnd record)".to_owned());
        }
        let unchecked = match (self.data_crc_is_zero(), zero.is_empty()) {
            (true, true) => {
                "the bytes between the chunks (header, metadata, attachments, indexes) are \
                 checked by nothing"
            }
            (true, false) => {
                "those chunks and the bytes between the chunks are checked by nothing: a \
                 damaged byte there is read as data"
            }
            (false, _) => "the data section's CRC still checks every byte",
        };
        let who = if self.written_by_this_harness() {
            "which this harness's writer never leaves zero: the file was altered after it was \
             written"
                .to_owned()
        } else {
            format!(
                "as its writer ({}) may leave them (MCAP: not computed)",
                self.library().unwrap_or("unnamed")
            )
        };
        Some(format!(
            "{}: zero CRCs in {}, {who}; {unchecked}",
            self.path.display(),
            where_.join(" and ")
        ))
    }

    /// Checks the data section's CRC and the counts read against the summary's, and adds the
    /// messages per channel to `counts` by topic.
    pub(super) fn check_what_was_read(
        &self,
        data_hasher: &crc32fast::Hasher,
        per_channel: &BTreeMap<u16, u64>,
        mut counts: Counts,
    ) -> Result<Counts, ReadError> {
        if data_hasher.clone().finalize() != self.data_crc && self.data_crc != 0 {
            return Err(ReadError::DataCrc {
                path: self.path.clone(),
                saved: self.data_crc,
                calculated: data_hasher.clone().finalize(),
            });
        }
        for (id, n) in per_channel {
            match self.channels.get(id).map(|c| c.decoder) {
                Some(Decoder::Current(t)) => *counts.per_topic.entry(t).or_insert(0) += n,
                Some(Decoder::LegacyEvents) => {
                    *counts.per_topic.entry(Topic::Events).or_insert(0) += n;
                }
                _ => counts.other += n,
            }
        }
        // What was read must be what the index says is there.
        let total: u64 = per_channel.values().sum();
        if let Some(stated) = self.stated_total
            && stated != total
        {
            return Err(self.index_error(format!(
                "its statistics count {stated} messages, but the chunks hold {total}"
            )));
        }
        for (id, c) in &self.channels {
            let read = per_channel.get(id).copied().unwrap_or(0);
            if let Some(stated) = c.stated_count
                && stated != read
            {
                return Err(self.index_error(format!(
                    "its statistics count {stated} messages on {}, but the chunks hold {read}",
                    c.topic
                )));
            }
        }
        Ok(counts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{borrowed, flipped, foreign_with, opened, our_channels};

    #[test]
    fn a_flipped_bit_between_chunks_or_in_metadata_is_an_error() {
        let (dir, f) = opened("reader-between", 2000);
        // The message index after the first chunk, and the run metadata before it: outside any
        // chunk CRC, but inside the data section's.
        let span = f.spans[0];
        let bad = flipped(f.path(), span.offset + span.chunk_len + 20, 0, "index.mcap");
        let err = RunFile::open(&bad).unwrap().for_each(|_| {}).unwrap_err();
        assert!(matches!(err, ReadError::DataCrc { .. }), "{err}");
        let m = &f.metadata[0];
        let bad = flipped(f.path(), m.offset + m.length - 3, 0, "meta.mcap");
        let bad_file = RunFile::open(&bad).unwrap();
        assert!(bad_file.for_each(|_| {}).is_err());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_zero_crc_is_a_finding_in_a_file_of_ours_and_a_writers_choice_in_anothers() {
        // Ours, intact: every CRC there.
        let (dir, f) = opened("reader-zero-crc", 3000);
        assert!(f.written_by_this_harness(), "{:?}", f.library());
        assert!(f.library().unwrap().starts_with("pendulum-hil monitor "));
        let counts = f.for_each(|_| {}).unwrap();
        assert!(counts.zero_crc_chunks.is_empty());
        assert!(!f.data_crc_is_zero());
        assert_eq!(f.unchecked(&counts), None);
        // Another writer that computes no chunk or data CRC (MCAP allows it): said, as its
        // writer's choice.
        let ours = our_channels();
        let all = borrowed(&ours);
        let other = dir.join("no-crc.mcap");
        foreign_with(
            &other,
            &all,
            mcap::WriteOptions::new()
                .calculate_chunk_crcs(false)
                .calculate_data_section_crc(false),
        );
        let f = RunFile::open(&other).unwrap();
        assert!(!f.written_by_this_harness(), "{:?}", f.library());
        let counts = f.for_each(|_| {}).unwrap();
        assert_eq!(counts.zero_crc_chunks.len(), counts.chunks);
        assert!(f.data_crc_is_zero());
        let said = f.unchecked(&counts).unwrap();
        assert!(
            said.contains("zero CRCs in 1 of 1 chunks")
                && said.contains("may leave them")
                && said.contains("checked by nothing"),
            "{said}"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_long_list_of_zero_crc_chunks_says_how_many_more_there_are() {
        let (dir, f) = opened("reader-zero-crc-list", 100);
        // 8 zero chunk CRCs: 5 named, 3 counted.
        let counts = Counts {
            chunks: 9,
            zero_crc_chunks: (0..8).map(|i| (i, 1000 * i as u64)).collect(),
            ..f.for_each(|_| {}).unwrap()
        };
        let said = f.unchecked(&counts).unwrap();
        assert!(
            said.contains(
                "8 of 9 chunks (chunk 0 at byte 0, chunk 1 at byte 1000, chunk 2 at byte 2000, \
                 chunk 3 at byte 3000, chunk 4 at byte 4000, … and 3 more)"
            ),
            "{said}"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }
}
