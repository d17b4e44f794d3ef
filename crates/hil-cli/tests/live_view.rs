//! The live view: `hil-cli run --live` served over the Foxglove WebSocket protocol, read by a
//! WebSocket client (`tungstenite`, subprotocol `foxglove.sdk.v1`, the name the `foxglove`
//! 0.30 server gives the protocol once called `foxglove.websocket.v1`): the advertised
//! channels are the recording's (topics, schema names, encodings, schemas), the subscribed
//! channels' messages arrive as binary `messageData` frames and decode (Foxglove's protobuf
//! types with prost, our JSON), byte for byte the messages of the file the same run wrote.

use hil_record::messages::{ModelStateMsg, SupervisorMsg};
use hil_record::read::Recording;
use hil_record::{channels, topic};
use prost::Message as _;
use serde_json::{json, Value};
use std::collections::{BTreeMap, BTreeSet, HashSet};
use std::io::{BufRead, BufReader, Read};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

const BIN: &str = env!("CARGO_BIN_EXE_hil-cli");
/// The subprotocol (inline schemas in `advertise`); the server refuses the old name
/// `foxglove.websocket.v1`.
const PROTOCOL: &str = "foxglove.sdk.v1";

/// The child process, killed if the test fails before it ends.
struct Run {
    child: Child,
    stderr: mpsc::Receiver<String>,
}

impl Drop for Run {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts `hil-cli run --live 127.0.0.1:0 --live-wait ARGS` in `dir`; returns it and the URL it
/// printed.
fn start(dir: &std::path::Path, args: &[&str]) -> (Run, String) {
    let mut child = Command::new(BIN)
        .current_dir(dir)
        .args(["run", "--live", "127.0.0.1:0", "--live-wait"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let err = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let run = Run { child, stderr: rx };
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let line = run
            .stderr
            .recv_timeout(end.saturating_duration_since(Instant::now()))
            .expect("hil-cli printed no `live view: ws://...` line");
        if let Some(rest) = line.strip_prefix("live view: ") {
            let url = rest.split_whitespace().next().unwrap().to_string();
            assert!(url.starts_with("ws://127.0.0.1:"), "{line}");
            return (run, url);
        }
    }
}

/// Standard base64 (the protocol's encoding of binary schemas).
fn base64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let bytes: Vec<u8> = s.bytes().filter(|&c| c != b'=').map(val).collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut n = 0u32;
        for (i, b) in chunk.iter().enumerate() {
            n |= u32::from(*b) << (18 - 6 * i);
        }
        let take = chunk.len() * 6 / 8;
        out.extend_from_slice(&n.to_be_bytes()[1..1 + take]);
    }
    out
}

/// An advertised channel.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Advertised {
    topic: String,
    encoding: String,
    schema_name: String,
    schema_encoding: String,
    schema: Vec<u8>,
}

/// What the client saw.
struct Seen {
    server_info: Value,
    channels: BTreeMap<u64, Advertised>,
    /// (topic, log time ns, payload) per message received.
    messages: Vec<(String, u64, Vec<u8>)>,
}

/// Connects, reads `serverInfo` and `advertise`, subscribes to `topics`, then reads
/// `messageData` until the server closes the connection (the run ended).
fn watch(url: &str, topics: &[&str]) -> Seen {
    let addr = url.trim_start_matches("ws://");
    let stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let mut req = url.into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", PROTOCOL.parse().unwrap());
    let (mut ws, resp) = tungstenite::client(req, stream).unwrap();
    assert_eq!(
        resp.headers()
            .get("Sec-WebSocket-Protocol")
            .map(|v| v.to_str().unwrap()),
        Some(PROTOCOL)
    );
    let mut server_info = None;
    let mut channels = BTreeMap::new();
    while server_info.is_none() || channels.is_empty() {
        let Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        match v["op"].as_str().unwrap() {
            "serverInfo" => server_info = Some(v),
            "advertise" => {
                for c in v["channels"].as_array().unwrap() {
                    let schema_encoding = c["schemaEncoding"].as_str().unwrap().to_string();
                    let schema = c["schema"].as_str().unwrap();
                    let schema = match schema_encoding.as_str() {
                        "protobuf" => base64(schema),
                        _ => schema.as_bytes().to_vec(),
                    };
                    channels.insert(
                        c["id"].as_u64().unwrap(),
                        Advertised {
                            topic: c["topic"].as_str().unwrap().to_string(),
                            encoding: c["encoding"].as_str().unwrap().to_string(),
                            schema_name: c["schemaName"].as_str().unwrap().to_string(),
                            schema_encoding,
                            schema,
                        },
                    );
                }
            }
            _ => {}
        }
    }
    let mut subs = BTreeMap::new();
    let subscriptions: Vec<Value> = topics
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let (id, _) = channels
                .iter()
                .find(|(_, c)| c.topic == *t)
                .unwrap_or_else(|| panic!("{t} not advertised"));
            subs.insert(i as u64 + 1, t.to_string());
            json!({"id": i + 1, "channelId": id})
        })
        .collect();
    ws.send(Message::text(
        json!({"op": "subscribe", "subscriptions": subscriptions}).to_string(),
    ))
    .unwrap();
    let mut messages = Vec::new();
    loop {
        match ws.read() {
            Ok(Message::Binary(b)) => {
                assert_eq!(b[0], 1, "a messageData frame (opcode 1)");
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let ns = u64::from_le_bytes(b[5..13].try_into().unwrap());
                let topic = subs
                    .get(&u64::from(sub))
                    .unwrap_or_else(|| panic!("message for unknown subscription {sub}"));
                messages.push((topic.clone(), ns, b[13..].to_vec()));
            }
            Ok(Message::Close(_)) => break,
            Ok(_) => {}
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => break,
            Err(tungstenite::Error::Protocol(
                tungstenite::error::ProtocolError::ResetWithoutClosingHandshake,
            )) => break,
            Err(e) => panic!("reading the live view: {e}"),
        }
    }
    Seen {
        server_info: server_info.unwrap(),
        channels,
        messages,
    }
}

