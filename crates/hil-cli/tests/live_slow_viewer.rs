//! A viewer that does not read: the run goes on (the writer never waits for the server), the
//! server drops the viewer's oldest queued messages, the viewer gets fewer than were sent, and
//! the recorder reports that a viewer fell behind. (Its own test binary: the server reports a
//! full queue at most once per 30 s per process.)

use hil_record::live::LiveServer;
use hil_record::{for_sim, Outputs, Recorder};
use hil_run::config::SimConfig;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::net::TcpStream;
use std::time::Duration;
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;
use vpp_model::sim::StopRule;
use vpp_model::ModelKind;

#[test]
fn a_viewer_that_does_not_read_loses_messages_and_it_is_reported() {
    let config = SimConfig::load(None).unwrap();
    let stop = StopRule::Steps(20);
    let info = for_sim(&config, ModelKind::Vpp, stop).unwrap();
    // A small per-viewer queue: 64 messages.
    let server = LiveServer::start("127.0.0.1:0".parse().unwrap(), 64, &BTreeMap::new()).unwrap();
    let url = server.url();
    let mut rec = Recorder::start_outputs(
        Outputs {
            file: None,
            live: Some(server),
        },
        &info,
        None,
    )
    .unwrap();

    let stream = TcpStream::connect(url.trim_start_matches("ws://")).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let mut req = url.as_str().into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::client(req, stream).unwrap();
    let mut ids = Vec::new();
    while ids.is_empty() {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: Value = serde_json::from_str(&t).unwrap();
            if v["op"] == "advertise" {
                ids.extend(
                    v["channels"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|c| c["id"].clone()),
                );
            }
        }
    }
    let subs: Vec<Value> = ids
        .iter()
        .enumerate()
        .map(|(i, id)| json!({"id": i + 1, "channelId": id}))
        .collect();
    ws.send(Message::text(
        json!({"op": "subscribe", "subscriptions": subs}).to_string(),
    ))
    .unwrap();
    assert!(rec
        .live()
        .unwrap()
        .wait_for_subscriber(Some(Duration::from_secs(30))));

    // The run, while the viewer reads nothing.
    let report = hil_run::sim::simulate_with(&config, ModelKind::Vpp, stop, None, |s, e| {
        rec.model_tick(s, e)
    })
    .unwrap();
    let stats = rec.finish(None, &report.summary_json()).unwrap();
    let live = stats.live.unwrap();
    assert_eq!(stats.dropped_ticks, 0);
    assert_eq!(live.ticks, report.outcome.ticks);
    assert_eq!(live.viewers, 1);
    assert!(live.sent > 100_000, "{live:?}");

    // Now the viewer reads what it was sent.
    let mut received = 0u64;
    loop {
        match ws.read() {
            Ok(Message::Binary(_)) => received += 1,
            Ok(Message::Close(_)) | Err(_) => break,
            Ok(_) => {}
        }
    }
    println!("{live:?}; the viewer received {received}");
    assert!(
        received < live.sent,
        "received {received} of {} sent",
        live.sent
    );
    assert!(live.backlog_full_reports >= 1, "{live:?}");
    let text = stats.closing_text(None, Some(&url));
    assert!(text.contains("WARNING: a viewer fell behind"), "{text}");
}
