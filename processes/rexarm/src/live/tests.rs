//! The live server seen by a client that speaks the Foxglove WebSocket protocol as its spec
//! writes it (tungstenite, not the SDK's own types): the channels advertised with their
//! schemas, a subscription's messages the encoder's bytes at the samples' stamps, nothing sent
//! on a channel nobody watches.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use kinematics::Arm;
use serde_json::Value;
use shared_types::{ArmStateV1, ArmStatusV2};
use tungstenite::client::IntoClientRequest;
use tungstenite::protocol::WebSocket;
use tungstenite::{Message, http::HeaderValue};

use super::{LiveServer, LiveStats};
use crate::mcap::{JsonChannel, JsonEncoder, Sample};

type Client = WebSocket<TcpStream>;

fn connect(addr: SocketAddr) -> Client {
    let mut request = format!("ws://{addr}/").into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static("foxglove.sdk.v1"),
    );
    let stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let (client, response) = tungstenite::client(request, stream).unwrap();
    assert_eq!(
        response.headers().get("Sec-WebSocket-Protocol").unwrap(),
        "foxglove.sdk.v1"
    );
    client
}

/// The next text message with `op`, skipping others.
fn next_op(client: &mut Client, op: &str) -> Value {
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if let Message::Text(t) = client.read().unwrap() {
            let v: Value = serde_json::from_str(&t).unwrap();
            if v["op"] == op {
                return v;
            }
        }
    }
    panic!("no {op} within 5 s");
}

/// The next binary message data: (subscription id, log time, payload).
fn next_data(client: &mut Client) -> (u32, u64, Vec<u8>) {
    loop {
        if let Message::Binary(b) = client.read().unwrap() {
            assert_eq!(b[0], 0x01, "opcode of message data");
            let id = u32::from_le_bytes(b[1..5].try_into().unwrap());
            let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
            return (id, t, b[13..].to_vec());
        }
    }
}

fn state(seq: u64) -> ArmStateV1 {
    let mut s = ArmStateV1 {
        seq,
        stamp_ns: 5_000_000_000 + seq * 1_000_000,
        ..ArmStateV1::default()
    };
    s.position_rad[1] = 0.001 * seq as f64;
    s
}

#[test]
fn a_client_sees_every_channel_and_gets_what_it_subscribed_to() {
    let mut server =
        LiveServer::start("127.0.0.1:0".parse().unwrap(), "rexarm test", 100.0).unwrap();
    assert_ne!(server.addr().port(), 0);
    assert_eq!(server.url(), format!("ws://{}", server.addr()));
    let mut client = connect(server.addr());
    let info = next_op(&mut client, "serverInfo");
    assert_eq!(info["name"], "rexarm test");
    let advertise = next_op(&mut client, "advertise");
    let channels = advertise["channels"].as_array().unwrap();
    let topics: Vec<&str> = channels
        .iter()
        .map(|c| c["topic"].as_str().unwrap())
        .collect();
    let want: Vec<&str> = JsonChannel::ALL.iter().map(|c| c.topic()).collect();
    let mut sorted = topics.clone();
    sorted.sort_unstable();
    let mut want_sorted = want.clone();
    want_sorted.sort_unstable();
    assert_eq!(sorted, want_sorted);
    let id_of = |topic: &str| {
        let c = channels.iter().find(|c| c["topic"] == topic).unwrap();
        assert_eq!(c["encoding"], "json");
        assert_eq!(c["schemaEncoding"], "jsonschema");
        let schema: Value = serde_json::from_str(c["schema"].as_str().unwrap()).unwrap();
        assert!(schema.is_object(), "{topic}: the schema is JSON Schema");
        c["id"].as_u64().unwrap()
    };
    let arm_state = id_of("/arm/state");
    let tf = id_of("/tf");
    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [{"id": 7, "channelId": arm_state}, {"id": 8, "channelId": tf}],
    });
    client
        .send(Message::Text(subscribe.to_string().into()))
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    while !(server.watched(JsonChannel::ArmState) && server.watched(JsonChannel::Transforms)) {
        assert!(Instant::now() < deadline, "the subscription never arrived");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(!server.watched(JsonChannel::CameraRgb));

    let mut encoder = JsonEncoder::new(Arm::rexarm(), 35.0, 50.0, None);
    let mut json = Vec::new();
    encoder.encode(Sample::State(&state(1)), &mut json);
    encoder.encode(
        Sample::Status(&ArmStatusV2 {
            seq: 1,
            stamp_ns: 5_000_500_000,
            ..ArmStatusV2::default()
        }),
        &mut json,
    );
    // arm/state, its /tf (the first of its 20 ms period) and the status nobody watches.
    assert_eq!(json.len(), 3);
    server.log(&json);
    let mut got = [next_data(&mut client), next_data(&mut client)];
    got.sort_by_key(|g| g.0);
    assert_eq!(got[0].0, 7);
    assert_eq!(
        got[0].1,
        state(1).stamp_ns,
        "log time is the sample's stamp"
    );
    assert_eq!(
        got[0].2, json[0].data,
        "the encoder's bytes, as in the MCAP"
    );
    let v: Value = serde_json::from_slice(&got[0].2).unwrap();
    assert!(v.is_object());
    assert_eq!(got[1].0, 8);
    assert_eq!(got[1].2, json[1].data);
    assert_eq!(
        server.stats(),
        LiveStats {
            sent: 2,
            unwatched: 1,
            decimated: 0,
        }
    );
    // A second state within the same 10 ms (100 Hz) is not sent.
    json.clear();
    encoder.encode(Sample::State(&state(2)), &mut json);
    server.log(&json);
    assert_eq!(server.stats().decimated, 1);
    let stats = server.stop();
    assert_eq!(stats.sent, 2);
}

#[test]
fn a_taken_port_is_refused_with_the_address() {
    let first = LiveServer::start("127.0.0.1:0".parse().unwrap(), "a", 100.0).unwrap();
    let err = LiveServer::start(first.addr(), "b", 100.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains(&first.addr().to_string()), "{err}");
    first.stop();
}