/// Waits for the run to end; its stdout and exit status.
fn finish(mut run: Run) -> (String, std::process::ExitStatus) {
    let mut out = String::new();
    run.child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let status = run.child.wait().unwrap();
    (out, status)
}

const SUBSCRIBED: [&str; 5] = [
    topic::MODEL_STATE,
    topic::SUPERVISOR,
    topic::CONTROL,
    topic::TF,
    topic::SCENE,
];

/// Checks the decoded content of what arrived.
fn check_messages(seen: &Seen) {
    let on = |t: &'static str| seen.messages.iter().filter(move |m| m.0 == t);
    for t in SUBSCRIBED {
        assert!(on(t).count() > 10, "too few messages on {t}");
    }
    // Simulated time: the stamp is the tick.
    let mut last = None;
    for (_, ns, data) in on(topic::MODEL_STATE) {
        let m: ModelStateMsg = serde_json::from_slice(data).unwrap();
        assert_eq!(*ns, m.tick * 200_000);
        assert!(
            last < Some(*ns),
            "model state out of order: {ns} after {last:?}"
        );
        last = Some(*ns);
    }
    // Foxglove's protobuf types.
    let mut pairs = BTreeSet::new();
    for (_, ns, data) in on(topic::TF) {
        let tf = foxglove::messages::FrameTransform::decode(data.as_slice()).unwrap();
        let ts = tf.timestamp.unwrap();
        assert_eq!(
            u64::from(ts.sec()) * 1_000_000_000 + u64::from(ts.nsec()),
            *ns
        );
        pairs.insert((tf.parent_frame_id, tf.child_frame_id));
    }
    let want: BTreeSet<(String, String)> = [
        ("world", "trunk"),
        ("world", "bench"),
        ("bench", "stewart_base"),
        ("stewart_base", "stewart_plate"),
        ("bench", "foot"),
    ]
    .iter()
    .map(|(a, b)| (a.to_string(), b.to_string()))
    .collect();
    assert_eq!(pairs, want);
    let mut ids = BTreeSet::new();
    for (_, _, data) in on(topic::SCENE) {
        let u = foxglove::messages::SceneUpdate::decode(data.as_slice()).unwrap();
        ids.extend(u.entities.into_iter().map(|e| e.id));
    }
    for id in ["amputee", "platform_base_legs", "platform_top", "foot"] {
        assert!(ids.contains(id), "no scene entity {id}: {ids:?}");
    }
    // The supervisor at every control tick, and its end state (sent as the run ended).
    let all: Vec<SupervisorMsg> = on(topic::SUPERVISOR)
        .map(|m| serde_json::from_slice(&m.2).unwrap())
        .collect();
    assert_eq!(
        all.last().unwrap().state,
        "safe",
        "the end state reached the viewer"
    );
    let checks: Vec<SupervisorMsg> = all.into_iter().filter(|m| m.bench_tick > 0).collect();
    assert!(checks.len() > 10);
    assert!(checks.iter().all(|c| c.state == "running"
        && c.force_limit_bw.0 > 1.0
        && c.force_bw.0 < c.force_limit_bw.0
        && c.max_tracking_error_m.0 < c.tracking_error_limit_m.0));
}

