//! The simulated controller's RTDE server: version negotiation (protocol 1 until a client has
//! 2 accepted, as on a controller: a setup in protocol 2's form sent without it is read as
//! protocol 1's and names nothing known), the controller version, output and input recipes with
//! the standard names and types, start/pause, and data packages at the requested frequency, up
//! to the controller's rate (125 Hz before 5.0, 500 Hz on e-Series).

use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use tsloc_robot::rtde::{
    FrameError, Request, RtdeValue, decode_request, write_control_reply, write_data_package,
    write_protocol_version_reply, write_setup_reply, write_urcontrol_version_reply,
};

use crate::ur::arm::UrFault;
use crate::ur::rtde_variables::{input_type, output_type, output_value};
use crate::ur::{Controller, lock};

/// The highest output frequency of a controller of `major` version, Hz: CB3 (before 5.0) runs
/// its control loop at 125 Hz, e-Series at 500 Hz (the UR client library's `rtde_client.h`,
/// `CB3_MAX_FREQUENCY` and `URE_MAX_FREQUENCY`).
pub fn max_frequency(major: u32) -> f64 {
    if major >= 5 { 500.0 } else { 125.0 }
}

/// The output rate of a protocol 1 recipe, which names no frequency: the CB3 control rate.
const PROTOCOL_1_FREQUENCY: f64 = 125.0;

/// The names of a setup request; a trailing comma (ur_rtde sends one) names nothing, as on
/// the controller.
fn name_list(names: &str) -> Vec<String> {
    names
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(Into::into)
        .collect()
}

struct Recipe {
    id: u8,
    names: Vec<String>,
    types: String,
    period: f64,
}

/// The fastest a sped-up controller streams, packages per second of real time.
pub const FASTEST_REAL_RATE_HZ: f64 = 2000.0;

/// Real seconds between packages at `frequency` of controller time, for a controller whose
/// clock runs `speed` times the host's: the requested rate in its own time, as a controller
/// at that speed would stream, but never faster than [`FASTEST_REAL_RATE_HZ`] of real time (a
/// controller at 200× would otherwise send 100 000 packages a second).
fn real_period(frequency: f64, speed: f64) -> f64 {
    let wanted = 1.0 / (frequency * speed.max(1e-9));
    if speed > 1.0 {
        wanted.max(1.0 / FASTEST_REAL_RATE_HZ)
    } else {
        wanted
    }
}

