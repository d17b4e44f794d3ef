//! `hil-cli run` in several processes: starts the model, transfer, bench and recorder
//! processes of one run (this binary's subcommands), watches them, and reports a fault.
//!
//! The supervisor polls its children every millisecond; when one ends before the transfer
//! process has reported the run's end, it publishes a fault naming it on the run's status
//! service, so the survivors go to their safe state at once (they also notice by themselves:
//! a dead node, or no answer within the peer timeout). A recorder that died leaves its file
//! cut at its last closed chunk; the supervisor then copies what can be read into the
//! recording's place and adds the fault ([`super::recover::recover`]).

use std::ffi::OsStr;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::Peer;

use super::wire::State;
use super::{IpcError, IpcOptions, Link};

/// What the launched processes are given.
#[derive(Debug, Clone)]
pub struct LaunchArgs {
    /// The resolved run config (TOML), written to a file the processes read.
    pub config_toml: String,
    /// Strides.
    pub strides: u32,
    /// The MCAP file, if recording.
    pub out: Option<PathBuf>,
    /// The CSV trace.
    pub csv: Option<PathBuf>,
    /// The summary JSON.
    pub summary_json: Option<PathBuf>,
    /// Serve the live view (from the recorder process) here.
    pub live: Option<std::net::SocketAddr>,
    /// Wait for a live viewer before the run.
    pub live_wait: bool,
    /// The coupling options.
    pub ipc: IpcOptions,
}

impl LaunchArgs {
    /// A run of `config_toml` for `strides` with no outputs, no live view.
    pub fn bare(config_toml: String, strides: u32, ipc: IpcOptions) -> Self {
        Self {
            config_toml,
            strides,
            out: None,
            csv: None,
            summary_json: None,
            live: None,
            live_wait: false,
            ipc,
        }
    }
}

/// How the processes ended.
#[derive(Debug)]
pub struct Launched {
    /// What the transfer process printed (the run's summary and table).
    pub transfer_stdout: String,
    /// What the recorder printed (the recording line).
    pub recorder_stdout: String,
    /// What the bench process printed (its timing, with the real-time clock).
    pub bench_stdout: String,
    /// The transfer process's exit status code.
    pub transfer_code: Option<i32>,
    /// The first process that ended abnormally, with its status.
    pub fault: Option<(Peer, String)>,
    /// That process's exit status if it ended with an error of its own (1 or 2: it printed
    /// it), not killed and not from a lost peer.
    pub failed: Option<u8>,
}

/// Why launching failed.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// Starting a process failed.
    #[error("cannot start the {peer} process: {source}")]
    Spawn {
        /// Which.
        peer: Peer,
        /// Why.
        source: std::io::Error,
    },
    /// Writing the config file failed.
    #[error("cannot write the run's config file {path}: {source}")]
    Config {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The supervisor's own link failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

struct Proc {
    peer: Peer,
    child: Child,
    status: Option<ExitStatus>,
}

fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "ended".into(),
    }
}

/// A run id unique on this machine: the supervisor's pid and a counter.
pub fn fresh_run_id() -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "r{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// Starts the four processes of a run and supervises them until all have ended.
pub fn launch(exe: &Path, args: &LaunchArgs) -> Result<Launched, LaunchError> {
    let dir = std::env::temp_dir().join("hil-cli-runs");
    let config_path = dir.join(format!("{}.toml", args.ipc.run_id));
    std::fs::create_dir_all(&dir)
        .and_then(|()| std::fs::write(&config_path, &args.config_toml))
        .map_err(|source| LaunchError::Config {
            path: config_path.clone(),
            source,
        })?;
    let result = launch_with(exe, args, &config_path);
    let _ = std::fs::remove_file(&config_path);
    result
}

