//! GeoCOM return codes a localisation driver must understand, with what each means for the
//! data that comes with it. Cross-checked in the reference (§2.10) against several tables;
//! 1382 vs 1392 for TMC_INC_ERROR is unresolved there, so both are named.

pub use crate::station::Quality;

/// How a caller should treat a return code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Severity {
    /// Success.
    Ok,
    /// A warning whose parameters are still data of this quality.
    Data(Quality),
    /// A transient failure worth retrying.
    Retry,
    /// The call failed; parameters carry no data.
    Error,
}

/// One named code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CodeInfo {
    /// The numeric code.
    pub code: u16,
    /// Its Leica name.
    pub name: &'static str,
    /// How to treat it.
    pub severity: Severity,
}

const fn c(code: u16, name: &'static str, severity: Severity) -> CodeInfo {
    CodeInfo {
        code,
        name,
        severity,
    }
}

use Quality::*;
use Severity::{Data, Error as E, Ok as OK, Retry};

/// AUT_NOT_ENABLED: an ATR call (AUT_FineAdjust, AUT_Search, AUT_LockIn) while the ATR mode is
/// off (GeoComPy `geo/aut.py`).
pub const AUT_NOT_ENABLED: u16 = 8714;

/// The codes tsloc maps, sorted by number.
pub const CODES: &[CodeInfo] = &[
    c(0, "GRC_OK", OK),
    c(1, "GRC_UNDEFINED", E),
    c(2, "GRC_IVPARAM", E),
    c(3, "GRC_IVRESULT", E),
    c(4, "GRC_FATAL", E),
    c(5, "GRC_NOT_IMPL", E),
    c(6, "GRC_TIME_OUT", E),
    c(7, "GRC_SET_INCOMPL", E),
    c(8, "GRC_ABORT", E),
    c(12, "GRC_SHUT_DOWN", E),
    c(13, "GRC_SYSBUSY", Retry),
    c(14, "GRC_HWFAILURE", E),
    c(16, "GRC_LOW_POWER", E),
    c(22, "GRC_INSTRUMENT_TILT", E),
    c(26, "GRC_NOTOK", E),
    c(27, "GRC_NA", E),
    c(512, "ATA_NOT_READY", E),
    c(514, "ATA_SEVERAL_TARGETS", E),
    c(517, "ATA_NO_TARGETS", E),
    c(518, "ATA_NOT_ACCURAT", E),
    c(524, "ATA_STRANGE_LIGHT", E),
    c(538, "ATA_PS_NOT_READY", E),
    c(770, "EDM_NOSIGNAL", E),
    c(775, "EDM_TIMEOUT", E),
    c(776, "EDM_FLUKT_ERR", Retry),
    c(786, "EDM_BUSY", Retry),
    c(818, "EDM_DISTRANGE_ERR", E),
    c(823, "EDM_MULTRG_ERR", E),
    c(1283, "TMC_NO_FULL_CORRECTION", Data(NotFullyCorrected)),
    c(1284, "TMC_ACCURACY_GUARANTEE", Data(AccuracyNotGuaranteed)),
    c(1285, "TMC_ANGLE_OK", Data(AnglesOnly)),
    c(1288, "TMC_ANGLE_NOT_FULL_CORR", Data(AnglesOnly)),
    c(1289, "TMC_ANGLE_NO_ACC_GUARANTY", Data(AnglesOnly)),
    c(1290, "TMC_ANGLE_ERROR", E),
    c(1291, "TMC_DIST_PPM", E),
    c(1292, "TMC_DIST_ERROR", E),
    c(1293, "TMC_BUSY", Retry),
    c(1294, "TMC_SIGNAL_ERROR", E),
    c(1380, "TMC_OLD_PLANE", E),
    c(1381, "TMC_NO_PLANE", E),
    c(1382, "TMC_INC_ERROR", E),
    c(1383, "TMC_INCLINE_ACC", E),
    c(1392, "TMC_INC_ERROR (alternative number)", E),
    c(1792, "MOT_UNREADY", E),
    c(1793, "MOT_BUSY", Retry),
    c(1799, "MOT_NOT_LOCK", E),
    c(1806, "MOT_TIMEOUT", E),
    c(3072, "COM_ERO", E),
    c(3073, "COM_CANT_ENCODE", E),
    c(3074, "COM_CANT_DECODE", E),
    c(3077, "COM_TIMEDOUT", Retry),
    c(3078, "COM_WRONG_FORMAT", E),
    c(3080, "COM_CANT_DECODE_REQ", E),
    c(3081, "COM_PROC_UNAVAIL", E),
    c(3093, "COM_TR_ID_MISMATCH", Retry),
    c(3094, "COM_NOT_GEOCOM", E),
    c(3101, "COM_SRVR_RX_CHECKSUM_ERROR", Retry),
    c(3102, "COM_CLNT_RX_CHECKSUM_ERROR", Retry),
    c(3107, "COM_CONS_REQ", Retry),
    c(3108, "COM_SRVR_IS_SLEEPING", E),
    c(3109, "COM_SRVR_IS_OFF", E),
    c(3110, "COM_NO_CHECKSUM", E),
    c(8704, "AUT_TIMEOUT", E),
    c(8705, "AUT_DETENT_ERROR", E),
    c(8706, "AUT_ANGLE_ERROR", E),
    c(8707, "AUT_MOTOR_ERROR", E),
    c(8708, "AUT_INCACC", E),
    c(8709, "AUT_DEV_ERROR", E),
    c(8710, "AUT_NO_TARGET", E),
    c(8711, "AUT_MULTIPLE_TARGETS", E),
    c(8712, "AUT_BAD_ENVIRONMENT", E),
    c(8713, "AUT_DETECTOR_ERROR", E),
    c(8714, "AUT_NOT_ENABLED", E),
    c(8716, "AUT_ACCURACY", E),
    c(8717, "AUT_DIST_STARTED", E),
    c(8720, "AUT_NO_WORKING_AREA", E),
    c(8721, "AUT_ARRAY_FULL", E),
    c(8722, "AUT_NO_DATA", E),
    c(8724, "AUT_OUT_OF_SYNC", E),
    c(8725, "AUT_NO_LOCK", E),
    c(9217, "BAP_CHANGE_ALL_TO_DIST", E),
];

