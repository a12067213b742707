//! Protobuf messages of the MCAP encoding, and their self-describing schemas
//! (`FileDescriptorSet`s built here, so no `protoc` is needed).
//!
//! `foam.BubbleFrame` (the bubble table of one frame, column by column) is encoded and
//! decoded from the column list `bubbles::COLUMNS` in [`super::frame_msg`]; its descriptor
//! is built there too. The `foxglove.*` messages are the subset of Foxglove's schemas that
//! a sphere scene needs, with Foxglove's field numbers; fields we never set are left out of
//! the descriptor.

use prost::Message;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{
    DescriptorProto, EnumDescriptorProto, EnumValueDescriptorProto, FieldDescriptorProto,
    FileDescriptorProto, FileDescriptorSet,
};

#[derive(Clone, PartialEq, Message)]
pub struct Timestamp {
    #[prost(int64, tag = "1")]
    pub seconds: i64,
    #[prost(int32, tag = "2")]
    pub nanos: i32,
}

#[derive(Clone, Copy, PartialEq, Message)]
pub struct Vector3 {
    #[prost(double, tag = "1")]
    pub x: f64,
    #[prost(double, tag = "2")]
    pub y: f64,
    #[prost(double, tag = "3")]
    pub z: f64,
}

#[derive(Clone, Copy, PartialEq, Message)]
pub struct Quaternion {
    #[prost(double, tag = "1")]
    pub x: f64,
    #[prost(double, tag = "2")]
    pub y: f64,
    #[prost(double, tag = "3")]
    pub z: f64,
    #[prost(double, tag = "4")]
    pub w: f64,
}

#[derive(Clone, Copy, PartialEq, Message)]
pub struct Pose {
    #[prost(message, optional, tag = "1")]
    pub position: Option<Vector3>,
    #[prost(message, optional, tag = "2")]
    pub orientation: Option<Quaternion>,
}

#[derive(Clone, Copy, PartialEq, Message)]
pub struct Color {
    #[prost(double, tag = "1")]
    pub r: f64,
    #[prost(double, tag = "2")]
    pub g: f64,
    #[prost(double, tag = "3")]
    pub b: f64,
    #[prost(double, tag = "4")]
    pub a: f64,
}

/// Foxglove's SpherePrimitive and CubePrimitive share this layout: `size` is the full
/// extent (a sphere's diameter).
#[derive(Clone, Copy, PartialEq, Message)]
pub struct Primitive {
    #[prost(message, optional, tag = "1")]
    pub pose: Option<Pose>,
    #[prost(message, optional, tag = "2")]
    pub size: Option<Vector3>,
    #[prost(message, optional, tag = "3")]
    pub color: Option<Color>,
}

#[derive(Clone, PartialEq, Message)]
pub struct SceneEntity {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "2")]
    pub frame_id: String,
    #[prost(string, tag = "3")]
    pub id: String,
    #[prost(message, optional, tag = "4")]
    pub lifetime: Option<Timestamp>,
    #[prost(bool, tag = "5")]
    pub frame_locked: bool,
    #[prost(message, repeated, tag = "8")]
    pub cubes: Vec<Primitive>,
    #[prost(message, repeated, tag = "9")]
    pub spheres: Vec<Primitive>,
}

#[derive(Clone, PartialEq, Message)]
pub struct SceneEntityDeletion {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(int32, tag = "2")]
    pub r#type: i32,
    #[prost(string, tag = "3")]
    pub id: String,
}

#[derive(Clone, PartialEq, Message)]
pub struct SceneUpdate {
    #[prost(message, repeated, tag = "1")]
    pub deletions: Vec<SceneEntityDeletion>,
    #[prost(message, repeated, tag = "2")]
    pub entities: Vec<SceneEntity>,
}

pub(crate) fn field(
    name: &str,
    number: i32,
    ty: Type,
    repeated: bool,
    type_name: Option<&str>,
) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.into()),
        number: Some(number),
        label: Some(if repeated {
            Label::Repeated
        } else {
            Label::Optional
        } as i32),
        r#type: Some(ty as i32),
        type_name: type_name.map(Into::into),
        json_name: Some(name.into()),
        ..Default::default()
    }
}

pub(crate) fn message(name: &str, fields: Vec<FieldDescriptorProto>) -> DescriptorProto {
    DescriptorProto {
        name: Some(name.into()),
        field: fields,
        ..Default::default()
    }
}