fn launch_with(exe: &Path, args: &LaunchArgs, config: &Path) -> Result<Launched, LaunchError> {
    let link = Link::new(&args.ipc, Peer::Supervisor)?;
    let mut procs = spawn_all(exe, args, config)?;
    // Read the piped outputs on threads (a full pipe must not stall a child).
    let mut readers = Vec::new();
    for p in procs.iter_mut() {
        if let Some(mut out) = p.child.stdout.take() {
            readers.push((
                p.peer,
                std::thread::spawn(move || {
                    let mut s = String::new();
                    let _ = out.read_to_string(&mut s);
                    s
                }),
            ));
        }
    }
    let (fault, failed) = supervise(&link, &mut procs, args);
    let mut outputs = [String::new(), String::new(), String::new()];
    for (peer, h) in readers {
        let s = h.join().unwrap_or_default();
        match peer {
            Peer::Transfer => outputs[0] = s,
            Peer::Recorder => outputs[1] = s,
            Peer::Bench => outputs[2] = s,
            _ => {}
        }
    }
    let [transfer_stdout, mut recorder_stdout, bench_stdout] = outputs;
    let transfer_code = procs
        .iter()
        .find(|p| p.peer == Peer::Transfer)
        .and_then(|p| p.status.and_then(|s| s.code()));
    if let Some(line) = recover_recording(args, &procs, fault.as_ref()) {
        recorder_stdout = line;
    }
    Ok(Launched {
        transfer_stdout,
        recorder_stdout,
        bench_stdout,
        transfer_code,
        fault,
        failed,
    })
}

/// Starts the run's processes: the bench, the model, the recorder (if anything is recorded)
/// and the transfer process, each with the run's config and coupling options.
fn spawn_all(exe: &Path, args: &LaunchArgs, config: &Path) -> Result<Vec<Proc>, LaunchError> {
    let mut procs: Vec<Proc> = Vec::new();
    let mut spawn = |peer: Peer, sub: &str, extra: &[&OsStr]| -> Result<(), LaunchError> {
        let mut cmd = Command::new(exe);
        cmd.arg(sub)
            .arg("--config")
            .arg(config)
            .arg("--run-id")
            .arg(&args.ipc.run_id)
            .arg("--wait")
            .arg(args.ipc.wait.name())
            .arg("--peer-timeout-ticks")
            .arg(args.ipc.peer_timeout_ticks.to_string())
            .arg("--clock")
            .arg(args.ipc.clock.name())
            .args(
                args.ipc
                    .record_buffer_s
                    .map(|s| ["--record-buffer-s".to_string(), s.to_string()])
                    .into_iter()
                    .flatten(),
            )
            .args(extra)
            .stdin(Stdio::null())
            .stdout(match peer {
                Peer::Transfer | Peer::Recorder | Peer::Bench => Stdio::piped(),
                _ => Stdio::null(),
            })
            .stderr(Stdio::inherit());
        let child = cmd
            .spawn()
            .map_err(|source| LaunchError::Spawn { peer, source })?;
        procs.push(Proc {
            peer,
            child,
            status: None,
        });
        Ok(())
    };
    let record = args.out.is_some() || args.csv.is_some() || args.live.is_some();
    spawn(Peer::Bench, "bench-driver", &[])?;
    spawn(Peer::Model, "model", &[])?;
    let strides = args.strides.to_string();
    if record {
        let mut extra: Vec<&OsStr> = vec!["--strides".as_ref(), strides.as_ref()];
        let live = args.live.map(|a| a.to_string());
        for (flag, value) in [
            ("--out", args.out.as_ref().map(|o| o.as_os_str())),
            ("--csv", args.csv.as_ref().map(|o| o.as_os_str())),
            ("--live", live.as_ref().map(|a| a.as_ref())),
        ] {
            if let Some(v) = value {
                extra.extend([flag.as_ref(), v]);
            }
        }
        if args.live.is_some() && args.live_wait {
            extra.push("--live-wait".as_ref());
        }
        spawn(Peer::Recorder, "record", &extra)?;
    }
    let mut extra: Vec<&OsStr> = vec!["--strides".as_ref(), strides.as_ref()];
    if !record {
        extra.push("--no-record".as_ref());
    }
    if let Some(o) = &args.summary_json {
        extra.extend(["--summary-json".as_ref(), o.as_os_str()]);
    }
    spawn(Peer::Transfer, "transfer", &extra)?;
    Ok(procs)
}

