//! A minimal GeoCOM instrument for tests and the simulator: it answers requests from the
//! server side of the codec with a fixed identity and a fixed measurement.

use tsloc_station::geocom::parse_request;

/// The answers the device gives.
#[derive(Debug, Clone, PartialEq)]
pub struct GeoComDevice {
    /// CSV_GetInstrumentName (written with GeoCOM string escapes).
    pub name: String,
    /// CSV_GetInstrumentNo.
    pub serial: i64,
    /// CSV_GetDeviceConfig: device class and capability bitmask.
    pub device_config: (i64, i64),
    /// TMC_GetSimpleMea: Hz, V (radians), slope distance (metres).
    pub measurement: (f64, f64, f64),
    /// TMC_GetFullMeas: the instrument's time stamp of the distance, milliseconds.
    pub distance_time_ms: i64,
    /// RPCs the device never answers (to provoke timeouts).
    pub silent: Vec<u16>,
}

impl Default for GeoComDevice {
    fn default() -> Self {
        Self {
            name: "TS16 1\" R500".into(),
            serial: 1_234_567,
            device_config: (600, 0x0C0C),
            measurement: (1.25, 1.5, 10.3),
            distance_time_ms: 81_234_567,
            silent: vec![9999],
        }
    }
}

impl GeoComDevice {
    /// The reply line (with CR LF) to one request line, or `None` for no answer.
    pub fn answer(&self, line: &[u8]) -> Option<String> {
        let req = parse_request(line).ok()?;
        if self.silent.contains(&req.rpc) {
            return None;
        }
        let escaped = self.name.replace('\\', "\\\\").replace('"', "\\\"");
        let (hz, v, sd) = self.measurement;
        let body = match req.rpc {
            5004 => format!("0,\"{escaped}\""),
            5003 => format!("0,{}", self.serial),
            110 => "0,1,50,0".into(),
            5034 => "0,7,20,1".into(),
            5035 => format!("0,{},{}", self.device_config.0, self.device_config.1),
            // COM_GetDoublePrecision.
            108 => "0,15".into(),
            2108 => format!("0,{hz:.10},{v:.10},{sd:.4}"),
            // Hz, V, angle accuracy, cross and length inclination, their accuracy, distance, time.
            2167 => format!(
                "0,{hz:.10},{v:.10},0.0000048,0.0000012,-0.0000007,0.0000048,{sd:.4},{}",
                self.distance_time_ms
            ),
            _ => "0".into(),
        };
        Some(format!(
            "%R1P,0,{}:{body}\r\n",
            req.transaction.unwrap_or(0)
        ))
    }
}
