//! Standard ROS 2 messages as serde types, encoded in CDR.
//!
//! Every struct's fields are in the order of its `.msg` definition, so serde's data model maps
//! onto the OMG CDR encoding of ROS 2 (XCDR1, little endian, each primitive aligned to its size
//! relative to the payload after the 4-byte encapsulation header; a `string` is its `u32` length
//! with the terminating NUL, then the bytes and the NUL; a sequence its `u32` length then the
//! elements; a fixed array its elements only). [`encode`] and [`decode`] add and check the
//! encapsulation header (`00 01 00 00`, CDR little endian), as DDS and rosbag2 carry it.
//!
//! Each message type implements [`RosMessage`]: its ROS 2 type name (`sensor_msgs/msg/JointState`,
//! the form DDS topic types and rosbag2 use) and its full `ros2msg` definition with the
//! definitions it depends on, the text a rosbag2 MCAP file stores as the channel's schema.

use serde::{Deserialize, Serialize, de::DeserializeOwned};

/// The encapsulation header of a CDR little-endian payload (RTPS 9.4.2.12: `CDR_LE`, options 0).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A ROS 2 message: its type name and `.msg` definition.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// The ROS 2 type name, `package/msg/Name`.
    const TYPE: &'static str;
    /// The `ros2msg` schema: this type's definition, then each dependency's after a line of 80
    /// `=` and `MSG: package/Name` (the format rosbag2 and MCAP's ros2msg profile use).
    fn definition() -> String;
}

/// Errors decoding a CDR payload.
#[derive(Debug, thiserror::Error)]
pub enum MsgError {
    /// The payload is shorter than the encapsulation header.
    #[error("CDR payload of {0} bytes has no encapsulation header")]
    Short(usize),
    /// The encapsulation is not CDR little or big endian (XCDR1).
    #[error("unsupported CDR encapsulation {0:02x} {1:02x}")]
    Encapsulation(u8, u8),
    /// The body does not decode as the expected type.
    #[error("malformed {ty}: {reason}")]
    Body {
        /// The ROS type expected.
        ty: &'static str,
        /// What the decoder said.
        reason: String,
    },
}

/// Encodes `m` as a CDR little-endian payload with its encapsulation header.
pub fn encode<T: RosMessage>(m: &T) -> Vec<u8> {
    let mut out = CDR_LE_HEADER.to_vec();
    // Serialising into a Vec cannot fail for these types (no maps, no unsized sequences).
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).unwrap_or_default();
    out.extend_from_slice(&body);
    out
}

/// Decodes a CDR payload (little or big endian) with its encapsulation header as `T`.
pub fn decode<T: RosMessage>(bytes: &[u8]) -> Result<T, MsgError> {
    if bytes.len() < 4 {
        return Err(MsgError::Short(bytes.len()));
    }
    let body = &bytes[4..];
    let r = match (bytes[0], bytes[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        (a, b) => return Err(MsgError::Encapsulation(a, b)),
    };
    r.map(|(m, _)| m).map_err(|e| MsgError::Body {
        ty: T::TYPE,
        reason: e.to_string(),
    })
}

const SEPARATOR: &str =
    "================================================================================";

/// Joins a definition with its dependencies' (each `(name, text)`), in rosbag2's format.
fn with_deps(main: &str, deps: &[(&str, &str)]) -> String {
    let mut s = main.trim_end().to_string();
    s.push('\n');
    for (name, text) in deps {
        s.push_str(SEPARATOR);
        s.push_str("\nMSG: ");
        s.push_str(name);
        s.push('\n');
        s.push_str(text.trim_end());
        s.push('\n');
    }
    s
}

macro_rules! ros_message {
    ($t:ty, $name:literal, $def:expr, [$($dep:ident),*]) => {
        impl RosMessage for $t {
            const TYPE: &'static str = $name;
            fn definition() -> String {
                with_deps($def, &[$(($dep.0, $dep.1)),*])
            }
        }
    };
}

// --- builtin_interfaces, std_msgs -------------------------------------------------------------

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the epoch (or the clock's zero).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0..1e9.
    pub nanosec: u32,
}

impl Time {
    /// The time `t` seconds (t ≥ 0), rounded to the nanosecond.
    pub fn from_secs(t: f64) -> Time {
        let ns = (t.max(0.0) * 1e9).round() as u64;
        Time {
            sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
    /// This time in seconds.
    pub fn secs(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
    /// This time in nanoseconds (negative seconds count as 0).
    pub fn nanos(&self) -> u64 {
        self.sec.max(0) as u64 * 1_000_000_000 + self.nanosec as u64
    }
}

/// `builtin_interfaces/msg/Duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0..1e9.
    pub nanosec: u32,
}

const TIME: (&str, &str) = ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec");
const DURATION: (&str, &str) = ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec");

/// `std_msgs/msg/Header`: stamp and coordinate frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was acquired.
    pub stamp: Time,
    /// The coordinate frame the data is in.
    pub frame_id: String,
}

impl Header {
    /// A header at `t` seconds in `frame`.
    pub fn at(t: f64, frame: &str) -> Header {
        Header {
            stamp: Time::from_secs(t),
            frame_id: frame.to_string(),
        }
    }
}

const HEADER: (&str, &str) = (
    "std_msgs/Header",
    "builtin_interfaces/Time stamp\nstring frame_id",
);

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}
ros_message!(StringMsg, "std_msgs/msg/String", "string data", []);

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label of the dimension.
    pub label: String,
    /// Size of the dimension.
    pub size: u32,
    /// Stride of the dimension.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// The dimensions.
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front of `data`.
    pub data_offset: u32,
}

