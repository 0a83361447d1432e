//! Universal Robots RTDE (Real-Time Data Exchange, TCP 30004), protocol version 2.
//!
//! [`messages`] is the client's side (requests written, replies read); [`server`] the
//! controller's side (requests read, replies and data written).

pub mod frame;
pub mod messages;
pub mod server;
pub mod values;

pub use frame::{FrameError, MessageType, frame_len, split_frame};
pub use messages::{
    MAX_NAMES, Reply, decode_reply, get_urcontrol_version, input_data, pause,
    request_protocol_version, setup_inputs, setup_outputs, start,
};
pub use server::{
    Request, decode_request, write_control_reply, write_data_package, write_protocol_version_reply,
    write_setup_reply, write_text_message, write_urcontrol_version_reply,
};
pub use values::{RtdeValue, VarType, read_values};
