//! The GeoCOM RPCs a localisation and tracking workflow needs, with the instrument generations
//! that support each (reference §2.12–2.13, from GeoComPy's version tags and DMPACK's
//! per-RPC instrument lists; "all" means TPS1000 on).

/// The Leica instrument generation, which decides which GeoCOM RPCs exist.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Generation {
    /// Leica TPS1000.
    Tps1000,
    /// Leica TPS1100.
    Tps1100,
    /// Leica TPS1200 / TPS1200+.
    Tps1200,
    /// Leica TS30 / TM30.
    Ts30,
    /// Leica Viva TPS, Nova TS50/MS50, and (by device class, unverified) Captivate TS1x.
    Viva,
    /// Leica Captivate (TS16, TS60, MS60); not told apart from Viva by the device class.
    Captivate,
    /// Not identified.
    Unknown,
}

impl Generation {
    /// Leica's name of the family (`TPS1200`, `Viva`, …; empty when unknown).
    pub const fn name(self) -> &'static str {
        match self {
            Generation::Tps1000 => "TPS1000",
            Generation::Tps1100 => "TPS1100",
            Generation::Tps1200 => "TPS1200",
            Generation::Ts30 => "TS30",
            Generation::Viva => "Viva",
            Generation::Captivate => "Captivate",
            Generation::Unknown => "",
        }
    }
}

/// Where an RPC exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Availability {
    /// This generation and every later one.
    Since(Generation),
    /// This generation only.
    Only(Generation),
    /// From the first generation through the second (removed after it).
    Through(Generation, Generation),
}

/// One RPC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RpcInfo {
    /// Its number.
    pub number: u16,
    /// Its Leica name.
    pub name: &'static str,
    /// Where it exists.
    pub availability: Availability,
}

use Availability::{Only, Since, Through};
use Generation::{Tps1000 as G1000, Tps1100 as G1100, Tps1200 as G1200, Viva};

const fn r(number: u16, name: &'static str, availability: Availability) -> RpcInfo {
    RpcInfo {
        number,
        name,
        availability,
    }
}