const LAYOUT: (&str, &str) = (
    "std_msgs/MultiArrayLayout",
    "MultiArrayDimension[] dim\nuint32 data_offset",
);
const DIMENSION: (&str, &str) = (
    "std_msgs/MultiArrayDimension",
    "string label\nuint32 size\nuint32 stride",
);

/// `std_msgs/msg/Float64MultiArray`: the command message of ros2_control's forward command
/// controllers (joint efforts, in the controller's joint order).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// The layout.
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}
ros_message!(
    Float64MultiArray,
    "std_msgs/msg/Float64MultiArray",
    "MultiArrayLayout layout\nfloat64[] data",
    [LAYOUT, DIMENSION]
);

impl Float64MultiArray {
    /// A one-dimensional array labelled `label`.
    pub fn vector(label: &str, data: Vec<f64>) -> Float64MultiArray {
        Float64MultiArray {
            layout: MultiArrayLayout {
                dim: vec![MultiArrayDimension {
                    label: label.to_string(),
                    size: data.len() as u32,
                    stride: data.len() as u32,
                }],
                data_offset: 0,
            },
            data,
        }
    }
}

/// `std_msgs/msg/ColorRGBA`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRGBA {
    /// Red, 0..1.
    pub r: f32,
    /// Green, 0..1.
    pub g: f32,
    /// Blue, 0..1.
    pub b: f32,
    /// Opacity, 0..1.
    pub a: f32,
}

const COLOR: (&str, &str) = (
    "std_msgs/ColorRGBA",
    "float32 r\nfloat32 g\nfloat32 b\nfloat32 a",
);

// --- geometry_msgs ----------------------------------------------------------------------------

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// z, metres.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion` (x, y, z, w).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position, metres.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`: a perceived pose (the foot's, the shoe's).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp (acquisition time) and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

/// `geometry_msgs/msg/Wrench`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3,
    /// Torque, N m.
    pub torque: Vector3,
}

/// `geometry_msgs/msg/WrenchStamped`: the wrist force/torque sensor.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WrenchStamped {
    /// Stamp and sensor frame.
    pub header: Header,
    /// The wrench.
    pub wrench: Wrench,
}

/// `geometry_msgs/msg/Transform`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation, metres.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// Parent ← child.
    pub transform: Transform,
}

const VECTOR3: (&str, &str) = ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z");
const POINT: (&str, &str) = ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z");
const QUATERNION: (&str, &str) = (
    "geometry_msgs/Quaternion",
    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
);
const POSE: (&str, &str) = (
    "geometry_msgs/Pose",
    "Point position\nQuaternion orientation",
);
const POSE_STAMPED: (&str, &str) = (
    "geometry_msgs/PoseStamped",
    "std_msgs/Header header\nPose pose",
);
const WRENCH: (&str, &str) = ("geometry_msgs/Wrench", "Vector3 force\nVector3 torque");
const TRANSFORM: (&str, &str) = (
    "geometry_msgs/Transform",
    "Vector3 translation\nQuaternion rotation",
);
const TRANSFORM_STAMPED: (&str, &str) = (
    "geometry_msgs/TransformStamped",
    "std_msgs/Header header\nstring child_frame_id\nTransform transform",
);

