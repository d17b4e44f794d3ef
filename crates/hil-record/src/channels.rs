//! The recording's channels: topic, schema and encoding of each ([`channels`]).

use crate::{messages, topic};
use serde::Serialize;

/// One channel: topic, schema and message encoding, the same in the file and the live view.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    /// The topic.
    pub topic: &'static str,
    /// The schema's name (`hil.ModelState`, `foxglove.FrameTransform`, ...).
    pub schema_name: String,
    /// `jsonschema` or `protobuf`.
    pub schema_encoding: String,
    /// The schema (a JSON schema, or a protobuf `FileDescriptorSet`).
    pub schema_data: Vec<u8>,
    /// `json` or `protobuf`.
    pub message_encoding: &'static str,
}

/// A JSON channel whose schema is the shape of `example`.
fn json_channel<T: Serialize>(topic: &'static str, name: &str, example: &T) -> ChannelSpec {
    let schema = messages::json_schema_of(name, &messages::example_value(example));
    ChannelSpec {
        topic,
        schema_name: name.to_string(),
        schema_encoding: "jsonschema".into(),
        schema_data: serde_json::to_vec(&schema).expect("schemas serialise"),
        message_encoding: "json",
    }
}

/// A JSON channel whose schema is the shape of `T`'s default value.
fn json_of<T: Serialize + Default>(topic: &'static str, name: &str) -> ChannelSpec {
    json_channel(topic, name, &T::default())
}

/// A channel of one of Foxglove's well-known (protobuf) message types.
fn foxglove_channel<T: foxglove::Encode>(topic: &'static str) -> ChannelSpec {
    let s = T::get_schema().expect("foxglove's well-known schemas");
    ChannelSpec {
        topic,
        schema_name: s.name,
        schema_encoding: s.encoding,
        schema_data: s.data.into_owned(),
        message_encoding: "protobuf",
    }
}

/// The channels of a recording, in channel-id order: the model's, the bench's (`bench`: a HiL
/// run; with its timing if `timed`: the real-time clock), the 3D scene.
pub fn channels(bench: bool, timed: bool) -> Vec<ChannelSpec> {
    use crate::messages::*;
    let events = EventsMsg {
        events: vec![EventMsg {
            leg: "right".into(),
            kind: "touch_down".into(),
        }],
        ..Default::default()
    };
    let control = ControlMsg {
        active: vec!["none".into(); 6],
        ..Default::default()
    };
    let mut v = vec![
        json_of::<ModelStateMsg>(topic::MODEL_STATE, "hil.ModelState"),
        json_of::<LegMsg>(topic::LEG_LEFT, "hil.Leg"),
        json_of::<LegMsg>(topic::LEG_RIGHT, "hil.Leg"),
        json_of::<InterfaceWrenchMsg>(topic::INTERFACE_WRENCH, "hil.InterfaceWrench"),
        json_of::<InterfaceCommandMsg>(topic::INTERFACE_COMMAND, "hil.InterfaceCommand"),
        json_channel(topic::EVENTS, "hil.GaitEvents", &events),
        json_of::<SupervisorMsg>(topic::SUPERVISOR, "hil.Supervisor"),
    ];
    if bench {
        v.extend([
            json_of::<WrenchMsg>(topic::SENSOR_RAW, "hil.SensorWrench"),
            json_of::<WrenchMsg>(topic::SENSOR_ADAPTED, "hil.SensorWrench"),
            json_of::<LegsMsg>(topic::LEGS, "hil.BenchLegs"),
            json_of::<FootPoseMsg>(topic::FOOT_POSE, "hil.FootPose"),
            json_channel(topic::CONTROL, "hil.PlatformControl", &control),
        ]);
        if timed {
            v.push(json_of::<TimingMsg>(topic::TIMING, "hil.BenchTiming"));
        }
    }
    v.push(foxglove_channel::<foxglove::messages::FrameTransform>(
        topic::TF,
    ));
    v.push(foxglove_channel::<foxglove::messages::SceneUpdate>(
        topic::SCENE,
    ));
    v
}