/// The table, sorted by number.
pub const RPCS: &[RpcInfo] = &[
    r(0, "COM_NullProc", Since(G1000)),
    r(107, "COM_SetDoublePrecision", Since(G1000)),
    r(108, "COM_GetDoublePrecision", Since(G1000)),
    r(109, "COM_SetSendDelay", Since(G1000)),
    r(110, "COM_GetSWVersion", Since(G1000)),
    r(111, "COM_SwitchOnTPS", Since(G1000)),
    r(112, "COM_SwitchOffTPS", Since(G1000)),
    r(1004, "EDM_Laserpointer", Since(G1000)),
    r(1070, "EDM_IsContMeasActive", Since(Viva)),
    r(2003, "TMC_GetAngle1", Since(G1000)),
    r(2006, "TMC_SetInclineSwitch", Since(G1000)),
    r(2007, "TMC_GetInclineSwitch", Since(G1000)),
    r(2008, "TMC_DoMeasure", Since(G1000)),
    r(2009, "TMC_GetStation", Since(G1000)),
    r(2010, "TMC_SetStation", Since(G1000)),
    r(2011, "TMC_GetHeight", Since(G1000)),
    r(2012, "TMC_SetHeight", Since(G1000)),
    r(2019, "TMC_SetHandDist", Since(G1000)),
    r(2020, "TMC_SetEdmMode", Since(G1000)),
    r(2021, "TMC_GetEdmMode", Since(G1000)),
    r(2022, "TMC_GetSignal", Since(G1000)),
    r(2023, "TMC_GetPrismCorr", Since(G1000)),
    r(2024, "TMC_SetPrismCorr", Since(G1000)),
    r(2026, "TMC_GetFace", Since(G1000)),
    r(2028, "TMC_SetAtmCorr", Since(G1000)),
    r(2029, "TMC_GetAtmCorr", Since(G1000)),
    r(2082, "TMC_GetCoordinate", Since(G1000)),
    r(2107, "TMC_GetAngle5", Since(G1000)),
    r(2108, "TMC_GetSimpleMea", Since(G1000)),
    r(2113, "TMC_SetOrientation", Since(G1000)),
    r(2114, "TMC_IfDataAzeCorrError", Since(G1000)),
    r(2115, "TMC_IfDataIncCorrError", Since(G1000)),
    r(2116, "TMC_GetSimpleCoord", Since(G1000)),
    r(2117, "TMC_QuickDist", Since(G1000)),
    r(2126, "TMC_GetSlopeDistCorr", Since(G1100)),
    r(2148, "TMC_SetAtmPpm", Since(G1200)),
    r(2151, "TMC_GetAtmPpm", Since(G1200)),
    r(2167, "TMC_GetFullMeas", Since(G1200)),
    r(5003, "CSV_GetInstrumentNo", Since(G1000)),
    r(5004, "CSV_GetInstrumentName", Since(G1000)),
    r(5008, "CSV_GetDateTime", Since(G1000)),
    r(5011, "CSV_GetIntTemp", Since(G1000)),
    r(5034, "CSV_GetSWVersion", Since(G1000)),
    r(5035, "CSV_GetDeviceConfig", Since(G1000)),
    r(5039, "CSV_CheckPower", Since(G1200)),
    r(5100, "CSV_GetReflectorlessClass", Since(G1200)),
    r(5117, "CSV_GetDateTimeCentiSec", Since(G1200)),
    r(5139, "CSV_CheckProperty", Since(Viva)),
    r(6001, "MOT_StartController", Since(G1000)),
    r(6002, "MOT_StopController", Since(G1000)),
    r(6004, "MOT_SetVelocity", Since(G1000)),
    r(6021, "MOT_ReadLockStatus", Since(G1000)),
    r(9007, "AUT_SetTol", Since(G1000)),
    r(9008, "AUT_ReadTol", Since(G1000)),
    r(9011, "AUT_SetTimeout", Since(G1000)),
    r(9012, "AUT_ReadTimeout", Since(G1000)),
    r(9013, "AUT_LockIn", Since(G1000)),
    r(9018, "AUT_SetATRStatus", Through(G1000, G1100)),
    r(9019, "AUT_GetATRStatus", Through(G1000, G1100)),
    r(9020, "AUT_SetLockStatus", Through(G1000, G1100)),
    r(9021, "AUT_GetLockStatus", Through(G1000, G1100)),
    r(9027, "AUT_MakePositioning", Since(G1000)),
    r(9028, "AUT_ChangeFace", Since(G1000)),
    r(9029, "AUT_Search", Since(G1000)),
    r(9030, "AUT_GetFineAdjustMode", Since(G1000)),
    r(9031, "AUT_SetFineAdjustMode", Since(G1000)),
    r(9037, "AUT_FineAdjust", Since(G1000)),
    r(9040, "AUT_GetUserSpiral", Since(G1100)),
    r(9041, "AUT_SetUserSpiral", Since(G1100)),
    r(9042, "AUT_GetSearchArea", Since(G1100)),
    r(9043, "AUT_SetSearchArea", Since(G1100)),
    r(9047, "AUT_PS_SetRange", Since(G1200)),
    r(9048, "AUT_PS_EnableRange", Since(G1200)),
    r(9051, "AUT_PS_SearchNext", Since(G1200)),
    r(9052, "AUT_PS_SearchWindow", Since(G1200)),
    r(9102, "AUT_GetLockFlyMode", Since(Viva)),
    r(9103, "AUT_SetLockFlyMode", Since(Viva)),
    r(17008, "BAP_SetPrismType", Since(G1100)),
    r(17009, "BAP_GetPrismType", Since(G1100)),
    r(17017, "BAP_MeasDistanceAngle", Since(G1000)),
    r(17018, "BAP_GetMeasPrg", Since(G1000)),
    r(17019, "BAP_SetMeasPrg", Since(G1000)),
    r(17020, "BAP_SearchTarget", Since(G1100)),
    r(17021, "BAP_SetTargetType", Since(G1100)),
    r(17022, "BAP_GetTargetType", Since(G1100)),
    r(17023, "BAP_GetPrismDef", Since(G1100)),
    r(17024, "BAP_SetPrismDef", Only(G1100)),
    r(17030, "BAP_SetPrismType2", Since(G1200)),
    r(17031, "BAP_GetPrismType2", Since(G1200)),
    r(17034, "BAP_GetATRSetting", Since(G1200)),
    r(17035, "BAP_SetATRSetting", Since(G1200)),
    r(17036, "BAP_GetRedATRFov", Since(G1200)),
    r(17037, "BAP_SetRedATRFov", Since(G1200)),
    r(17039, "BAP_GetATRPrecise", Since(Viva)),
    r(17040, "BAP_SetATRPrecise", Since(Viva)),
    r(18005, "AUS_SetUserAtrState", Since(G1100)),
    r(18006, "AUS_GetUserAtrState", Since(G1100)),
    r(18007, "AUS_SetUserLockState", Since(G1100)),
    r(18008, "AUS_GetUserLockState", Since(G1100)),
    r(18009, "AUS_SwitchRcsSearch", Only(G1100)),
    r(18010, "AUS_GetRcsSearchSwitch", Only(G1100)),
];