ros_message!(
    PoseStamped,
    "geometry_msgs/msg/PoseStamped",
    POSE_STAMPED.1,
    [HEADER, TIME, POSE, POINT, QUATERNION]
);
ros_message!(
    WrenchStamped,
    "geometry_msgs/msg/WrenchStamped",
    "std_msgs/Header header\nWrench wrench",
    [HEADER, TIME, WRENCH, VECTOR3]
);

/// `tf2_msgs/msg/TFMessage`: the `/tf` topic.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}
ros_message!(
    TFMessage,
    "tf2_msgs/msg/TFMessage",
    "geometry_msgs/TransformStamped[] transforms",
    [
        TRANSFORM_STAMPED,
        HEADER,
        TIME,
        TRANSFORM,
        VECTOR3,
        QUATERNION
    ]
);

// --- sensor_msgs, nav_msgs, visualization_msgs ------------------------------------------------

/// `sensor_msgs/msg/JointState`: the arm's encoders and joint-torque sensors.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, rad.
    pub position: Vec<f64>,
    /// Velocities, rad/s.
    pub velocity: Vec<f64>,
    /// Efforts (measured joint torques), N m.
    pub effort: Vec<f64>,
}
ros_message!(
    JointState,
    "sensor_msgs/msg/JointState",
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort",
    [HEADER, TIME]
);

/// `nav_msgs/msg/Path`: the LQT reference.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// Stamp and frame.
    pub header: Header,
    /// The poses.
    pub poses: Vec<PoseStamped>,
}
ros_message!(
    Path,
    "nav_msgs/msg/Path",
    "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses",
    [HEADER, TIME, POSE_STAMPED, POSE, POINT, QUATERNION]
);

/// `sensor_msgs/msg/CompressedImage` (a `Marker`'s texture; tandem leaves it empty).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Stamp and frame.
    pub header: Header,
    /// Image format.
    pub format: String,
    /// Compressed bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/UVCoordinate`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UVCoordinate {
    /// u.
    pub u: f32,
    /// v.
    pub v: f32,
}

/// `visualization_msgs/msg/MeshFile`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshFile {
    /// File name.
    pub filename: String,
    /// Contents.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/Marker` (the Humble-and-later definition, with texture and mesh file).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Stamp and frame.
    pub header: Header,
    /// Namespace.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// Shape ([`Marker::SPHERE`], ...).
    #[serde(rename = "type")]
    pub kind: i32,
    /// [`Marker::ADD`], [`Marker::DELETEALL`], ...
    pub action: i32,
    /// Pose of the shape.
    pub pose: Pose,
    /// Size: for a sphere, its three diameters along the pose's axes, metres.
    pub scale: Vector3,
    /// Colour.
    pub color: ColorRGBA,
    /// How long the marker lives (0: forever).
    pub lifetime: Duration,
    /// Re-transform into the frame every update.
    pub frame_locked: bool,
    /// Points (lists, strips).
    pub points: Vec<Point>,
    /// Per-point colours.
    pub colors: Vec<ColorRGBA>,
    /// Texture resource.
    pub texture_resource: String,
    /// Texture.
    pub texture: CompressedImage,
    /// Texture coordinates.
    pub uv_coordinates: Vec<UVCoordinate>,
    /// Text (text markers).
    pub text: String,
    /// Mesh resource.
    pub mesh_resource: String,
    /// Mesh file.
    pub mesh_file: MeshFile,
    /// Use the mesh's materials.
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// Shape: sphere (an ellipsoid with unequal scales).
    pub const SPHERE: i32 = 2;
    /// Shape: line strip.
    pub const LINE_STRIP: i32 = 4;
    /// Action: add or modify.
    pub const ADD: i32 = 0;
    /// Action: delete every marker.
    pub const DELETEALL: i32 = 3;
}

const MARKER: (&str, &str) = (
    "visualization_msgs/Marker",
    "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n\
int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\n\
int32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\n\
int32 DELETE=2\nint32 DELETEALL=3\n\
std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\n\
geometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\n\
bool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n\
string texture_resource\nsensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\n\
string text\nstring mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials",
);
const COMPRESSED_IMAGE: (&str, &str) = (
    "sensor_msgs/CompressedImage",
    "std_msgs/Header header\nstring format\nuint8[] data",
);
const UV: (&str, &str) = ("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v");
const MESH_FILE: (&str, &str) = (
    "visualization_msgs/MeshFile",
    "string filename\nuint8[] data",
);

