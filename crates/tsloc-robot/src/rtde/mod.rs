//! Universal Robots RTDE (Real-Time Data Exchange, TCP 30004), protocol version 2.

pub mod frame;
pub mod messages;
pub mod values;

pub use frame::{FrameError, MessageType, frame_len, split_frame};
pub use messages::{
    MAX_NAMES, Reply, decode_reply, get_urcontrol_version, input_data, pause,
    request_protocol_version, setup_inputs, setup_outputs, start,
};
pub use values::{RtdeValue, VarType, read_values};