/// The named entry for `code`, if tsloc knows it.
pub fn lookup(code: u16) -> Option<&'static CodeInfo> {
    CODES
        .binary_search_by_key(&code, |c| c.code)
        .ok()
        .and_then(|i| CODES.get(i))
}

/// The quality of the data that came with `code`: a data warning's, otherwise full.
pub fn quality_of(code: u16) -> Quality {
    match severity(code) {
        Severity::Data(q) => q,
        _ => Quality::Full,
    }
}

/// How to treat `code`; unknown codes are errors.
pub fn severity(code: u16) -> Severity {
    lookup(code).map_or(Severity::Error, |c| c.severity)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_sorted_and_unique() {
        assert!(CODES.windows(2).all(|w| w[0].code < w[1].code));
    }

    #[test]
    fn warnings_carry_data_with_their_quality() {
        assert_eq!(severity(0), Severity::Ok);
        assert_eq!(severity(1283), Severity::Data(Quality::NotFullyCorrected));
        assert_eq!(
            severity(1284),
            Severity::Data(Quality::AccuracyNotGuaranteed)
        );
        for angles_only in [1285, 1288, 1289] {
            assert_eq!(severity(angles_only), Severity::Data(Quality::AnglesOnly));
        }
        assert_eq!(severity(1292), Severity::Error);
        assert_eq!(severity(8710), Severity::Error);
        assert_eq!(lookup(8710).map(|c| c.name), Some("AUT_NO_TARGET"));
        assert_eq!(lookup(13).map(|c| c.name), Some("GRC_SYSBUSY"));
        assert_eq!(severity(60000), Severity::Error);
        assert_eq!(lookup(60000), None);
    }
}