/// Watches the processes until all have ended: the first that ends abnormally is the run's
/// fault (reported to the others on the status service), with its own exit status if it
/// failed with an error it printed (1 or 2); survivors that do not end within the grace
/// time after any process ended abnormally (a transfer process that stopped the run for a
/// lost peer included) are killed. Ctrl-C reaches the whole process group: the transfer
/// process stops the run in order (its interlock), the others follow its shutdown.
fn supervise(
    link: &Link,
    procs: &mut [Proc],
    args: &LaunchArgs,
) -> (Option<(Peer, String)>, Option<u8>) {
    let mut fault: Option<(Peer, String)> = None;
    let mut failed: Option<u8> = None;
    let mut fault_at: Option<Instant> = None;
    loop {
        for p in procs.iter_mut().filter(|p| p.status.is_none()) {
            let Ok(Some(s)) = p.child.try_wait() else {
                continue;
            };
            p.status = Some(s);
            if s.success() {
                continue;
            }
            // A transfer process that failed with its own error has printed it and is not
            // a fault of the run, but the survivors still hear of it (a free-running bench
            // has no other way but its timeout).
            let _ = link.status(State::Fault, 0, Some(p.peer));
            fault_at.get_or_insert_with(Instant::now);
            if fault.is_none() && !(p.peer == Peer::Transfer && s.code().is_some()) {
                // A process that ends with its own error (bad input 2, I/O 1) has printed
                // it: the run's status is that process's; a killed one, or one that lost a
                // peer (6), is a fault.
                if let Some(c @ (1 | 2)) = s.code() {
                    failed = Some(c as u8);
                }
                fault = Some((p.peer, describe(&s)));
            }
        }
        if procs.iter().all(|p| p.status.is_some()) {
            return (fault, failed);
        }
        if fault_at
            .is_some_and(|t| t.elapsed() > args.ipc.peer_timeout() * 3 + Duration::from_secs(5))
        {
            for p in procs.iter_mut().filter(|p| p.status.is_none()) {
                let _ = p.child.kill();
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// A dead recorder's cut file, recovered into place (the line to print), if the recorder
/// was the run's fault.
fn recover_recording(
    args: &LaunchArgs,
    procs: &[Proc],
    fault: Option<&(Peer, String)>,
) -> Option<String> {
    let (lost, why) = fault.filter(|(p, _)| *p == Peer::Recorder)?;
    let out = args.out.as_ref()?;
    let rec = procs.iter().find(|p| p.peer == Peer::Recorder)?;
    let tmp = hil_record::tmp_path_for(out, rec.child.id());
    super::recover::recover(&tmp, out, Some((lost.name(), why.as_str()))).ok()
}

/// The bench process's timing line (`timing: {json}`), with the real-time clock.
pub fn timing_of(bench_stdout: &str) -> Option<serde_json::Value> {
    bench_stdout
        .lines()
        .find_map(|l| l.strip_prefix("timing: "))
        .and_then(|j| serde_json::from_str(j).ok())
}

/// The real-time clock's figures as printed by `run --clock realtime`.
pub fn timing_text(t: &serde_json::Value) -> String {
    let us = |k: &str, q: &str| t[k][q].as_f64().unwrap_or(f64::NAN);
    format!(
        "real-time clock: {} ticks paced at 0.2 ms; command latency p50 {:.1} us, p99 {:.1} us, \
         p99.9 {:.1} us, max {:.1} us; bench lateness p99 {:.1} us, max {:.1} us; bench step \
         p50 {:.1} us, max {:.1} us; missed: {} base ticks (bench > 0.2 ms late), {} control \
         ticks (commands > 1 ms late or dropped)\n",
        t["ticks"],
        us("command_latency", "p50_us"),
        us("command_latency", "p99_us"),
        us("command_latency", "p999_us"),
        us("command_latency", "max_us"),
        us("lateness", "p99_us"),
        us("lateness", "max_us"),
        us("service", "p50_us"),
        us("service", "max_us"),
        t["missed_ticks"],
        t["missed_control_ticks"],
    )
}
