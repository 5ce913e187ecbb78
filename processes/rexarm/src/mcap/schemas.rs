//! The JSON Schemas of the recording's JSON channels (`jsonschema` schema encoding, `json`
//! message encoding), as constants.
//!
//! The four `foxglove.*` schemas are Foxglove's well-known message schemas
//! (<https://docs.foxglove.dev/docs/visualization/message-schemas>), written here with the
//! fields this recorder fills, under Foxglove's names and types, every object inline (no
//! `$ref`): Foxglove recognises a channel by the schema's name and decodes the JSON message
//! with it (`contentEncoding: base64` marks the image bytes). The `rexarm.*` schemas describe
//! the wire samples as JSON for plots; the raw channels carry the samples themselves.

/// Foxglove's `time`: seconds and nanoseconds (here of CLOCK_MONOTONIC).
macro_rules! time {
    () => {
        r#"{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"required":["sec","nsec"]}"#
    };
}

/// Foxglove's `duration`.
macro_rules! duration {
    () => {
        r#"{"type":"object","title":"duration","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"required":["sec","nsec"]}"#
    };
}

macro_rules! color {
    () => {
        r#"{"title":"foxglove.Color","type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}},"required":["r","g","b","a"]}"#
    };
}

macro_rules! point2 {
    () => {
        r#"{"title":"foxglove.Point2","type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"}},"required":["x","y"]}"#
    };
}

macro_rules! vector3 {
    () => {
        r#"{"title":"foxglove.Vector3","type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}},"required":["x","y","z"]}"#
    };
}

macro_rules! quaternion {
    () => {
        r#"{"title":"foxglove.Quaternion","type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}},"required":["x","y","z","w"]}"#
    };
}

macro_rules! pose {
    () => {
        concat!(
            r#"{"title":"foxglove.Pose","type":"object","properties":{"position":"#,
            vector3!(),
            r#","orientation":"#,
            quaternion!(),
            r#"},"required":["position","orientation"]}"#
        )
    };
}

macro_rules! key_values {
    () => {
        r#"{"type":"array","items":{"title":"foxglove.KeyValuePair","type":"object","properties":{"key":{"type":"string"},"value":{"type":"string"}},"required":["key","value"]}}"#
    };
}

/// An array of a primitive this recorder never fills (kept so every entity has every array).
macro_rules! unused_primitives {
    ($title:literal) => {
        concat!(
            r#"{"type":"array","items":{"title":""#,
            $title,
            r#"","type":"object"}}"#
        )
    };
}

/// Schema name of the camera's JPEG frames.
pub const COMPRESSED_IMAGE_NAME: &str = "foxglove.CompressedImage";
/// `foxglove.CompressedImage`: `timestamp`, `frame_id`, `data` (base64), `format`.
pub const COMPRESSED_IMAGE: &str = concat!(
    r#"{"title":"foxglove.CompressedImage","description":"A compressed image","type":"object","properties":{"timestamp":"#,
    time!(),
    r#","frame_id":{"type":"string"},"data":{"type":"string","contentEncoding":"base64"},"format":{"type":"string"}},"required":["timestamp","frame_id","data","format"]}"#
);

