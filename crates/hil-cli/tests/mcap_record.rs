//! Recordings read back with the `mcap` reader: channels, schemas, message counts, times,
//! the stored config, determinism, replay, bad files and a killed writer.

use hil_record::read::Recording;
use hil_record::{for_run, for_sim, topic, Recorder, SCENE_EVERY_TICKS};
use hil_run::run::{run_hil, RunReport};
use hil_run::run_config::RunConfig;
use prost::Message as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

const BIN: &str = env!("CARGO_BIN_EXE_hil-cli");

struct Recorded {
    _dir: tempfile::TempDir,
    path: PathBuf,
    config: RunConfig,
    report: RunReport,
    control_ticks: usize,
    event_ticks: usize,
}

fn record_run(dir: &Path, name: &str) -> (PathBuf, RunConfig, RunReport, usize, usize) {
    let config = RunConfig::load(None).unwrap();
    let path = dir.join(name);
    let (info, scene) = for_run(&config, 1).unwrap();
    let mut rec = Recorder::start(&path, &info, Some(scene)).unwrap();
    let mut control = 0;
    let mut events = 0;
    let report = run_hil(&config, StopRule::Strides(1), |t| {
        control += usize::from(t.control.is_some());
        events += usize::from(t.events.iter().any(Option::is_some));
        rec.hil_tick(t);
    })
    .unwrap();
    let stats = rec
        .finish(Some(&report.hil.supervisor), &report.summary_json())
        .unwrap();
    assert_eq!(stats.dropped_ticks, 0, "the recorder dropped ticks");
    (path, config, report, control, events)
}

/// One recorded HiL stride, shared by the tests.
fn recorded() -> &'static Recorded {
    static R: OnceLock<Recorded> = OnceLock::new();
    R.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let (path, config, report, control_ticks, event_ticks) = record_run(dir.path(), "run.mcap");
        Recorded {
            _dir: dir,
            path,
            config,
            report,
            control_ticks,
            event_ticks,
        }
    })
}

#[test]
fn every_channel_has_a_schema_and_the_expected_count() {
    let r = recorded();
    let rec = Recording::read(&r.path).unwrap();
    assert!(rec.cut.is_none(), "{:?}", rec.cut);
    let ticks = r.report.sim.outcome.ticks as usize;
    assert!(ticks > 3000, "one stride is ~3150 ticks, got {ticks}");
    let scene_ticks = ticks.div_ceil(SCENE_EVERY_TICKS as usize);
    let expected = [
        (topic::MODEL_STATE, ticks),
        (topic::LEG_LEFT, ticks),
        (topic::LEG_RIGHT, ticks),
        (topic::INTERFACE_WRENCH, ticks),
        (topic::INTERFACE_COMMAND, ticks),
        (topic::EVENTS, r.event_ticks),
        (topic::SENSOR_RAW, ticks),
        (topic::SENSOR_ADAPTED, ticks),
        (topic::LEGS, ticks),
        (topic::FOOT_POSE, ticks),
        (topic::CONTROL, r.control_ticks),
        // The start, every control tick, the end.
        (topic::SUPERVISOR, 2 + r.control_ticks),
        (topic::TF, 5 * scene_ticks),
        (topic::SCENE, scene_ticks),
    ];
    assert_eq!(rec.channels.len(), expected.len());
    for (t, n) in expected {
        let ch = rec.channel(t).unwrap_or_else(|| panic!("no channel {t}"));
        assert!(!ch.schema_name.is_empty(), "{t} has no schema");
        assert!(!ch.schema_data.is_empty(), "{t} has an empty schema");
        match ch.message_encoding.as_str() {
            "json" => {
                assert_eq!(ch.schema_encoding, "jsonschema", "{t}");
                let s: serde_json::Value = serde_json::from_slice(&ch.schema_data).unwrap();
                assert_eq!(s["type"], "object", "{t}");
            }
            "protobuf" => assert_eq!(ch.schema_encoding, "protobuf", "{t}"),
            other => panic!("{t}: encoding {other}"),
        }
        assert_eq!(rec.messages_on(t).count(), n, "message count on {t}");
    }
    assert_eq!(
        rec.channel(topic::TF).unwrap().schema_name,
        "foxglove.FrameTransform"
    );
    assert_eq!(
        rec.channel(topic::SCENE).unwrap().schema_name,
        "foxglove.SceneUpdate"
    );
    assert!(r.event_ticks >= 4 && r.control_ticks > ticks / 6);
}

