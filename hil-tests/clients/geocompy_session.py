"""A GeoCOM session by GeoComPy (a public client real users run against real instruments)
against tsloc's virtual station: identify, read the angles, turn the telescope, be refused a
search with the ATR off, switch it on, search, fine-adjust and measure, lock onto the prism and release it, with or without the CRC field. Exits non-zero, naming the step, when
the station answers anything a real instrument would not.

Usage: python geocompy_session.py PTY [--checksum]
"""
import math
import sys

from geocompy import open_serial
from geocompy.geo import GeoCom


def main() -> int:
    port = sys.argv[1]
    checksum = "--checksum" in sys.argv[2:]
    with open_serial(port, speed=19200, timeout=10) as conn:
        gc = GeoCom(conn, checksum=checksum)
        checks = []

        def step(name, response, want_params=True):
            ok = response.error.name == "OK" and (response.params is not None or not want_params)
            checks.append((name, ok, str(response)))
            return response.params

        name = step("CSV_GetInstrumentName", gc.csv.get_instrument_name())
        step("CSV_GetDeviceConfig", gc.csv.get_instrument_configuration())
        step("COM_GetDoublePrecision", gc.com.get_double_precision())
        hz, v = step("TMC_GetAngle5", gc.tmc.get_angle())
        # The telescope starts on the robot's prism: turn 2 degrees off it, search back.
        off = math.radians(2.0)
        step("AUT_MakePositioning", gc.aut.turn_to(float(hz) + off, float(v)), False)
        # An instrument starts in the mode its last user left; with ATR off, no search.
        refused = gc.aut.search(math.radians(5.0), math.radians(5.0))
        checks.append(("AUT_Search with ATR off is refused", refused.error.name == "AUT_NOT_ENABLED", str(refused)))
        step("AUS_SetUserAtrState on", gc.aus.switch_user_atr(True), False)
        atr_mode = step("AUS_GetUserAtrState", gc.aus.get_user_atr_state())
        checks.append(("ATR mode read back on", atr_mode is True, str(atr_mode)))
        step("AUT_Search", gc.aut.search(math.radians(5.0), math.radians(5.0)), False)
        step("AUT_FineAdjust", gc.aut.fine_adjust(math.radians(1.0), math.radians(1.0)), False)
        step("TMC_DoMeasure", gc.tmc.do_measurement(), False)
        full = step("TMC_GetFullMeas", gc.tmc.get_complete_measurement())
        simple = step("TMC_GetSimpleMea", gc.tmc.get_simple_measurement())
        # LOCK: refused while the LOCK mode is off, then on, fine-adjusted, locked in; off again.
        refused = gc.aut.lock_in()
        checks.append(("AUT_LockIn with LOCK off is refused", refused.error.name != "OK", str(refused)))
        step("AUS_SetUserLockState on", gc.aus.switch_user_lock(True), False)
        lock_mode = step("AUS_GetUserLockState", gc.aus.get_user_lock_state())
        step("AUT_FineAdjust before the lock", gc.aut.fine_adjust(math.radians(1.0), math.radians(1.0)), False)
        step("AUT_LockIn", gc.aut.lock_in(), False)
        locked = step("MOT_ReadLockStatus", gc.mot.get_lockon_status())
        step("TMC_DoMeasure while locked", gc.tmc.do_measurement(), False)
        step("AUS_SetUserLockState off", gc.aus.switch_user_lock(False), False)
        unlocked = step("MOT_ReadLockStatus after", gc.mot.get_lockon_status())
        checks.append(("LOCK mode read back on", lock_mode is True, str(lock_mode)))
        checks.append(("locked in", getattr(locked, "name", None) == "LOCK", str(locked)))
        checks.append(("locked out after", getattr(unlocked, "name", None) == "NONE", str(unlocked)))
        for n, ok, text in checks:
            print(("ok   " if ok else "FAIL ") + n + ": " + text)
        if not all(ok for _, ok, _ in checks):
            return 1
        sd_full, sd_simple = full[6], simple[2]
        print(f"instrument {name!r}, slope distance {sd_full:.4f} m (full) {sd_simple:.4f} m (simple)")
        if not (sd_full > 0.5 and abs(sd_full - sd_simple) < 1e-6):
            print("FAIL distances")
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