#[test]
fn live_view_serves_the_recordings_channels_and_messages() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("live.mcap");
    let (run, url) = start(dir.path(), &["--out", file.to_str().unwrap()]);
    let seen = watch(&url, &SUBSCRIBED);
    let (out, status) = finish(run);
    assert!(status.success(), "{status}\n{out}");
    assert!(
        out.contains(&format!("live view {url}: 1 viewer(s);")),
        "{out}"
    );
    assert_eq!(seen.server_info["metadata"]["command"], "run");
    assert_eq!(seen.server_info["metadata"]["foot"], "c-walk-like");

    // The advertised channels are the file's: topics, schema names, encodings, schemas.
    let rec = Recording::read(&file).unwrap();
    assert!(rec.cut.is_none());
    let in_file: BTreeSet<Advertised> = rec
        .channels
        .values()
        .map(|c| Advertised {
            topic: c.topic.clone(),
            encoding: c.message_encoding.clone(),
            schema_name: c.schema_name.clone(),
            schema_encoding: c.schema_encoding.clone(),
            schema: c.schema_data.clone(),
        })
        .collect();
    let live: BTreeSet<Advertised> = seen.channels.values().cloned().collect();
    assert_eq!(
        live.len(),
        seen.channels.len(),
        "a channel advertised twice"
    );
    assert_eq!(live, in_file);
    let names: BTreeMap<&str, &str> = seen
        .channels
        .values()
        .map(|c| (c.topic.as_str(), c.schema_name.as_str()))
        .collect();
    assert_eq!(names[topic::TF], "foxglove.FrameTransform");
    assert_eq!(names[topic::SCENE], "foxglove.SceneUpdate");
    assert_eq!(names[topic::SUPERVISOR], "hil.Supervisor");

    check_messages(&seen);
    // Every message the viewer got is one of the file's, byte for byte, at the same time.
    let topic_of: BTreeMap<u16, &str> = rec
        .channels
        .values()
        .map(|c| (c.id, c.topic.as_str()))
        .collect();
    let file_msgs: HashSet<(&str, u64, &[u8])> = rec
        .messages
        .iter()
        .map(|m| (topic_of[&m.channel_id], m.log_time_ns, m.data.as_slice()))
        .collect();
    for (t, ns, data) in &seen.messages {
        assert!(
            file_msgs.contains(&(t.as_str(), *ns, data.as_slice())),
            "a live message on {t} at {ns} ns is not in the file"
        );
    }
    // A viewer that keeps up loses nothing of what it subscribed to before the run started
    // (all but the supervisor's start message, sent before any viewer).
    for t in SUBSCRIBED {
        let before = usize::from(t == topic::SUPERVISOR);
        assert_eq!(
            seen.messages.iter().filter(|m| m.0 == t).count(),
            rec.messages_on(t).count() - before,
            "messages on {t}"
        );
    }
    assert!(
        out.contains(&format!("{} messages sent", seen.messages.len())),
        "{out}"
    );
    // The live view changes nothing in the file: the same run without it writes the same bytes.
    let plain = dir.path().join("plain.mcap");
    let status = Command::new(BIN)
        .args(["run", "--out", plain.to_str().unwrap()])
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    assert!(
        std::fs::read(&plain).unwrap() == std::fs::read(&file).unwrap(),
        "the file written with --live differs from the one without"
    );
}

#[test]
fn live_view_without_recording() {
    let dir = tempfile::tempdir().unwrap();
    let (run, url) = start(dir.path(), &["--no-record"]);
    let seen = watch(&url, &SUBSCRIBED);
    let (out, status) = finish(run);
    assert!(status.success(), "{status}\n{out}");
    assert!(!out.contains("recorded "), "{out}");
    assert!(
        out.contains(&format!("live view {url}: 1 viewer(s);")),
        "{out}"
    );
    assert!(
        !dir.path().join("runs").exists(),
        "--no-record wrote a recording"
    );
    // The library's channels, which the other test shows are the file's.
    let want: BTreeSet<(String, String)> = channels(true, false)
        .into_iter()
        .map(|c| (c.topic.to_string(), c.schema_name))
        .collect();
    let got: BTreeSet<(String, String)> = seen
        .channels
        .values()
        .map(|c| (c.topic.clone(), c.schema_name.clone()))
        .collect();
    assert_eq!(got, want);
    check_messages(&seen);
}

#[test]
fn a_bad_live_address_is_bad_input() {
    for (addr, exit) in [("not-an-address", 2), ("127.0.0.1:99999", 2)] {
        let dir = tempfile::tempdir().unwrap();
        let out = Command::new(BIN)
            .current_dir(dir.path())
            .args(["run", "--no-record", "--live", addr])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(exit), "{addr}: {err}");
        assert!(err.contains("--live"), "{err}");
        assert!(err.contains(&format!("{addr} is not an address")), "{err}");
        assert!(
            err.contains("127.0.0.1:8765"),
            "the error shows a valid one: {err}"
        );
    }
}

#[test]
fn live_wait_needs_live() {
    let out = Command::new(BIN)
        .args(["run", "--no-record", "--live-wait"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_taken_port_is_a_clear_error() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let out = Command::new(BIN)
        .args(["run", "--no-record", "--live", &addr])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(&format!("cannot serve on {addr}")), "{err}");
}