/// Schema name of the detections drawn on the image.
pub const IMAGE_ANNOTATIONS_NAME: &str = "foxglove.ImageAnnotations";
/// `foxglove.ImageAnnotations`: `circles`, `points` (polygons), `texts`.
pub const IMAGE_ANNOTATIONS: &str = concat!(
    r#"{"title":"foxglove.ImageAnnotations","description":"Array of annotations for a 2D image","type":"object","properties":{"circles":{"type":"array","items":{"title":"foxglove.CircleAnnotation","type":"object","properties":{"timestamp":"#,
    time!(),
    r#","position":"#,
    point2!(),
    r#","diameter":{"type":"number"},"thickness":{"type":"number"},"fill_color":"#,
    color!(),
    r#","outline_color":"#,
    color!(),
    r#"},"required":["timestamp","position","diameter","thickness","fill_color","outline_color"]}},"points":{"type":"array","items":{"title":"foxglove.PointsAnnotation","type":"object","properties":{"timestamp":"#,
    time!(),
    r#","type":{"title":"foxglove.PointsAnnotationType","oneOf":[{"title":"UNKNOWN","const":0},{"title":"POINTS","const":1},{"title":"LINE_LOOP","const":2},{"title":"LINE_STRIP","const":3},{"title":"LINE_LIST","const":4}]},"points":{"type":"array","items":"#,
    point2!(),
    r#"},"outline_color":"#,
    color!(),
    r#","outline_colors":{"type":"array","items":"#,
    color!(),
    r#"},"fill_color":"#,
    color!(),
    r#","thickness":{"type":"number"}},"required":["timestamp","type","points","outline_color","outline_colors","fill_color","thickness"]}},"texts":{"type":"array","items":{"title":"foxglove.TextAnnotation","type":"object","properties":{"timestamp":"#,
    time!(),
    r#","position":"#,
    point2!(),
    r#","text":{"type":"string"},"font_size":{"type":"number"},"text_color":"#,
    color!(),
    r#","background_color":"#,
    color!(),
    r#"},"required":["timestamp","position","text","font_size","text_color","background_color"]}}},"required":["circles","points","texts"]}"#
);

/// Schema name of the blocks as 3D entities.
pub const SCENE_UPDATE_NAME: &str = "foxglove.SceneUpdate";
/// `foxglove.SceneUpdate`: `deletions` and `entities` with `cubes` and `texts` filled.
pub const SCENE_UPDATE: &str = concat!(
    r#"{"title":"foxglove.SceneUpdate","description":"An update to the entities displayed in a 3D scene","type":"object","properties":{"deletions":{"type":"array","items":{"title":"foxglove.SceneEntityDeletion","type":"object","properties":{"timestamp":"#,
    time!(),
    r#","type":{"title":"foxglove.SceneEntityDeletionType","oneOf":[{"title":"MATCHING_ID","const":0},{"title":"ALL","const":1}]},"id":{"type":"string"}},"required":["timestamp","type","id"]}},"entities":{"type":"array","items":{"title":"foxglove.SceneEntity","type":"object","properties":{"timestamp":"#,
    time!(),
    r#","frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":"#,
    duration!(),
    r#","frame_locked":{"type":"boolean"},"metadata":"#,
    key_values!(),
    r#","arrows":"#,
    unused_primitives!("foxglove.ArrowPrimitive"),
    r#","cubes":{"type":"array","items":{"title":"foxglove.CubePrimitive","type":"object","properties":{"pose":"#,
    pose!(),
    r#","size":"#,
    vector3!(),
    r#","color":"#,
    color!(),
    r#"},"required":["pose","size","color"]}},"spheres":"#,
    unused_primitives!("foxglove.SpherePrimitive"),
    r#","cylinders":"#,
    unused_primitives!("foxglove.CylinderPrimitive"),
    r#","lines":"#,
    unused_primitives!("foxglove.LinePrimitive"),
    r#","triangles":"#,
    unused_primitives!("foxglove.TriangleListPrimitive"),
    r#","texts":{"type":"array","items":{"title":"foxglove.TextPrimitive","type":"object","properties":{"pose":"#,
    pose!(),
    r#","billboard":{"type":"boolean"},"font_size":{"type":"number"},"scale_invariant":{"type":"boolean"},"color":"#,
    color!(),
    r#","text":{"type":"string"}},"required":["pose","billboard","font_size","scale_invariant","color","text"]}},"models":"#,
    unused_primitives!("foxglove.ModelPrimitive"),
    r#"},"required":["timestamp","frame_id","id","lifetime","frame_locked","metadata","arrows","cubes","spheres","cylinders","lines","triangles","texts","models"]}}},"required":["deletions","entities"]}"#
);

/// Schema name of the arm's frames.
pub const FRAME_TRANSFORMS_NAME: &str = "foxglove.FrameTransforms";
/// `foxglove.FrameTransforms`: parent to child, translation (m) then rotation.
pub const FRAME_TRANSFORMS: &str = concat!(
    r#"{"title":"foxglove.FrameTransforms","description":"An array of FrameTransform messages","type":"object","properties":{"transforms":{"type":"array","items":{"title":"foxglove.FrameTransform","type":"object","properties":{"timestamp":"#,
    time!(),
    r#","parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":"#,
    vector3!(),
    r#","rotation":"#,
    quaternion!(),
    r#"},"required":["timestamp","parent_frame_id","child_frame_id","translation","rotation"]}}},"required":["transforms"]}"#
);