#[test]
fn times_are_the_tick_and_monotonic() {
    let r = recorded();
    let rec = Recording::read(&r.path).unwrap();
    let mut last = 0;
    for m in &rec.messages {
        assert!(m.log_time_ns >= last, "log time went back");
        assert_eq!(m.log_time_ns, m.publish_time_ns);
        assert_eq!(m.log_time_ns % 200_000, 0);
        last = m.log_time_ns;
    }
    for (t, ch) in rec.channels.values().map(|c| (c.topic.clone(), c)) {
        if ch.message_encoding != "json" {
            continue;
        }
        let mut seq = 0;
        for m in rec.messages_on(&t) {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(v["tick"].as_u64().unwrap() * 200_000, m.log_time_ns, "{t}");
            assert_eq!(m.sequence, seq + 1, "{t}: sequence");
            seq = m.sequence;
        }
    }
    // The well-known messages decode with Foxglove's types, stamped with the tick.
    for m in rec.messages_on(topic::TF) {
        let tf = foxglove::messages::FrameTransform::decode(m.data.as_slice()).unwrap();
        assert!(!tf.child_frame_id.is_empty());
        assert!(tf.timestamp.is_some());
    }
    let frames = [
        "world",
        "trunk",
        "bench",
        "stewart_base",
        "stewart_plate",
        "foot",
    ];
    for m in rec.messages_on(topic::SCENE) {
        let s = foxglove::messages::SceneUpdate::decode(m.data.as_slice()).unwrap();
        assert!(s.entities.len() >= 8);
        for e in &s.entities {
            assert!(frames.contains(&e.frame_id.as_str()), "{}", e.frame_id);
        }
    }
}

#[test]
fn the_stored_config_parses_back_to_the_runs_config() {
    let r = recorded();
    let rec = Recording::read(&r.path).unwrap();
    assert_eq!(rec.run_value("command"), Some("run"));
    assert_eq!(rec.run_value("config_kind"), Some("run_config"));
    let back =
        RunConfig::from_toml_str(rec.run_value("config").unwrap(), "recorded", None).unwrap();
    assert_eq!(back, r.config);
    let summary = rec
        .summary
        .as_ref()
        .expect("a complete file has its summary");
    let s: serde_json::Value = serde_json::from_str(&summary["summary"]).unwrap();
    assert_eq!(s["ticks"], r.report.sim.outcome.ticks);
}

#[test]
fn two_runs_of_one_config_give_identical_files() {
    let r = recorded();
    let dir = tempfile::tempdir().unwrap();
    let (path, ..) = record_run(dir.path(), "again.mcap");
    let a = Recording::read(&r.path).unwrap();
    let b = Recording::read(&path).unwrap();
    assert_eq!(a.channels, b.channels);
    assert_eq!(a.messages.len(), b.messages.len());
    assert!(a.messages == b.messages, "messages differ");
    assert_eq!(
        std::fs::read(&r.path).unwrap(),
        std::fs::read(&path).unwrap()
    );
}

#[test]
fn report_gives_the_runs_metrics_and_replay_reproduces_it_bit_for_bit() {
    let r = recorded();
    let loaded = hil_report::report::load(&r.path).unwrap();
    assert_eq!(loaded.samples.len() as u64, r.report.sim.outcome.ticks);
    assert_eq!(loaded.metrics, r.report.sim.metrics);
    assert_eq!(loaded.gait_cycles, r.report.sim.outcome.gait_cycles);
    let replay = hil_report::report::replay(&loaded).unwrap();
    assert!(replay.reproduced(), "{replay:?}");
    assert_eq!(replay.ticks as u64, r.report.sim.outcome.ticks);

    // A wrench changed by one ulp is caught.
    let mut rec = loaded.recording.clone();
    let id = rec.channel(topic::INTERFACE_WRENCH).unwrap().id;
    let m = rec
        .messages
        .iter_mut()
        .filter(|m| m.channel_id == id)
        .nth(1500)
        .unwrap();
    let mut v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
    let f = v["force_parallel_n"].as_f64().unwrap();
    v["force_parallel_n"] = serde_json::json!(f64::from_bits(f.to_bits() + 1));
    m.data = serde_json::to_vec(&v).unwrap();
    let tampered = hil_report::report::from_recording(rec).unwrap();
    let replay = hil_report::report::replay(&tampered).unwrap();
    assert!(!replay.reproduced());
    assert!(replay.first_mismatch.is_some());
}