/// Serves one RTDE connection until it closes, the controller shuts down, or a scripted
/// disconnect.
pub(crate) fn serve(mut stream: TcpStream, controller: Controller, connection: u64) {
    // Non-blocking reads and a fine sleep: socket read timeouts round to the kernel tick, too
    // coarse for 500 Hz.
    let _ = stream.set_nonblocking(true);
    let _ = stream.set_nodelay(true);
    let generation = lock(&controller).arm.disconnect_generation;
    let mut buf = Vec::new();
    let mut out = vec![0u8; 65536];
    // A controller speaks protocol 1 until a client asks for 2.
    let mut protocol = 1u16;
    let mut outputs: Option<Recipe> = None;
    let mut next_recipe = 1u8;
    let mut streaming = false;
    let mut next_send = 0.0;
    let mut sent = 0u64;
    'conn: loop {
        let mut chunk = [0u8; 4096];
        match stream.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                let wait = if streaming {
                    (next_send - lock(&controller).host_now()).clamp(0.0, 0.001)
                } else {
                    0.001
                };
                std::thread::sleep(Duration::from_secs_f64(wait));
            }
            Err(_) => break,
        }
        loop {
            let (request, used) = match decode_request(&buf, protocol) {
                Ok((r, rest)) => (to_owned(&r), buf.len() - rest.len()),
                Err(FrameError::Incomplete { .. }) => break,
                Err(_) => break 'conn,
            };
            buf.drain(..used);
            let n = match request {
                Owned::ProtocolVersion(v) => {
                    let ok = matches!(v, 1 | 2);
                    if ok {
                        protocol = v;
                    }
                    write_protocol_version_reply(ok, &mut out)
                }
                Owned::UrControlVersion => {
                    write_urcontrol_version_reply(lock(&controller).version, &mut out)
                }
                Owned::SetupOutputs(frequency, names) => {
                    let f = frequency.unwrap_or(PROTOCOL_1_FREQUENCY);
                    let max = max_frequency(lock(&controller).version[0]);
                    let list = name_list(&names);
                    let types: Vec<&str> = list
                        .iter()
                        .map(|n| output_type(n).unwrap_or("NOT_FOUND"))
                        .collect();
                    let ok = !types.contains(&"NOT_FOUND") && f > 0.0 && f <= max;
                    let id = if ok { next_recipe } else { 0 };
                    let types = types.join(",");
                    if ok {
                        next_recipe = next_recipe.wrapping_add(1).max(1);
                        outputs = Some(Recipe {
                            id,
                            names: list,
                            types: types.clone(),
                            period: real_period(f, lock(&controller).controller_time(1.0)),
                        });
                    }
                    write_setup_reply(true, id, &types, &mut out)
                }
                Owned::SetupInputs(names) => {
                    let mut c = lock(&controller);
                    let forced = c.arm.fault() == Some(UrFault::RtdeInUse);
                    let list = name_list(&names);
                    let types: Vec<&str> = list
                        .iter()
                        .map(|n| match input_type(n) {
                            None => "NOT_FOUND",
                            Some(_) if forced => "IN_USE",
                            Some(_) if c.inputs.get(n).is_some_and(|o| *o != connection) => {
                                "IN_USE"
                            }
                            Some(t) => t,
                        })
                        .collect();
                    let ok = types.iter().all(|t| !matches!(*t, "NOT_FOUND" | "IN_USE"));
                    let id = if ok { next_recipe } else { 0 };
                    if ok {
                        next_recipe = next_recipe.wrapping_add(1).max(1);
                        for n in list {
                            c.inputs.insert(n, connection);
                        }
                    }
                    write_setup_reply(false, id, &types.join(","), &mut out)
                }
                Owned::Start => {
                    streaming = outputs.is_some();
                    next_send = lock(&controller).host_now();
                    write_control_reply(true, streaming, &mut out)
                }
                Owned::Pause => {
                    streaming = false;
                    write_control_reply(false, true, &mut out)
                }
                Owned::Ignored => continue,
            };
            match n {
                Ok(n) if write_all(&mut stream, &out[..n]) => {}
                _ => break 'conn,
            }
        }
        let mut c = lock(&controller);
        if c.shutdown || c.arm.disconnect_generation != generation {
            break;
        }
        let Some(recipe) = outputs.as_ref().filter(|_| streaming) else {
            continue;
        };
        let now = c.host_now();
        if now < next_send {
            continue;
        }
        // Samples belong to their slot of the requested rate; a busy controller sends only
        // the newest package and skips the periods it missed.
        let mut slot = next_send;
        while next_send <= now {
            slot = next_send;
            next_send += recipe.period;
        }
        sent += 1;
        let drop_this = matches!(c.arm.fault(), Some(UrFault::DropDataPackages { one_in }) if one_in > 0 && sent.is_multiple_of(u64::from(one_in)));
        let at = c.controller_time(slot);
        let sample = c.arm.sample(at);
        drop(c);
        if drop_this {
            continue;
        }
        let values: Vec<RtdeValue> = recipe
            .names
            .iter()
            .map(|n| output_value(n, &sample))
            .collect();
        match write_data_package(recipe.id, &recipe.types, &values, &mut out) {
            Ok(n) if write_all(&mut stream, &out[..n]) => {}
            _ => break,
        }
    }
    lock(&controller)
        .inputs
        .retain(|_, owner| *owner != connection);
    let _ = stream.shutdown(std::net::Shutdown::Both);
}

/// Writes all of `bytes` to a non-blocking stream, waiting while its buffer is full; false once
/// the connection is gone.
pub(crate) fn write_all(stream: &mut TcpStream, mut bytes: &[u8]) -> bool {
    while !bytes.is_empty() {
        match stream.write(bytes) {
            Ok(0) => return false,
            Ok(n) => bytes = &bytes[n..],
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_micros(200));
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(_) => return false,
        }
    }
    true
}

enum Owned {
    ProtocolVersion(u16),
    UrControlVersion,
    SetupOutputs(Option<f64>, String),
    SetupInputs(String),
    Start,
    Pause,
    Ignored,
}

fn to_owned(r: &Request<'_>) -> Owned {
    match *r {
        Request::ProtocolVersion { version } => Owned::ProtocolVersion(version),
        Request::UrControlVersion => Owned::UrControlVersion,
        Request::SetupOutputs { frequency, names } => Owned::SetupOutputs(frequency, names.into()),
        Request::SetupInputs { names } => Owned::SetupInputs(names.into()),
        Request::Start => Owned::Start,
        Request::Pause => Owned::Pause,
        Request::InputData { .. } | Request::Text { .. } => Owned::Ignored,
    }
}
