//! The ROS 2 message types a log uses: their names and their `ros2msg` definitions, the text
//! rosbag2 stores in each MCAP schema record (the type's fields, then every nested type after a
//! line of 80 `=` and `MSG: package/Name`), as `ros2 bag record` and the rosbags package write it.

/// `sensor_msgs/msg/Image`.
pub const IMAGE: &str = "sensor_msgs/msg/Image";
/// `sensor_msgs/msg/CompressedImage` (image_transport's compressed and compressedDepth topics).
pub const COMPRESSED_IMAGE: &str = "sensor_msgs/msg/CompressedImage";
/// `sensor_msgs/msg/CameraInfo`.
pub const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";
/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
/// `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
/// `sensor_msgs/msg/PointCloud2` (the exported map).
pub const POINT_CLOUD2: &str = "sensor_msgs/msg/PointCloud2";
/// `geometry_msgs/msg/PoseArray` (fused frames' and planned views' camera poses).
pub const POSE_ARRAY: &str = "geometry_msgs/msg/PoseArray";
/// `trajectory_msgs/msg/JointTrajectory` (planned views as a joint trajectory).
pub const JOINT_TRAJECTORY: &str = "trajectory_msgs/msg/JointTrajectory";

const SEP: &str =
    "================================================================================\n";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

/// The `ros2msg` definition text of `type_name` (one of the constants above).
pub fn definition(type_name: &str) -> Option<String> {
    let head_time = format!("{SEP}{HEADER}{SEP}{TIME}");
    Some(match type_name {
        IMAGE => format!(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n\
             uint8 is_bigendian\nuint32 step\nuint8[] data\n{head_time}"
        ),
        COMPRESSED_IMAGE => {
            format!("std_msgs/Header header\nstring format\nuint8[] data\n{head_time}")
        }
        CAMERA_INFO => format!(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n\
             float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n\
             uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n{head_time}{SEP}\
             MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\n\
             uint32 width\nbool do_rectify\n"
        ),
        JOINT_STATE => format!(
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n\
             float64[] effort\n{head_time}"
        ),
        TF_MESSAGE => format!(
            "geometry_msgs/TransformStamped[] transforms\n{SEP}MSG: geometry_msgs/TransformStamped\n\
             std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n\
             {head_time}{SEP}MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\n\
             geometry_msgs/Quaternion rotation\n{SEP}MSG: geometry_msgs/Vector3\nfloat64 x\n\
             float64 y\nfloat64 z\n{SEP}MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\n\
             float64 z\nfloat64 w\n"
        ),
        POINT_CLOUD2 => format!(
            "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\n\
             bool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n\
             {head_time}{SEP}MSG: sensor_msgs/PointField\nuint8 INT8=1\nuint8 UINT8=2\n\
             uint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\nuint8 UINT32=6\nuint8 FLOAT32=7\n\
             uint8 FLOAT64=8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n"
        ),
        POSE_ARRAY => format!(
            "std_msgs/Header header\ngeometry_msgs/Pose[] poses\n{head_time}{SEP}\
             MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\n\
             geometry_msgs/Quaternion orientation\n{SEP}MSG: geometry_msgs/Point\nfloat64 x\n\
             float64 y\nfloat64 z\n{SEP}MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\n\
             float64 z\nfloat64 w\n"
        ),
        JOINT_TRAJECTORY => format!(
            "std_msgs/Header header\nstring[] joint_names\n\
             trajectory_msgs/JointTrajectoryPoint[] points\n{head_time}{SEP}\
             MSG: trajectory_msgs/JointTrajectoryPoint\nfloat64[] positions\n\
             float64[] velocities\nfloat64[] accelerations\nfloat64[] effort\n\
             builtin_interfaces/Duration time_from_start\n{SEP}MSG: builtin_interfaces/Duration\n\
             int32 sec\nuint32 nanosec\n"
        ),
        _ => return None,
    })
}

/// Whether a schema name denotes `type_name`, in ROS 2 (`pkg/msg/Name`) or ROS 1 style (`pkg/Name`).
pub fn same_type(schema_name: &str, type_name: &str) -> bool {
    schema_name == type_name || schema_name == type_name.replacen("/msg/", "/", 1)
}