#[test]
fn cli_report_and_replay() {
    let r = recorded();
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(BIN)
        .arg("report")
        .arg(&r.path)
        .arg("--summary-json")
        .arg(dir.path().join("s.json"))
        .arg("--csv")
        .arg(dir.path().join("csv"))
        .arg("--plots")
        .arg(dir.path().join("plots"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m = r.report.sim.metrics.as_ref().unwrap();
    assert!(
        stdout.contains(&format!("{:.3}", m.gait_cycle_s)),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!("{:.4}", m.com_oscillation_m)),
        "{stdout}"
    );
    for f in [
        "fig7_com_trajectory",
        "fig8a_trunk_angle",
        "fig8b_speed",
        "fig9a_grf_y",
        "fig9b_grf_x",
        "fig10_hip_torque",
    ] {
        for ext in ["png", "svg"] {
            let p = dir.path().join("plots").join(format!("{f}.{ext}"));
            assert!(
                std::fs::metadata(&p).unwrap().len() > 1000,
                "{}",
                p.display()
            );
        }
    }
    let csv = std::fs::read_to_string(dir.path().join("csv/model_state.csv")).unwrap();
    assert_eq!(
        csv.lines().count() as u64,
        r.report.sim.outcome.ticks + 1,
        "one row per tick plus the header"
    );
    let out = Command::new(BIN)
        .arg("replay")
        .arg(&r.path)
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("bit for bit"));
}

fn expect_exit_2(path: &Path, what: &str) -> String {
    let out = Command::new(BIN).arg("report").arg(path).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
    assert!(stderr.starts_with("error: "), "{what}: {stderr}");
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    stderr + &String::from_utf8_lossy(&out.stdout)
}

#[test]
fn bad_files_exit_2_with_a_clear_message() {
    let r = recorded();
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(&r.path).unwrap();

    let foreign = dir.path().join("foreign.mcap");
    std::fs::write(&foreign, "time,x\n0,1\n").unwrap();
    assert!(expect_exit_2(&foreign, "foreign").contains("is not an MCAP file"));

    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, "").unwrap();
    assert!(expect_exit_2(&empty, "empty").contains("is not an MCAP file"));

    assert!(expect_exit_2(&dir.path().join("missing.mcap"), "missing").contains("cannot read"));

    // An MCAP file that is not a hil-cli recording.
    let other = dir.path().join("other.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&other).unwrap(),
        ))
        .unwrap();
        let ch = w
            .add_channel(0, "/chatter", "json", &Default::default())
            .unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 1,
                log_time: 0,
                publish_time: 0,
            },
            b"{}",
        )
        .unwrap();
        w.finish().unwrap();
    }
    assert!(expect_exit_2(&other, "other").contains("not a hil-cli recording"));

    // Cut at 60 %: what could be read is reported, and it says the file was cut.
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let text = expect_exit_2(&cut, "cut");
    assert!(text.contains("was cut"), "{text}");
    assert!(text.contains("CUT:"), "{text}");
    let rec = Recording::read(&cut).unwrap();
    assert!(rec.cut.is_some());
    assert!(rec.messages.len() > 5000);

    // Damaged in the middle of a chunk (CRC checked).
    let mut bad = bytes.clone();
    let mid = bad.len() / 2;
    for b in &mut bad[mid..mid + 64] {
        *b ^= 0x5a;
    }
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bad).unwrap();
    let text = expect_exit_2(&damaged, "damaged");
    assert!(text.contains("cut or damaged"), "{text}");

    // Replay too.
    let out = Command::new(BIN)
        .arg("replay")
        .arg(&foreign)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_killed_writer_leaves_a_readable_prefix() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long.mcap");
    // A long VPP walk (minutes of model time), killed once some chunks are on disk.
    let mut child = Command::new(BIN)
        .args(["sim", "--model", "vpp", "--steps", "2000", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let tmp = hil_record::tmp_path_for(&out, child.id());
    let start = std::time::Instant::now();
    loop {
        let len = std::fs::metadata(&tmp).map(|m| m.len()).unwrap_or(0);
        if len > 2_000_000 {
            break;
        }
        assert!(
            start.elapsed().as_secs() < 60,
            "the writer wrote {len} bytes in 60 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success());
    assert!(!out.exists(), "a killed run must not leave the final file");
    let rec = Recording::read(&tmp).unwrap();
    assert!(rec.cut.is_some());
    assert_eq!(rec.run_value("model_kind"), Some("vpp"));
    let loaded = hil_report::report::from_recording(rec).unwrap();
    assert!(
        loaded.samples.len() > 1000,
        "{} ticks",
        loaded.samples.len()
    );
    for (i, s) in loaded.samples.iter().enumerate() {
        assert_eq!(s.tick, i as u64);
    }
    // The prefix replays exactly too.
    let replay = hil_report::report::replay(&loaded).unwrap();
    assert_eq!(replay.mismatched_ticks, 0, "{replay:?}");
    let text = expect_exit_2(&tmp, "killed");
    assert!(text.contains("was cut"), "{text}");
}

#[test]
fn sim_records_by_default_deterministically_and_no_record_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let run = || {
        let out = Command::new(BIN)
            .args(["sim", "--model", "amputee"])
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(out.status.success());
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        let line = stdout
            .lines()
            .find(|l| l.starts_with("recorded "))
            .unwrap_or_else(|| panic!("{stdout}"))
            .to_string();
        let path = line.split_whitespace().nth(1).unwrap().to_string();
        assert!(path.starts_with("runs/sim-analytic-") && path.ends_with(".mcap"));
        (path.clone(), std::fs::read(dir.path().join(&path)).unwrap())
    };
    let (p1, b1) = run();
    let (p2, b2) = run();
    assert_eq!(p1, p2);
    assert!(b1 == b2, "two sims of one config differ");
    let rec = Recording::from_bytes(Path::new(&p1), &b1).unwrap();
    assert_eq!(rec.run_value("command"), Some("sim"));
    let loaded = hil_report::report::from_recording(rec).unwrap();
    let twin = hil_run::sim::simulate(
        &hil_run::config::SimConfig::load(None).unwrap(),
        ModelKind::Amputee,
        StopRule::Strides(1),
        None,
    )
    .unwrap();
    assert_eq!(loaded.metrics, twin.metrics);
    assert!(hil_report::report::replay(&loaded).unwrap().reproduced());
    let info = for_sim(
        &hil_run::config::SimConfig::load(None).unwrap(),
        ModelKind::Amputee,
        StopRule::Strides(1),
    )
    .unwrap();
    assert_eq!(Path::new(&p1), hil_record::default_path(&info));

    let other = tempfile::tempdir().unwrap();
    let out = Command::new(BIN)
        .args(["sim", "--model", "vpp", "--steps", "3", "--no-record"])
        .current_dir(other.path())
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(!other.path().join("runs").exists());
}

/// Every message path of the shipped Foxglove layout names a recorded topic and a field of
/// its messages.
#[test]
fn the_foxglove_layout_names_recorded_fields() {
    let r = recorded();
    let rec = Recording::read(&r.path).unwrap();
    let layout: serde_json::Value =
        serde_json::from_str(include_str!("../../../configs/foxglove/hil-layout.json")).unwrap();
    let mut paths = Vec::new();
    for panel in layout["configById"].as_object().unwrap().values() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            paths.push(p["value"].as_str().unwrap().to_string());
        }
        if let Some(x) = panel["xAxisPath"]["value"].as_str() {
            paths.push(x.to_string());
        }
        if let Some(t) = panel["topicPath"].as_str() {
            paths.push(t.to_string());
        }
    }
    assert!(paths.len() >= 12);
    for p in paths {
        let (topic, field) = p.split_once('.').unwrap_or((&p, ""));
        let m = rec
            .messages_on(topic)
            .next()
            .unwrap_or_else(|| panic!("{p}: no messages on {topic}"));
        let mut v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        for part in field.split('.').filter(|s| !s.is_empty()) {
            let (name, index) = match part.split_once('[') {
                Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().unwrap())),
                None => (part, None),
            };
            v = v
                .get(name)
                .unwrap_or_else(|| panic!("{p}: no field {name}"))
                .clone();
            if let Some(i) = index {
                v = v[i].clone();
            }
        }
        assert!(
            field.is_empty() || v.is_number(),
            "{p} is not a number: {v}"
        );
    }
}

