"""The simulated ABB controller (`tsloc sim robot --abb`) served to the public clients.

rws1 TSLOC: RobotWare 6's RWS 1.0 through abb_robot_client 0.4.0 (requests' HTTPDigestAuth,
            the JSON representation), its EGM receiver on the 250 Hz stream, and a move driven
            the way any RWS client drives RAPID data: tsloc's RAPID server sees the new request
            and moves; then tsloc's own client reads the same controller.
rws2 TSLOC: RobotWare 7's RWS 2.0 over HTTPS through requests with Basic authentication and the
            hal+json representation, the certificate's fingerprint checked with Python's ssl.

Exits non-zero with the reason on the first disagreement.
"""

import hashlib
import json
import socket
import ssl
import subprocess
import sys
import time

import requests


def fail(why):
    print(f"abb_rws_peer: FAILED: {why}", file=sys.stderr)
    sys.exit(1)


def check(cond, why):
    if not cond:
        fail(why)


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def start(tsloc, *args):
    proc = subprocess.Popen(
        [tsloc, "sim", "robot", "--abb", "--rws-port", "0", *args],
        stdout=subprocess.PIPE,
        text=True,
    )
    line = proc.stdout.readline().strip()
    check(line.startswith("simulated ABB controller"), f"first line {line!r}")
    words = line.split()
    url = next(w for w in words if w.startswith("http"))
    fingerprint = words[words.index("fingerprint") + 1] if "fingerprint" in words else None
    return proc, url, fingerprint, line


def close(proc):
    proc.terminate()
    proc.wait(timeout=10)


def tsloc_pose(tsloc, url, *extra):
    out = subprocess.run(
        [tsloc, "robot", "pose", "--abb", url, "--json", *extra],
        capture_output=True,
        text=True,
        timeout=30,
    )
    check(out.returncode == 0, f"tsloc robot pose: {out.stderr}")
    return json.loads(out.stdout)


def rws1(tsloc):
    from abb_robot_client.egm import EGM
    from abb_robot_client.rws import RWS

    egm_port = free_udp_port()
    egm = EGM(port=egm_port)
    proc, url, _, line = start(tsloc, "--egm-to", f"127.0.0.1:{egm_port}")
    try:
        rws = RWS(url)  # RobotWare's default user, as abb_robot_client assumes
        check(rws.get_controller_state() == "motoron", "controller state")
        check(rws.get_operation_mode() == "AUTO", "operation mode")
        check(rws.get_execution_state().ctrlexecstate == "running", "execution state")
        rt = rws.get_robtarget()
        check(abs(rt.trans[0] - 600) < 0.01 and abs(rt.trans[2] - 800) < 0.01, f"robtarget {rt.trans}")
        check(abs(rt.rot[2] - 1) < 1e-6, f"robtarget quaternion {rt.rot}")
        jt = rws.get_jointtarget()
        check(len(jt.robax) == 6, f"joint target {jt}")
        log = rws.read_event_log()
        check(len(log) >= 1 and log[0].code > 0, f"event log {log}")
        check(rws.get_rapid_variable("tsloc_done") == "0", "tsloc_done")
        try:
            RWS(url, password="wrong").get_controller_state()
            fail("a wrong password was accepted")
        except Exception as e:  # requests raises on the repeated 401
            check("401" in str(e), f"wrong password: {e}")
        # EGM: the stream decodes with abb_robot_client's egm_pb2 and matches RWS.
        ok, state = egm.receive_from_robot(timeout=2.0)
        check(ok, "no EGM message within 2 s")
        check(state.motors_on and state.rapid_running, "EGM motor and RAPID state")
        pos, q = state.cartesian
        check(max(abs(pos[0] - 600), abs(pos[2] - 800)) < 0.1, f"EGM pose {pos}")
        check(len(state.joint_angles) == 6, "EGM joints")
        # A move as any RWS client can drive the RAPID server: target, speed, then the request.
        target = "[[700,100,700],[0,1,0,0],[0,0,0,0],[9E+09,9E+09,9E+09,9E+09,9E+09,9E+09]]"
        rws.set_rapid_variable("tsloc_target", target)
        rws.set_rapid_variable("tsloc_speed", "200")
        rws.set_rapid_variable("tsloc_request", "1")
        deadline = time.time() + 20
        while rws.get_rapid_variable("tsloc_done") != "1":
            check(time.time() < deadline, "the RAPID server did not finish the move")
            time.sleep(0.05)
        time.sleep(0.5)  # the arm's residual vibration after the fine point dies out
        rt = rws.get_robtarget()
        check(abs(rt.trans[0] - 700) < 0.2 and abs(rt.trans[1] - 100) < 0.2, f"reached {rt.trans}")
        while egm.receive_from_robot(timeout=0)[0]:  # drain what was queued during the move
            pass
        ok, state = egm.receive_from_robot(timeout=2.0)
        check(ok and abs(state.cartesian[0][0] - 700) < 0.2, "EGM after the move")
        # tsloc's own client on the same controller reads the same pose.
        pose = tsloc_pose(tsloc, url)
        t = pose["tcp"]["pose"]["translation_m"]
        check(abs(t[0] * 1e3 - rt.trans[0]) < 0.01, f"tsloc {t} vs abb_robot_client {rt.trans}")
        check(pose["controller"]["model"].startswith("IRC5"), pose["controller"])
        print(f"abb_rws_peer rws1: {line}; abb_robot_client 0.4.0 read state, robtarget, joints, "
              f"event log and RAPID data, moved the arm through TslocServer to "
              f"{[round(float(x), 3) for x in rt.trans]} mm, "
              f"EGM decoded; tsloc agrees to {abs(t[0] * 1e3 - rt.trans[0]):.4f} mm")
    finally:
        close(proc)