pub(crate) fn file(
    name: &str,
    package: &str,
    deps: &[&str],
    messages: Vec<DescriptorProto>,
) -> FileDescriptorProto {
    FileDescriptorProto {
        name: Some(name.into()),
        package: Some(package.into()),
        dependency: deps.iter().map(|d| d.to_string()).collect(),
        message_type: messages,
        syntax: Some("proto3".into()),
        ..Default::default()
    }
}

/// The schema of `/foam/scene`: `foxglove.SceneUpdate` and what it uses.
pub fn scene_update_descriptor() -> Vec<u8> {
    use Type::*;
    let time = |name: &str| {
        message(
            name,
            vec![
                field("seconds", 1, Int64, false, None),
                field("nanos", 2, Int32, false, None),
            ],
        )
    };
    let google = file(
        "google/protobuf/timestamp.proto",
        "google.protobuf",
        &[],
        vec![time("Timestamp")],
    );
    let duration = file(
        "google/protobuf/duration.proto",
        "google.protobuf",
        &[],
        vec![time("Duration")],
    );
    let xyz = |name: &str, w: bool| {
        let mut f = vec![
            field("x", 1, Double, false, None),
            field("y", 2, Double, false, None),
            field("z", 3, Double, false, None),
        ];
        if w {
            f.push(field("w", 4, Double, false, None));
        }
        message(name, f)
    };
    let prim = |name: &str| {
        message(
            name,
            vec![
                field("pose", 1, Message, false, Some(".foxglove.Pose")),
                field("size", 2, Message, false, Some(".foxglove.Vector3")),
                field("color", 3, Message, false, Some(".foxglove.Color")),
            ],
        )
    };
    let mut deletion = message(
        "SceneEntityDeletion",
        vec![
            field(
                "timestamp",
                1,
                Message,
                false,
                Some(".google.protobuf.Timestamp"),
            ),
            field(
                "type",
                2,
                Enum,
                false,
                Some(".foxglove.SceneEntityDeletion.Type"),
            ),
            field("id", 3, String, false, None),
        ],
    );
    deletion.enum_type.push(EnumDescriptorProto {
        name: Some("Type".into()),
        value: vec![
            EnumValueDescriptorProto {
                name: Some("MATCHING_ID".into()),
                number: Some(0),
                ..Default::default()
            },
            EnumValueDescriptorProto {
                name: Some("ALL".into()),
                number: Some(1),
                ..Default::default()
            },
        ],
        ..Default::default()
    });
    let foxglove = file(
        "foxglove/SceneUpdate.proto",
        "foxglove",
        &[
            "google/protobuf/timestamp.proto",
            "google/protobuf/duration.proto",
        ],
        vec![
            xyz("Vector3", false),
            xyz("Quaternion", true),
            message(
                "Pose",
                vec![
                    field("position", 1, Message, false, Some(".foxglove.Vector3")),
                    field(
                        "orientation",
                        2,
                        Message,
                        false,
                        Some(".foxglove.Quaternion"),
                    ),
                ],
            ),
            message(
                "Color",
                vec![
                    field("r", 1, Double, false, None),
                    field("g", 2, Double, false, None),
                    field("b", 3, Double, false, None),
                    field("a", 4, Double, false, None),
                ],
            ),
            prim("SpherePrimitive"),
            prim("CubePrimitive"),
            message(
                "SceneEntity",
                vec![
                    field(
                        "timestamp",
                        1,
                        Message,
                        false,
                        Some(".google.protobuf.Timestamp"),
                    ),
                    field("frame_id", 2, String, false, None),
                    field("id", 3, String, false, None),
                    field(
                        "lifetime",
                        4,
                        Message,
                        false,
                        Some(".google.protobuf.Duration"),
                    ),
                    field("frame_locked", 5, Bool, false, None),
                    field("cubes", 8, Message, true, Some(".foxglove.CubePrimitive")),
                    field(
                        "spheres",
                        9,
                        Message,
                        true,
                        Some(".foxglove.SpherePrimitive"),
                    ),
                ],
            ),
            deletion,
            message(
                "SceneUpdate",
                vec![
                    field(
                        "deletions",
                        1,
                        Message,
                        true,
                        Some(".foxglove.SceneEntityDeletion"),
                    ),
                    field("entities", 2, Message, true, Some(".foxglove.SceneEntity")),
                ],
            ),
        ],
    );
    FileDescriptorSet {
        file: vec![google, duration, foxglove],
    }
    .encode_to_vec()
}