/// `visualization_msgs/msg/MarkerArray`: the HSMM's product Gaussians as ellipsoids.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers.
    pub markers: Vec<Marker>,
}
ros_message!(
    MarkerArray,
    "visualization_msgs/msg/MarkerArray",
    "Marker[] markers",
    [
        MARKER,
        HEADER,
        TIME,
        POSE,
        POINT,
        QUATERNION,
        VECTOR3,
        COLOR,
        DURATION,
        COMPRESSED_IMAGE,
        UV,
        MESH_FILE
    ]
);

// --- conversions ------------------------------------------------------------------------------

impl From<&nalgebra::Isometry3<f64>> for Pose {
    fn from(p: &nalgebra::Isometry3<f64>) -> Pose {
        let t = p.translation.vector;
        let q = p.rotation.quaternion();
        Pose {
            position: Point {
                x: t.x,
                y: t.y,
                z: t.z,
            },
            orientation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
    }
}

impl From<&nalgebra::Isometry3<f64>> for Transform {
    fn from(p: &nalgebra::Isometry3<f64>) -> Transform {
        let q = Pose::from(p);
        Transform {
            translation: Vector3 {
                x: q.position.x,
                y: q.position.y,
                z: q.position.z,
            },
            rotation: q.orientation,
        }
    }
}

impl Pose {
    /// The isometry; `None` for a non-finite pose or a quaternion far from unit norm (> 1 %).
    pub fn to_isometry(&self) -> Option<nalgebra::Isometry3<f64>> {
        let o = &self.orientation;
        let p = &self.position;
        let all = [p.x, p.y, p.z, o.x, o.y, o.z, o.w];
        if all.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let q = nalgebra::Quaternion::new(o.w, o.x, o.y, o.z);
        if (q.norm() - 1.0).abs() > 0.01 {
            return None;
        }
        Some(nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(p.x, p.y, p.z),
            nalgebra::UnitQuaternion::from_quaternion(q),
        ))
    }
}

impl From<nalgebra::Vector3<f64>> for Vector3 {
    fn from(v: nalgebra::Vector3<f64>) -> Vector3 {
        Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl From<Vector3> for nalgebra::Vector3<f64> {
    fn from(v: Vector3) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(v.x, v.y, v.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn string_encodes_as_ros_does() {
        // "hi": header, length 3 (with NUL), 'h' 'i' NUL.
        let b = encode(&StringMsg { data: "hi".into() });
        assert_eq!(b, [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
    }

    #[test]
    fn joint_state_aligns_doubles_to_eight() {
        let m = JointState {
            header: Header::at(1.5, ""),
            name: vec!["a".into()],
            position: vec![2.0],
            velocity: vec![],
            effort: vec![],
        };
        let b = encode(&m);
        // stamp 8, frame_id len 4 + NUL 1 (pad 3), names: 4 + (4 + 2) (pad 2), position len 4
        // at body offset 28, then pad to 32 and the double.
        let body = &b[4..];
        assert_eq!(&body[0..8], &[1, 0, 0, 0, 0x00, 0x65, 0xcd, 0x1d]);
        assert_eq!(&body[28..32], &[1, 0, 0, 0]);
        assert_eq!(&body[32..40], &2.0f64.to_le_bytes());
        let back: JointState = decode(&b).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn round_trips_and_rejects_garbage() {
        let m = MarkerArray {
            markers: vec![Marker {
                header: Header::at(0.25, "base"),
                ns: "hsmm".into(),
                id: 3,
                kind: Marker::SPHERE,
                scale: Vector3 {
                    x: 0.1,
                    y: 0.2,
                    z: 0.3,
                },
                ..Marker::default()
            }],
        };
        let b = encode(&m);
        assert_eq!(decode::<MarkerArray>(&b).unwrap(), m);
        assert!(matches!(
            decode::<MarkerArray>(&b[..2]),
            Err(MsgError::Short(2))
        ));
        assert!(decode::<MarkerArray>(&b[..b.len() - 5]).is_err());
        assert!(matches!(
            decode::<StringMsg>(&[7, 7, 0, 0]),
            Err(MsgError::Encapsulation(7, 7))
        ));
    }

    #[test]
    fn definitions_name_their_dependencies() {
        let d = TFMessage::definition();
        assert!(d.starts_with("geometry_msgs/TransformStamped[] transforms\n"));
        for dep in [
            "MSG: geometry_msgs/TransformStamped",
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
        ] {
            assert!(d.contains(dep), "{dep} missing in\n{d}");
        }
        assert_eq!(Time::from_secs(2.000_000_001_4).nanos(), 2_000_000_001);
    }
}
