//! ROS 2 inspection logs: rosbag2 files in MCAP storage (one file or a bag folder, [`bag`]) with CDR-encoded `sensor_msgs` images,
//! camera info and joint states and `tf2_msgs` transforms — read in two streaming passes (an index
//! of stamps and small messages, then the images of the synchronised frames), synchronised into
//! RGB-D frames with interpolated joint positions ([`sync`]), and written by the simulator
//! ([`writer`]). Colour and depth may be raw `sensor_msgs/msg/Image` or image_transport's
//! compressed topics ([`transport`]: JPEG/PNG colour, [`compressed`]; compressedDepth PNG/RVL
//! depth, [`compressed_depth`], [`rvl`]). A recording that was not closed (killed, power lost) is an error
//! unless its complete messages are asked for ([`truncation`]). One file per message type. Stamps are nanoseconds; images become the crate's
//! [`crate::frame`] types (depth in metres).
//!
//! ```no_run
//! use surfmap::log::{InspectionLog, SyncOptions, Topics};
//! let log = InspectionLog::open("run.mcap".as_ref(), &Topics::default())?;
//! let plan = log.synchronise(&SyncOptions::default())?;
//! println!("{} frames, {} dropped", plan.frames.len(), plan.dropped.len());
//! for frame in log.frames(&plan)? {
//!     let frame = frame?; // SyncedFrame { stamp_ns, frame, joints, .. }
//!     # let _ = frame;
//! }
//! # Ok::<(), surfmap::Error>(())
//! ```

pub mod bag;
pub mod camera_info;
pub mod cdr;
pub mod compressed;
pub mod compressed_depth;
pub mod frames;
pub mod growing;
pub mod header;
pub mod image;
pub mod joint_state;
pub mod joint_trajectory;
pub mod point_cloud;
pub mod pose_array;
pub mod reader;
pub mod rvl;
pub mod schema;
pub mod sync;
pub mod tf;
pub mod topics;
pub mod transport;
pub mod truncation;
pub mod writer;

pub use frames::{read_frames, SyncedFrame, SyncedFrames};
pub use growing::{GrowingLog, ReadCount};
pub use image::ColorEncoding;
pub use reader::{InspectionLog, TopicStats};
pub use sync::{DropReason, DroppedImage, PlannedFrame, SyncOptions, SyncPlan, SyncReport};
pub use topics::Topics;
pub use transport::{ImageSource, ImageTransport, TopicFallback};
pub use truncation::{TruncatedLog, Truncation};
pub use writer::{ChunkCompression, DepthEncoding, LogWriter};
