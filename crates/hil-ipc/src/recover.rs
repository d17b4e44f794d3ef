//! A recording whose recorder process died: the file it left (`<out>.<pid>.tmp`, readable up
//! to its last closed chunk) copied into the recording's place, with the fault.

use std::collections::BTreeMap;
use std::path::Path;

use mcap::records::{MessageHeader, Metadata};

use hil_record::read::Recording;
use hil_record::{RecordError, RUN_METADATA, SUMMARY_METADATA};

/// Copies every message that can be read from the cut recording `tmp` into `out` (complete,
/// with its footer), with the run's description and a summary holding only the fault
/// (`process`, `why`) and what was recovered; removes `tmp`. The line to print.
pub fn recover(tmp: &Path, out: &Path, fault: Option<(&str, &str)>) -> Result<String, RecordError> {
    let rec = Recording::read(tmp).map_err(|e| RecordError::Config(e.to_string()))?;
    let io = |source| RecordError::Io {
        path: out.to_path_buf(),
        source,
    };
    let mcap_err = |source| RecordError::Mcap {
        path: out.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(out).map_err(io)?;
    let mut w = mcap::WriteOptions::new()
        .profile("")
        .library(format!("hil-cli {} (recovered)", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .create(std::io::BufWriter::new(file))
        .map_err(mcap_err)?;
    w.write_metadata(&Metadata {
        name: RUN_METADATA.to_string(),
        metadata: rec.run.clone(),
    })
    .map_err(mcap_err)?;
    let mut ids = BTreeMap::new();
    for (old, c) in &rec.channels {
        let sid = w
            .add_schema(&c.schema_name, &c.schema_encoding, &c.schema_data)
            .map_err(mcap_err)?;
        let id = w
            .add_channel(sid, &c.topic, &c.message_encoding, &BTreeMap::new())
            .map_err(mcap_err)?;
        ids.insert(*old, id);
    }
    for m in &rec.messages {
        let Some(&channel_id) = ids.get(&m.channel_id) else {
            continue;
        };
        w.write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence: m.sequence,
                log_time: m.log_time_ns,
                publish_time: m.publish_time_ns,
            },
            &m.data,
        )
        .map_err(mcap_err)?;
    }
    let last_ns = rec
        .messages
        .iter()
        .map(|m| m.log_time_ns)
        .max()
        .unwrap_or(0);
    let (process, why) = fault.unwrap_or(("recorder", "unknown"));
    let summary = serde_json::json!({
        "fault": {
            "process": process,
            "why": why,
            "recovered_messages": rec.messages.len(),
            "last_log_time_s": last_ns as f64 * 1e-9,
            "cut": rec.cut,
        }
    });
    let mut meta = BTreeMap::new();
    meta.insert("summary".to_string(), summary.to_string());
    w.write_metadata(&Metadata {
        name: SUMMARY_METADATA.to_string(),
        metadata: meta,
    })
    .map_err(mcap_err)?;
    w.finish().map_err(mcap_err)?;
    drop(w);
    let _ = std::fs::remove_file(tmp);
    Ok(format!(
        "recorded {} (recovered after the {process} process was lost: {} messages up to {:.3} s)\n",
        out.display(),
        rec.messages.len(),
        last_ns as f64 * 1e-9
    ))
}