/// Schema name of `/arm/state`.
pub const ARM_STATE_NAME: &str = "rexarm.ArmState";
/// `rexarm.ArmState`: one `arm/state` sample (`rexarm::ArmStateV1`), per-joint arrays base first.
pub const ARM_STATE: &str = concat!(
    r#"{"title":"rexarm.ArmState","description":"The servo loop's arm/state sample (rexarm::ArmStateV1)","type":"object","properties":{"seq":{"type":"integer"},"timestamp":"#,
    time!(),
    r#","position_rad":{"type":"array","items":{"type":"number"}},"speed_rad_s":{"type":"array","items":{"type":"number"}},"load_frac":{"type":"array","items":{"type":"number"}},"goal_rad":{"type":"array","items":{"type":"number"}},"goal_speed_rad_s":{"type":"array","items":{"type":"number"}},"wake_lateness_us":{"type":"number"},"cycle_duration_us":{"type":"number"},"plan_id":{"type":"integer"},"plan_time_s":{"type":"number"},"pump_on":{"type":"boolean"},"pump_confirmed":{"type":["boolean","null"]},"mode":{"type":"string"}},"required":["seq","timestamp","position_rad","speed_rad_s","load_frac","goal_rad","goal_speed_rad_s","wake_lateness_us","cycle_duration_us","plan_id","plan_time_s","pump_on","pump_confirmed","mode"]}"#
);

/// Schema name of `/arm/status`.
pub const ARM_STATUS_NAME: &str = "rexarm.ArmStatus";
/// `rexarm.ArmStatus`: one `arm/status` sample (`rexarm::ArmStatusV2`).
pub const ARM_STATUS: &str = concat!(
    r#"{"title":"rexarm.ArmStatus","description":"The servo loop's health (rexarm::ArmStatusV2)","type":"object","properties":{"seq":{"type":"integer"},"timestamp":"#,
    time!(),
    r#","mode":{"type":"string"},"faults":{"type":"array","items":{"type":"string"}},"cycles":{"type":"integer"},"overruns":{"type":"integer"},"bus_timeouts":{"type":"integer"},"checksum_errors":{"type":"integer"},"accepted_plans":{"type":"integer"},"rejected_plans":{"type":"integer"},"active_plan_id":{"type":"integer"},"last_reject_plan_id":{"type":"integer"},"last_reject_code":{"type":"string"},"last_reject_text":{"type":"string"},"lease_holder_id":{"type":"integer"},"lease_holder_name":{"type":"string"},"lease_remaining_ms":{"type":"integer"},"rejected_commands":{"type":"integer"},"last_command_reject_text":{"type":"string"}},"required":["seq","timestamp","mode","faults","cycles","overruns"]}"#
);

/// Schema name of `/task/status`.
pub const TASK_STATUS_NAME: &str = "rexarm.TaskStatus";
/// `rexarm.TaskStatus`: one `task/status` sample (`rexarm::TaskStatusV2`), the planner's steps.
pub const TASK_STATUS: &str = concat!(
    r#"{"title":"rexarm.TaskStatus","description":"The task planner's progress (rexarm::TaskStatusV2)","type":"object","properties":{"seq":{"type":"integer"},"timestamp":"#,
    time!(),
    r#","elapsed_s":{"type":"number"},"task":{"type":["string","null"]},"state":{"type":"integer"},"step":{"type":"string"},"target":{"type":["string","null"]},"blocks_placed":{"type":"integer"},"message":{"type":"string"}},"required":["seq","timestamp","elapsed_s","task","state","step","target","blocks_placed","message"]}"#
);

/// Schema and message encoding of the raw channels: the sample's bytes as iceoryx2 carries
/// them (`#[repr(C)]`, little-endian, no implicit padding).
pub const RAW_ENCODING: &str = "rexarm/raw";

