//! `hil-cli replay`: the model re-run against a recording's interface wrenches, compared with
//! the recorded model trajectory bit for bit.

use super::error::{BadInput, CliError};
use super::outputs::print_stdout;
use clap::Args;
use hil_report::report::{load, replay as replay_recording};
use std::fmt::Write as _;
use std::path::PathBuf;

/// The arguments of `replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// The recording.
    file: PathBuf,
}

/// Replays, prints the verdict (and the first difference).
pub fn replay(args: ReplayArgs) -> Result<(), CliError> {
    let file = &args.file;
    let run = load(file)?;
    let r = replay_recording(&run)?;
    let mut text = String::new();
    if let Some(cut) = &run.recording.cut {
        let _ = writeln!(
            text,
            "note: {} was cut ({cut}); replaying what could be read",
            file.display()
        );
    }
    if r.reproduced() {
        let _ = writeln!(
            text,
            "replay of {}: the model ({} ticks, config from the file) reproduces the recorded model trajectory bit for bit (state, both legs, interface wrench and command, gait events)",
            file.display(),
            r.ticks
        );
        print_stdout(&text)?;
        return match &run.recording.cut {
            Some(reason) => Err(BadInput::Cut {
                path: file.clone(),
                reason: reason.clone(),
            }
            .into()),
            None => Ok(()),
        };
    }
    let _ = writeln!(
        text,
        "replay of {}: NOT reproduced: {} of {} ticks differ",
        file.display(),
        r.mismatched_ticks,
        r.ticks
    );
    if let Some((tick, topic, field, rec, rep)) = &r.first_mismatch {
        let _ = writeln!(
            text,
            "first difference at tick {tick}, {topic} {field}: recorded {rec}, replayed {rep}"
        );
    }
    if let Some(why) = &r.stopped {
        let _ = writeln!(text, "the model stopped: {why}");
    }
    print_stdout(&text)?;
    Err(CliError::NotReproduced {
        path: file.clone(),
        mismatched_ticks: r.mismatched_ticks,
        ticks: r.ticks,
    })
}