/// A run that fails in-process (the config refused) leaves no recording, not even the `.tmp`.
#[test]
fn a_refused_run_leaves_no_recording() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("refused.mcap");
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/insam2021-table1.toml");
    let status = Command::new(BIN)
        .args(["sim", "--model", "amputee", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap()
        .status;
    assert_eq!(status.code(), Some(2));
    assert!(!out.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "a file was left"
    );
}

/// Damage anywhere in the chunks (CRC-checked before a chunk's records are read) is an error or
/// a cut, never garbage records or an abort (a damaged record length once made the reader try
/// to allocate exabytes).
#[test]
fn damage_in_any_chunk_is_a_cut_or_an_error() {
    let r = recorded();
    let bytes = std::fs::read(&r.path).unwrap();
    let whole = Recording::read(&r.path).unwrap().messages.len();
    for k in 1..=16 {
        // Within the data section (the first ~90 % of the file: chunks).
        let at = bytes.len() * k * 55 / 1000;
        let mut bad = bytes.clone();
        for b in &mut bad[at..at + 16] {
            *b ^= 0xa5;
        }
        match Recording::from_bytes(Path::new("damaged.mcap"), &bad) {
            Ok(rec) => {
                assert!(rec.cut.is_some(), "damage at byte {at} went unnoticed");
                assert!(rec.messages.len() < whole, "damage at byte {at}");
            }
            Err(e) => assert!(e.to_string().contains("damaged.mcap"), "{e}"),
        }
    }
}