/// The schema data of a raw channel: which payload and how many bytes each message has.
pub fn raw_schema(type_name: &str, size_bytes: usize, service: &str) -> String {
    serde_json::json!({
        "type_name": type_name,
        "size_bytes": size_bytes,
        "service": service,
        "layout": "#[repr(C)], little-endian, no implicit padding (shared_types)",
    })
    .to_string()
}

/// A small JSON Schema checker for the tests: types, `properties`, `required`, `items`.
#[cfg(test)]
pub(crate) mod check {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use serde_json::Value;

    fn type_ok(t: &str, v: &Value) -> bool {
        match t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "string" => v.is_string(),
            "number" => v.is_number(),
            "integer" => v.is_u64() || v.is_i64(),
            "boolean" => v.is_boolean(),
            "null" => v.is_null(),
            _ => false,
        }
    }

    /// Panics naming the path where `msg` breaks `schema`: a wrong type, a missing required
    /// key, or a key the schema does not have.
    pub fn conforms(schema: &Value, msg: &Value, at: &str) {
        match &schema["type"] {
            Value::String(t) => assert!(type_ok(t, msg), "{at}: {msg} is not {t}"),
            Value::Array(ts) => assert!(
                ts.iter().any(|t| type_ok(t.as_str().unwrap(), msg)),
                "{at}: {msg} is none of {ts:?}"
            ),
            _ => {}
        }
        if let (Some(props), Some(obj)) = (schema["properties"].as_object(), msg.as_object()) {
            for (k, v) in obj {
                let sub = props
                    .get(k)
                    .unwrap_or_else(|| panic!("{at}: `{k}` is not in the schema"));
                conforms(sub, v, &format!("{at}.{k}"));
            }
            for r in schema["required"].as_array().into_iter().flatten() {
                let r = r.as_str().unwrap();
                assert!(obj.contains_key(r), "{at}: required `{r}` missing");
            }
        }
        if let (Some(items), Some(arr)) = (schema.get("items"), msg.as_array()) {
            for (i, v) in arr.iter().enumerate() {
                conforms(items, v, &format!("{at}[{i}]"));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    const ALL: [(&str, &str); 7] = [
        (COMPRESSED_IMAGE_NAME, COMPRESSED_IMAGE),
        (IMAGE_ANNOTATIONS_NAME, IMAGE_ANNOTATIONS),
        (SCENE_UPDATE_NAME, SCENE_UPDATE),
        (FRAME_TRANSFORMS_NAME, FRAME_TRANSFORMS),
        (ARM_STATE_NAME, ARM_STATE),
        (ARM_STATUS_NAME, ARM_STATUS),
        (TASK_STATUS_NAME, TASK_STATUS),
    ];

    /// Every `required` names a property of its object, everywhere in the schema.
    fn check_required(v: &serde_json::Value, at: &str) {
        match v {
            serde_json::Value::Object(map) => {
                if let Some(req) = map.get("required") {
                    let props = map["properties"].as_object().expect(at);
                    for r in req.as_array().expect(at) {
                        let r = r.as_str().expect(at);
                        assert!(
                            props.contains_key(r),
                            "{at}: `{r}` required, not a property"
                        );
                    }
                }
                for (k, child) in map {
                    check_required(child, &format!("{at}.{k}"));
                }
            }
            serde_json::Value::Array(items) => {
                for child in items {
                    check_required(child, at);
                }
            }
            _ => {}
        }
    }

    #[test]
    fn every_schema_is_json_with_its_name_as_title_and_sound_required_lists() {
        for (name, schema) in ALL {
            let v: serde_json::Value =
                serde_json::from_str(schema).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(v["title"], name);
            assert_eq!(v["type"], "object", "{name}");
            check_required(&v, name);
        }
        let image: serde_json::Value = serde_json::from_str(COMPRESSED_IMAGE).unwrap();
        assert_eq!(image["properties"]["data"]["contentEncoding"], "base64");
    }

    #[test]
    fn the_raw_schema_names_the_type_and_size() {
        let v: serde_json::Value =
            serde_json::from_str(&raw_schema("rexarm::ArmStateV1", 296, "arm/state")).unwrap();
        assert_eq!(v["type_name"], "rexarm::ArmStateV1");
        assert_eq!(v["size_bytes"], 296);
        assert_eq!(v["service"], "arm/state");
    }
}
