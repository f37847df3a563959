//! Rotation into split files: [`Rotation`], which file of a split recording is being written
//! and when the next one starts, and [`open_split_file`], which creates one.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};

use super::file::{McapWriter, start_file};
use crate::{Attachment, Chunks, FILE_INDEX_KEY, RunMetadata, SPLIT_KEY, Topic, split_path};

/// [`open_file`](super::file::open_file) for a split file, whose name the recorder makes up: it
/// is written as `NAME.tmp` and renamed once its preamble is on disk, so that a split file that
/// exists always says what it is (its header, run metadata, scenario and channels), even when
/// the monitor dies while opening it. A kill in that moment leaves only the `.tmp` file, which
/// holds no message (and which `monitor run --force` removes with the rest).
pub(super) fn open_split_file(
    path: &Path,
    meta: RunMetadata,
    scenario_toml: &str,
    extra: &[Attachment],
    chunks: Chunks,
) -> Result<(McapWriter, [u16; Topic::ALL.len()])> {
    let tmp = runtime::tmp_path(path);
    let file = File::create(&tmp).with_context(|| format!("creating {}", path.display()))?;
    let started = start_file(file, meta, scenario_toml, extra, chunks)
        .with_context(|| format!("writing {}", path.display()))
        .and_then(|opened| {
            std::fs::rename(&tmp, path)
                .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
            Ok(opened)
        });
    if started.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    started
}

/// Where a split recording is: the next file's index and when it starts.
pub(super) struct Rotation {
    /// The unsplit name (`DIR/run.mcap`).
    base: PathBuf,
    /// The period [ns of plant time].
    every_ns: u64,
    /// Plant time at which the next file starts [ns].
    next_ns: u64,
    /// Index of the file being written.
    index: u32,
    /// The run metadata, without the file index.
    meta: RunMetadata,
    scenario: String,
    /// The other attachments, in every file.
    extra: Vec<Attachment>,
    /// Every file's chunk compression.
    chunks: Chunks,
}

impl Rotation {
    /// A recording of `base` (`DIR/run.mcap`) split every `every` of plant time, at its first
    /// file.
    pub(super) fn new(
        base: &Path,
        every: Duration,
        meta: RunMetadata,
        scenario_toml: &str,
        extra: &[Attachment],
        chunks: Chunks,
    ) -> Self {
        Self {
            base: base.to_owned(),
            every_ns: u64::try_from(every.as_nanos()).unwrap_or(u64::MAX).max(1),
            next_ns: u64::try_from(every.as_nanos()).unwrap_or(u64::MAX).max(1),
            index: 0,
            meta,
            scenario: scenario_toml.to_owned(),
            extra: extra.to_vec(),
            chunks,
        }
    }

    /// The file being written (`DIR/run-NNN.mcap`).
    pub(super) fn path(&self) -> PathBuf {
        split_path(&self.base, self.index)
    }

    /// Files started so far.
    pub(super) fn files(&self) -> u32 {
        self.index + 1
    }

    /// Whether the `/truth` sample of plant time `t_ns` [ns] starts the next file; if so, the
    /// next file becomes the one being written.
    pub(super) fn advance(&mut self, t_ns: u64) -> bool {
        if t_ns < self.next_ns {
            return false;
        }
        self.index += 1;
        self.next_ns = (t_ns / self.every_ns)
            .saturating_add(1)
            .saturating_mul(self.every_ns);
        true
    }

    /// Creates the file being written ([`open_split_file`]) with its run metadata.
    pub(super) fn open(&self) -> Result<(McapWriter, [u16; Topic::ALL.len()])> {
        open_split_file(
            &self.path(),
            self.file_meta(),
            &self.scenario,
            &self.extra,
            self.chunks,
        )
    }

