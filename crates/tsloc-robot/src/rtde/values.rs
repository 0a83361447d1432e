//! RTDE variable types and reading a data package's values by its recipe's types.

use crate::rtde::frame::FrameError;

/// An RTDE variable type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum VarType {
    /// `BOOL`.
    Bool,
    /// `UINT8`.
    Uint8,
    /// `UINT32`.
    Uint32,
    /// `UINT64`.
    Uint64,
    /// `INT32`.
    Int32,
    /// `DOUBLE`.
    Double,
    /// `VECTOR3D`.
    Vector3d,
    /// `VECTOR6D`.
    Vector6d,
    /// `VECTOR6INT32`.
    Vector6Int32,
    /// `VECTOR6UINT32`.
    Vector6Uint32,
}

impl VarType {
    /// The type for its RTDE name (`None` for `NOT_FOUND`, `IN_USE` or anything else).
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "BOOL" => VarType::Bool,
            "UINT8" => VarType::Uint8,
            "UINT32" => VarType::Uint32,
            "UINT64" => VarType::Uint64,
            "INT32" => VarType::Int32,
            "DOUBLE" => VarType::Double,
            "VECTOR3D" => VarType::Vector3d,
            "VECTOR6D" => VarType::Vector6d,
            "VECTOR6INT32" => VarType::Vector6Int32,
            "VECTOR6UINT32" => VarType::Vector6Uint32,
            _ => return None,
        })
    }

    /// Bytes on the wire.
    pub const fn size(self) -> usize {
        match self {
            VarType::Bool | VarType::Uint8 => 1,
            VarType::Uint32 | VarType::Int32 => 4,
            VarType::Uint64 | VarType::Double => 8,
            VarType::Vector3d => 24,
            VarType::Vector6d => 48,
            VarType::Vector6Int32 | VarType::Vector6Uint32 => 24,
        }
    }
}

/// One decoded value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RtdeValue {
    /// `BOOL`.
    Bool(bool),
    /// `UINT8`, `UINT32`, `UINT64`.
    Unsigned(u64),
    /// `INT32`.
    Int(i32),
    /// `DOUBLE`.
    Double(f64),
    /// `VECTOR3D`.
    Vector3([f64; 3]),
    /// `VECTOR6D`.
    Vector6([f64; 6]),
    /// `VECTOR6INT32`.
    Int6([i32; 6]),
    /// `VECTOR6UINT32`.
    Uint6([u32; 6]),
}

fn be<const N: usize>(b: &[u8]) -> [u8; N] {
    let mut a = [0u8; N];
    for (d, s) in a.iter_mut().zip(b) {
        *d = *s;
    }
    a
}

fn decode_one(t: VarType, b: &[u8]) -> RtdeValue {
    let f = |i: usize| f64::from_be_bytes(be(b.get(i * 8..).unwrap_or(&[])));
    let i32_at = |i: usize| i32::from_be_bytes(be(b.get(i * 4..).unwrap_or(&[])));
    let u32_at = |i: usize| u32::from_be_bytes(be(b.get(i * 4..).unwrap_or(&[])));
    match t {
        VarType::Bool => RtdeValue::Bool(b.first().is_some_and(|x| *x != 0)),
        VarType::Uint8 => RtdeValue::Unsigned(u64::from(b.first().copied().unwrap_or(0))),
        VarType::Uint32 => RtdeValue::Unsigned(u64::from(u32_at(0))),
        VarType::Uint64 => RtdeValue::Unsigned(u64::from_be_bytes(be(b))),
        VarType::Int32 => RtdeValue::Int(i32_at(0)),
        VarType::Double => RtdeValue::Double(f(0)),
        VarType::Vector3d => RtdeValue::Vector3([f(0), f(1), f(2)]),
        VarType::Vector6d => RtdeValue::Vector6([f(0), f(1), f(2), f(3), f(4), f(5)]),
        VarType::Vector6Int32 => RtdeValue::Int6([0, 1, 2, 3, 4, 5].map(i32_at)),
        VarType::Vector6Uint32 => RtdeValue::Uint6([0, 1, 2, 3, 4, 5].map(u32_at)),
    }
}

/// Reads the values of a data package whose recipe has the comma-separated `types`; calls
/// `sink(index, value)` for each. The payload must hold exactly the recipe's bytes; errors give
/// the byte offset within the values (a type that is not a data type is an error at 0).
pub fn read_values(
    types: &str,
    values: &[u8],
    mut sink: impl FnMut(usize, RtdeValue),
) -> Result<(), FrameError> {
    let mut at = 0usize;
    for (index, name) in types.split(',').enumerate() {
        let t = VarType::from_name(name.trim()).ok_or(FrameError::BadPayload { offset: 0 })?;
        let bytes = values
            .get(at..at + t.size())
            .ok_or(FrameError::BadPayload { offset: at })?;
        sink(index, decode_one(t, bytes));
        at += t.size();
    }
    if at == values.len() {
        Ok(())
    } else {
        Err(FrameError::BadPayload { offset: at })
    }
}