/// The entry for `number`.
pub fn rpc_info(number: u16) -> Option<&'static RpcInfo> {
    RPCS.binary_search_by_key(&number, |r| r.number)
        .ok()
        .and_then(|i| RPCS.get(i))
}

/// Whether `generation` has RPC `number`: `Some(false)` only when the table says it does not;
/// `None` for an RPC not in the table or an unidentified instrument.
pub fn supports(generation: Generation, number: u16) -> Option<bool> {
    if generation == Generation::Unknown {
        return None;
    }
    // Captivate is a later Viva for the purpose of this table.
    let g = if generation == Generation::Captivate {
        Generation::Viva
    } else {
        generation
    };
    let index = AVAILABILITY
        .binary_search_by_key(&number, |(n, _)| *n)
        .ok()?;
    AVAILABILITY.get(index).map(|(_, a)| match *a {
        Availability::Since(first) => g >= first,
        Availability::Only(only) => g == only,
        Availability::Through(first, last) => g >= first && g <= last,
    })
}

/// The numbers and availabilities of [`RPCS`] without the names, made from it at compile time:
/// what a driver checks before each call, without the names in its flash.
const AVAILABILITY: [(u16, Availability); RPCS.len()] = {
    let mut table = [(0, Availability::Since(Generation::Tps1000)); RPCS.len()];
    let mut i = 0;
    while i < RPCS.len() {
        table[i] = (RPCS[i].number, RPCS[i].availability);
        i += 1;
    }
    table
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_sorted_and_the_generation_splits_hold() {
        assert!(RPCS.windows(2).all(|w| w[0].number < w[1].number));
        assert!(AVAILABILITY.iter().zip(RPCS).all(|(a, r)| a.0 == r.number));
        assert_eq!(supports(Generation::Tps1000, 9020), Some(true));
        assert_eq!(supports(Generation::Tps1200, 9020), Some(false));
        // Deprecated on TPS1100 (from 1.04) but still there; removed from TPS1200 on
        // (GeoComPy: versionremoved GeoCom-TPS1200).
        for n in 9018..=9021 {
            assert_eq!(supports(Generation::Tps1100, n), Some(true), "{n}");
            assert_eq!(supports(Generation::Ts30, n), Some(false), "{n}");
        }
        assert_eq!(supports(Generation::Tps1000, 18007), Some(false));
        assert_eq!(supports(Generation::Tps1100, 18007), Some(true));
        assert_eq!(supports(Generation::Tps1100, 2167), Some(false));
        assert_eq!(supports(Generation::Ts30, 2167), Some(true));
        assert_eq!(supports(Generation::Viva, 18009), Some(false));
        assert_eq!(supports(Generation::Captivate, 5139), Some(true));
        assert_eq!(supports(Generation::Unknown, 9020), None);
        assert_eq!(supports(Generation::Viva, 60000), None);
        assert_eq!(rpc_info(9037).map(|r| r.name), Some("AUT_FineAdjust"));
    }
}