    /// The run metadata of the file being written.
    fn file_meta(&self) -> RunMetadata {
        let mut meta = self.meta.clone();
        meta.insert(FILE_INDEX_KEY.to_owned(), self.index.to_string());
        meta.insert(
            SPLIT_KEY.to_owned(),
            (self.every_ns as f64 * 1e-9).to_string(),
        );
        meta
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{SCENARIO, meta, push_all, records, same_bits, scratch_dir};
    use crate::{
        Item, PROVENANCE_METADATA_NAME, Record, Recorder, WhenFull, read_metadata, read_records,
        read_scenario, scan,
    };

    #[test]
    fn a_split_recording_rotates_on_plant_time_and_loses_nothing() {
        let dir = scratch_dir("split");
        let base = dir.join("run.mcap");
        // 250 ticks of 1 ms, split every 100 ms: ticks 0-99, 100-199, 200-249; a rig
        // calibration attached beside the scenario, in every file.
        let written = records(250, 0);
        let calibration = Attachment {
            name: crate::RIG_CALIBRATION_ATTACHMENT.to_owned(),
            media_type: crate::RIG_CALIBRATION_MEDIA_TYPE.to_owned(),
            data: b"[angle]\ncounts_per_rad = 651.9\n".to_vec(),
        };
        let mut rec = Recorder::create_for_run(
            &base,
            meta(),
            SCENARIO,
            std::slice::from_ref(&calibration),
            WhenFull::Wait,
            Some(Duration::from_millis(100)),
            Chunks::Zstd,
        )
        .unwrap();
        push_all(&mut rec, &written);
        rec.metadata(PROVENANCE_METADATA_NAME, meta());
        let stats = rec.finish().unwrap();
        assert_eq!(stats.files, 3);
        assert_eq!(stats.total_messages(), 1250);
        assert!(!base.exists());
        let files = crate::split_files(&dir);
        assert_eq!(
            files,
            (0..3).map(|i| split_path(&base, i)).collect::<Vec<_>>()
        );
        let bytes: u64 = files
            .iter()
            .map(|f| std::fs::metadata(f).unwrap().len())
            .sum();
        assert_eq!(stats.bytes, bytes);
        let mut back = Vec::new();
        for (i, f) in files.iter().enumerate() {
            let mut m = read_metadata(f).unwrap();
            assert_eq!(m.remove(FILE_INDEX_KEY), Some(i.to_string()));
            assert_eq!(m.remove(SPLIT_KEY).as_deref(), Some("0.1"));
            assert_eq!(m, meta());
            assert_eq!(read_scenario(f).unwrap(), SCENARIO);
            assert_eq!(
                crate::read_attachment(f, "rig.toml").unwrap().as_deref(),
                Some(&calibration.data[..])
            );
            let has_provenance = crate::read_metadata_named(f, PROVENANCE_METADATA_NAME);
            assert_eq!(has_provenance.is_ok(), i == 2, "{}", f.display());
            let records = read_records(f).unwrap();
            // Each file starts with the truth of its first tick; the records received before it
            // (that tick's measurement, command, telemetry) are in the file before.
            let truth: Vec<u64> = records
                .iter()
                .filter(|r| r.topic() == Topic::Truth)
                .map(Record::seq)
                .collect();
            let first = 100 * i as u64;
            assert_eq!(truth, (first..(first + 100).min(250)).collect::<Vec<_>>());
            back.extend(records);
        }
        assert_eq!(back.len(), written.len());
        assert!(back.iter().zip(&written).all(|(a, b)| same_bits(a, b)));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_split_file_that_exists_already_names_its_channels() {
        // What a monitor killed right after opening a (split) file leaves: no `.tmp`, and
        // a file whose preamble is on disk, so that `monitor recover` rebuilds a recording.
        let dir = scratch_dir("preamble");
        let path = dir.join("run-002.mcap");
        let (writer, _) = open_split_file(&path, meta(), SCENARIO, &[], Chunks::Zstd).unwrap();
        assert!(!runtime::tmp_path(&path).exists());
        let mut topics = Vec::new();
        let end = scan(&path, |item| {
            if let Item::Channel(c) = item {
                topics.push(c.topic.clone());
            }
        })
        .unwrap();
        assert!(!end.finished);
        assert_eq!(topics, Topic::ALL.map(|t| t.name().to_owned()));
        drop(writer);
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["run-002.mcap"]);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
