"""ur_rtde's RTDEReceiveInterface (SDU's ur-rtde, from the Python registry: what many UR users
run against real arms) against tsloc's simulated controller on 127.0.0.1:30004. It subscribes
to its 56 default outputs at 500 Hz; the script checks that it connects, streams, and reads
plausible values. Exits non-zero, naming what failed.

Usage: python ur_rtde_receive.py
"""
import sys
import time

import rtde_receive


def main() -> int:
    r = rtde_receive.RTDEReceiveInterface("127.0.0.1", 500.0)
    time.sleep(0.5)
    t0 = r.getTimestamp()
    time.sleep(0.2)
    t1 = r.getTimestamp()
    pose = r.getActualTCPPose()
    checks = {
        "connected": r.isConnected(),
        "streaming (controller time advances)": t1 > t0,
        "TCP pose of six numbers": len(pose) == 6 and abs(pose[2]) < 2.0,
        "joint temperatures": all(20.0 < t < 80.0 for t in r.getJointTemperatures()),
        "robot mode RUNNING (7)": r.getRobotMode() == 7,
        "safety mode NORMAL (1)": r.getSafetyMode() == 1,
        "main voltage": 40.0 < r.getActualMainVoltage() < 56.0,
    }
    r.disconnect()
    for name, ok in checks.items():
        print(("ok   " if ok else "FAIL ") + name)
    print(f"pose {pose}, {t1 - t0:.3f} s of controller time in 0.2 s")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
