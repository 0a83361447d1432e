//! ABB EGM messages against an independent implementation: the fixtures in `fixtures/abb/` were
//! written by abb_robot_client's egm_pb2 and Google's protobuf runtime
//! (`hil-tests/clients/egm_fixtures.py`; `.ci/run` writes them again and compares). tsloc's
//! prost messages decode them to the values that script set, encode the same message to the
//! same bytes, skip fields of later egm.proto versions, and refuse what is not an EgmRobot
//! without panicking.

use prost::Message;
use tsloc_robot::abb::egm::{
    EgmCartesian, EgmClock, EgmError, EgmFeedBack, EgmHeader, EgmJoints, EgmMciState,
    EgmMotorState, EgmPlanned, EgmPose, EgmQuaternion, EgmRapidCtrlExecState, EgmRobot, EgmSensor,
    MciStateType, MessageType, MotorStateType, RapidCtrlExecStateType, decode_feedback,
};

const ROBOT: &[u8] = include_bytes!("../../../fixtures/abb/egm-robot.bin");
const ROBOT_V11: &[u8] = include_bytes!("../../../fixtures/abb/egm-robot-v11.bin");
const SENSOR: &[u8] = include_bytes!("../../../fixtures/abb/egm-sensor.bin");

fn expected_robot() -> EgmRobot {
    let joints = |j: [f64; 6]| EgmJoints { joints: j.to_vec() };
    EgmRobot {
        header: Some(EgmHeader {
            seqno: Some(42),
            tm: Some(123_456),
            mtype: Some(MessageType::Data as i32),
        }),
        feed_back: Some(EgmFeedBack {
            joints: Some(joints([10.0, -20.0, 30.0, -40.0, 50.0, -60.0])),
            cartesian: Some(EgmPose {
                pos: Some(EgmCartesian {
                    x: 1200.5,
                    y: -300.25,
                    z: 1500.0,
                }),
                orient: Some(EgmQuaternion {
                    u0: 0.5,
                    u1: 0.5,
                    u2: -0.5,
                    u3: 0.5,
                }),
                euler: None,
            }),
            external_joints: None,
            time: Some(EgmClock {
                sec: 1_700_000_000,
                usec: 250_000,
            }),
        }),
        planned: Some(EgmPlanned {
            joints: Some(joints([10.5, -20.0, 30.0, -40.0, 50.0, -60.0])),
            cartesian: None,
            external_joints: None,
            time: None,
        }),
        motor_state: Some(EgmMotorState {
            state: MotorStateType::MotorsOn as i32,
        }),
        mci_state: Some(EgmMciState {
            state: MciStateType::MciRunning as i32,
        }),
        mci_convergence_met: Some(true),
        test_signals: None,
        rapid_exec_state: Some(EgmRapidCtrlExecState {
            state: RapidCtrlExecStateType::RapidRunning as i32,
        }),
        measured_force: None,
    }
}

#[test]
fn the_independent_encoding_decodes_to_what_it_was_given() {
    // The later egm.proto's utilizationRate (field 10) is skipped.
    assert_eq!(EgmRobot::decode(ROBOT).unwrap(), expected_robot());
    assert_eq!(EgmRobot::decode(ROBOT_V11).unwrap(), expected_robot());
    let sensor = EgmSensor::decode(SENSOR).unwrap();
    let header = sensor.header.unwrap();
    assert_eq!(
        (header.seqno, header.tm, header.mtype),
        (Some(7), Some(99), Some(MessageType::Correction as i32))
    );
    let pose = sensor.planned.unwrap().cartesian.unwrap();
    assert_eq!(pose.pos.unwrap().z, 750.0);
    assert_eq!(pose.orient.unwrap().u2, 1.0);
}

#[test]
fn the_same_message_encodes_to_the_same_bytes() {
    // Field order and unpacked proto2 repeated doubles as protoc's runtime writes them.
    assert_eq!(expected_robot().encode_to_vec(), ROBOT_V11);
    let back = EgmRobot::decode(expected_robot().encode_to_vec().as_slice()).unwrap();
    assert_eq!(back, expected_robot());
}

#[test]
fn feedback_comes_in_metres_radians_and_a_scalar_first_quaternion() {
    let f = decode_feedback(ROBOT).unwrap();
    assert_eq!((f.seqno, f.tm), (Some(42), Some(123_456)));
    assert_eq!(f.position, [1.2005, -0.30025, 1.5]);
    assert_eq!(f.orientation, [0.5, 0.5, -0.5, 0.5]);
    assert!((f.joints[0] - 10f64.to_radians()).abs() < 1e-15);
    assert_eq!(f.joints.len(), 6);
    assert_eq!(
        (f.motors_on, f.rapid_running, f.converged),
        (Some(true), Some(true), Some(true))
    );
}

#[test]
fn what_is_not_feedback_is_refused_without_panicking() {
    // Every truncation of a real message, and noise.
    for n in 0..ROBOT.len() {
        let _ = decode_feedback(&ROBOT[..n]);
    }
    assert_eq!(decode_feedback(&[0xff; 16]), Err(EgmError::Decode));
    // A sensor's message reads as a robot's (no type tag on the wire): its header tells.
    assert_eq!(
        decode_feedback(SENSOR),
        Err(EgmError::NotControllerData {
            mtype: MessageType::Correction as i32
        })
    );
    let mut no_pose = expected_robot();
    no_pose.feed_back = None;
    assert_eq!(
        decode_feedback(&no_pose.encode_to_vec()),
        Err(EgmError::NoPose)
    );
    let mut bent = expected_robot();
    if let Some(q) = bent
        .feed_back
        .as_mut()
        .and_then(|f| f.cartesian.as_mut())
        .and_then(|c| c.orient.as_mut())
    {
        q.u0 = 0.9;
    }
    assert_eq!(
        decode_feedback(&bent.encode_to_vec()),
        Err(EgmError::BadValue)
    );
}
