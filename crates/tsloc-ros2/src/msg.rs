//! The ROS 2 messages tsloc publishes, written once as ROS 2 defines them (`common_interfaces`,
//! `rcl_interfaces`), field for field in their order, so that plain CDR of these structs is
//! what a ROS 2 node sends and reads. Each type's DDS name is the one rmw gives it
//! (`<package>::msg::dds_::<Type>_`), each topic's DDS name the ROS name with the `rt` prefix.

use serde::{Deserialize, Serialize};

/// A message type with its DDS type name.
pub trait RosMessage: Serialize {
    /// The DDS type name, e.g. `geometry_msgs::msg::dds_::PoseWithCovarianceStamped_`.
    const TYPE_NAME: &'static str;
}

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds since the epoch.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// When the data was measured.
    pub stamp: Time,
    /// The frame the data is in.
    pub frame_id: String,
}

/// `geometry_msgs/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// z, metres.
    pub z: f64,
}

/// `geometry_msgs/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Quaternion` (x, y, z, w: the scalar last).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w (scalar).
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/PoseWithCovariance`: row-major 6 × 6 over (x, y, z, rotation about X, about
/// Y, about Z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Its covariance, row-major.
    #[serde(with = "array36")]
    pub covariance: [f64; 36],
}

/// `geometry_msgs/PoseWithCovarianceStamped`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose and its covariance.
    pub pose: PoseWithCovariance,
}

impl RosMessage for PoseWithCovarianceStamped {
    const TYPE_NAME: &'static str = "geometry_msgs::msg::dds_::PoseWithCovarianceStamped_";
}

/// `geometry_msgs/Transform`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/TransformStamped`: `child_frame_id` expressed in `header.frame_id`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// The child's pose in the parent.
    pub transform: Transform,
}

/// `tf2_msgs/TFMessage`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

impl RosMessage for TfMessage {
    const TYPE_NAME: &'static str = "tf2_msgs::msg::dds_::TFMessage_";
}

/// `diagnostic_msgs/KeyValue`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct KeyValue {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`DiagnosticStatus::OK`], `WARN`, `ERROR` or `STALE`.
    pub level: u8,
    /// What it is about.
    pub name: String,
    /// A sentence.
    pub message: String,
    /// The hardware.
    pub hardware_id: String,
    /// The figures.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// All good.
    pub const OK: u8 = 0;
    /// A warning.
    pub const WARN: u8 = 1;
    /// An error.
    pub const ERROR: u8 = 2;
    /// Out of date.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/DiagnosticArray`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp.
    pub header: Header,
    /// One per component.
    pub status: Vec<DiagnosticStatus>,
}

impl RosMessage for DiagnosticArray {
    const TYPE_NAME: &'static str = "diagnostic_msgs::msg::dds_::DiagnosticArray_";
}

/// The ROS 2 distribution a graph message is laid out for: rmw_dds_common's `Gid` holds
/// `char[24]` in Humble and `char[16]` from Iron on (RMW_GID_STORAGE_SIZE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GidLayout {
    /// Humble: 24 bytes, the 16-byte DDS GUID then zeros.
    Humble,
    /// Iron, Jazzy, Kilted and later: the 16-byte GUID.
    #[default]
    IronOrLater,
}

impl GidLayout {
    /// Bytes in a `Gid`.
    pub const fn bytes(self) -> usize {
        match self {
            GidLayout::Humble => 24,
            GidLayout::IronOrLater => 16,
        }
    }
}

/// `rmw_dds_common/Gid`: a DDS entity's GUID (12-byte prefix, 3-byte key, kind), zero-padded to
/// the distribution's size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gid {
    data: [u8; 24],
    layout: GidLayout,
}

impl Gid {
    /// The Gid of the entity whose GUID is `guid`.
    pub fn new(guid: [u8; 16], layout: GidLayout) -> Self {
        let mut data = [0; 24];
        data[..16].copy_from_slice(&guid);
        Self { data, layout }
    }

    /// The bytes on the wire.
    pub fn bytes(&self) -> &[u8] {
        &self.data[..self.layout.bytes()]
    }
}

impl Serialize for Gid {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        // A fixed `char[N]`: N bytes, no length.
        let mut t = s.serialize_tuple(self.layout.bytes())?;
        for b in self.bytes() {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

/// `rmw_dds_common/NodeEntitiesInfo`: a node and the readers and writers it owns.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NodeEntitiesInfo {
    /// The node's namespace (`/` at the root).
    pub node_namespace: String,
    /// The node's name.
    pub node_name: String,
    /// Its readers.
    pub reader_gid_seq: Vec<Gid>,
    /// Its writers.
    pub writer_gid_seq: Vec<Gid>,
}

/// `rmw_dds_common/ParticipantEntitiesInfo`, on `ros_discovery_info`: the nodes of one
/// participant. ROS 2's graph (`ros2 node list`, `ros2 topic info -v`) knows a node only from
/// this message.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParticipantEntitiesInfo {
    /// The participant.
    pub gid: Gid,
    /// Its nodes.
    pub node_entities_info_seq: Vec<NodeEntitiesInfo>,
}

impl RosMessage for ParticipantEntitiesInfo {
    const TYPE_NAME: &'static str = "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_";
}

/// serde for a fixed `float64[36]`: a tuple of 36 (CDR writes a fixed array without a length).
mod array36 {
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserializer, Serializer};

    pub(super) fn serialize<S: Serializer>(v: &[f64; 36], s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(36)?;
        for x in v {
            t.serialize_element(x)?;
        }
        t.end()
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 36], D::Error> {
        struct Array;
        impl<'de> Visitor<'de> for Array {
            type Value = [f64; 36];
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("36 doubles")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; 36], A::Error> {
                let mut out = [0.0; 36];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| A::Error::invalid_length(i, &self))?;
                }
                Ok(out)
            }
        }
        d.deserialize_tuple(36, Array)
    }
}
