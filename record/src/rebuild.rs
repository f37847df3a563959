//! [`rebuild`]: a recording whose writer was killed, or whose index is damaged, scanned from its
//! start ([`scan`]) and copied record by record into a new, finished and indexed file
//! ([`Rebuilder`]), for `monitor recover`.

use std::path::Path;

use anyhow::Result;
use mcap::records::MessageHeader;

use crate::scan::{Item, ScanEnd, scan};
use crate::writer::{RebuildStats, Rebuilder};

/// Copies every schema, channel, metadata record, attachment and message of every complete,
/// CRC-checked chunk of `broken` into `fixed` (which must not exist), and finishes it.
/// Returns what was kept and where the scan ended. On an error, `fixed` is removed.
pub fn rebuild(broken: &Path, fixed: &Path) -> Result<(RebuildStats, ScanEnd)> {
    let mut out = Rebuilder::create(fixed)?;
    let mut first_error: Option<anyhow::Error> = None;
    let end: ScanEnd = scan(broken, |item| {
        if first_error.is_some() {
            return;
        }
        let r = match item {
            Item::Schema(id, name, encoding, data) => out.schema(id, name, encoding, data),
            Item::Channel(c) => out.channel(
                c.id,
                c.schema_id,
                &c.topic,
                &c.message_encoding,
                &c.metadata,
            ),
            Item::Message {
                channel,
                sequence,
                log_time,
                publish_time,
                data,
            } => out.message(
                &MessageHeader {
                    channel_id: channel,
                    sequence,
                    log_time,
                    publish_time,
                },
                data,
            ),
            Item::Metadata(name, map) => out.metadata(name, map),
            Item::Attachment(name, media, data) => out.attachment(name, media, data),
        };
        if let Err(e) = r {
            first_error = Some(e);
        }
    })
    .inspect_err(|_| {
        let _ = std::fs::remove_file(fixed);
    })?;
    if let Some(e) = first_error {
        let _ = std::fs::remove_file(fixed);
        return Err(e.context(format!("writing {}", fixed.display())));
    }
    let kept = out.finish()?;
    Ok((kept, end))
}
