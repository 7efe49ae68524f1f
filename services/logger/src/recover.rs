//! Recovery of a log whose end is missing (the logger was killed or lost power): the messages of
//! every complete chunk are read linearly and written into a new, complete file with summary and
//! indexes. What the open chunk held at the moment of the crash is lost: at most the flush
//! interval.

use std::path::Path;

use heliwind_shared::capture::{CaptureError, CaptureWriter, read_capture_lenient};
use heliwind_shared::cli::{check_output_file, refuse_output_over_inputs};

/// What recovery found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovered {
    /// Messages copied.
    pub messages: usize,
    /// Why the input ended early, if it did.
    pub damage: Option<String>,
}

/// `heliwind-logger --recover`: checks that `out` can be written and is not `broken` itself,
/// recovers, and says what it did.
pub fn recover_into(broken: &Path, out: &Path) -> anyhow::Result<String> {
    refuse_output_over_inputs(out, &[("file to recover", broken)])?;
    check_output_file(out)?;
    let r = recover(broken, out)?;
    let mut said = format!("recovered {} messages into {}", r.messages, out.display());
    if let Some(damage) = r.damage {
        said.push_str(&format!("\nthe input ended early: {damage}"));
    }
    Ok(said)
}

/// Copies every readable message of `broken` into a complete file at `out`.
pub fn recover(broken: &Path, out: &Path) -> Result<Recovered, CaptureError> {
    let (capture, damage) = read_capture_lenient(broken)?;
    let mut writer = CaptureWriter::create(out)?;
    for record in &capture.records {
        record
            .message
            .write_to(&mut writer, &record.topic, record.publish_time)?;
    }
    writer.finish()?;
    Ok(Recovered {
        messages: capture.records.len(),
        damage: damage.map(|d| d.to_string()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use heliwind_shared::capture::read_capture;
    use heliwind_shared::messages::Imu;

    #[test]
    fn a_file_that_is_not_mcap_is_refused_and_nothing_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("notes.txt");
        std::fs::write(&path, "not a log\n").unwrap();
        let out = dir.path().join("fixed.mcap");
        let err = recover(&path, &out).unwrap_err();
        assert!(matches!(err, CaptureError::NotMcap { .. }), "{err:?}");
        assert!(err.to_string().contains("notes.txt"), "{err}");
        assert!(!out.exists());
    }

    #[test]
    fn a_log_cut_after_a_flush_recovers_everything_flushed() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cut.mcap");
        let mut w = CaptureWriter::create(&path).unwrap();
        for i in 0..100u64 {
            w.write(
                "/sensors/imu",
                &Imu {
                    t_ns: i,
                    ..Default::default()
                },
            )
            .unwrap();
        }
        w.flush().unwrap();
        for i in 100..120u64 {
            w.write(
                "/sensors/imu",
                &Imu {
                    t_ns: i,
                    ..Default::default()
                },
            )
            .unwrap();
        }
        // Simulate the crash: the writer never finishes.
        std::mem::forget(w);
        assert!(
            read_capture(&path).is_err(),
            "an unfinished file is not complete"
        );
        let out = dir.path().join("fixed.mcap");
        let r = recover(&path, &out).unwrap();
        assert!(r.messages >= 100, "{r:?}");
        assert_eq!(read_capture(&out).unwrap().records.len(), r.messages);
    }
}