def rws2(tsloc):
    proc, url, fingerprint, line = start(tsloc, "--rws-version", "2")
    try:
        check(url.startswith("https://") and fingerprint, line)
        host, port = url[len("https://"):].split(":")
        pem = ssl.get_server_certificate((host, int(port)))
        der = ssl.PEM_cert_to_DER_cert(pem)
        seen = ":".join(f"{b:02X}" for b in hashlib.sha256(der).digest())
        check(seen == fingerprint, f"certificate {seen} vs printed {fingerprint}")
        s = requests.Session()
        # Self-signed, as every OmniCore's: pinned by the check above. Not from the
        # environment's CA bundle (which would override `verify` on a session).
        s.trust_env = False
        s.verify = False
        s.auth = ("Default User", "robotics")
        s.headers.update({"Accept": "application/hal+json;v=2.0"})
        form = {"Content-Type": "application/x-www-form-urlencoded;v=2.0"}
        requests.packages.urllib3.disable_warnings()
        r = s.get(f"{url}/rw/panel/ctrl-state")
        check(r.status_code == 200, f"ctrl-state {r.status_code}")
        check(r.json()["state"][0]["ctrlstate"] == "motoron", r.text)
        check("-http-session-" in s.cookies and "ABBCX" in s.cookies, f"cookies {s.cookies}")
        r = s.get(f"{url}/rw/panel/opmode")
        check(r.json()["state"][0]["opmode"] == "AUTO", r.text)
        r = s.get(f"{url}/rw/motionsystem/mechunits/ROB_1/robtarget?tool=tool0&wobj=wobj0&coordinate=Base")
        st = r.json()["state"][0]
        check(st["_type"] == "ms-robtargets" and abs(float(st["x"]) - 600) < 0.01, r.text)
        check(s.post(f"{url}/rw/mastership/edit/request", headers=form).status_code == 204, "mastership")
        sym = f"{url}/rw/rapid/symbol/RAPID/T_ROB1/TslocServer"
        target = "[[650,-50,750],[0,1,0,0],[0,0,0,0],[9E+09,9E+09,9E+09,9E+09,9E+09,9E+09]]"
        for name, value in [("tsloc_target", target), ("tsloc_speed", "150"), ("tsloc_request", "1")]:
            r = s.post(f"{sym}/{name}/data", data={"value": value}, headers=form)
            check(r.status_code == 204, f"set {name}: {r.status_code} {r.text}")
        check(s.post(f"{url}/rw/mastership/edit/release", headers=form).status_code == 204, "release")
        deadline = time.time() + 20
        while s.get(f"{sym}/tsloc_done/data").json()["state"][0]["value"] != "1":
            check(time.time() < deadline, "the RAPID server did not finish the move")
            time.sleep(0.05)
        other = requests.Session()
        other.trust_env = False
        bad = other.get(f"{url}/rw/panel/opmode", verify=False, auth=("Default User", "nope"))
        check(bad.status_code == 401 and "Basic" in bad.headers.get("WWW-Authenticate", ""), "401")
        pose = tsloc_pose(tsloc, url, "--fingerprint", fingerprint)
        t = pose["tcp"]["pose"]["translation_m"]
        check(abs(t[0] - 0.65) < 2e-4 and abs(t[1] + 0.05) < 2e-4, f"tsloc reads {t}")
        check(pose["controller"]["model"].startswith("OmniCore"), pose["controller"])
        print(f"abb_rws_peer rws2: {line}; requests over TLS (certificate SHA-256 checked by "
              f"Python's ssl) read hal+json state, took edit mastership, moved the arm through "
              f"TslocServer; tsloc with the pinned fingerprint reads {t}")
    finally:
        close(proc)


if __name__ == "__main__":
    mode, tsloc = sys.argv[1], sys.argv[2]
    {"rws1": rws1, "rws2": rws2}[mode](tsloc)
