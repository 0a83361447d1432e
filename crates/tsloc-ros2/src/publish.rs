//! The bridge: one DDS participant (RustDDS) that publishes every localisation as a ROS 2 node
//! would — the base pose on `<ns>/tsloc/pose` (reliable, transient local, depth 1: a late
//! subscriber gets the last pose), the station setup on `/tf_static` (reliable, transient
//! local), and the quality gate on `/diagnostics` (the same QoS; the topic
//! diagnostic_aggregator and rqt_robot_monitor read, as diagnostic_updater publishes it, with
//! the namespace in the status's name); optionally, as AMCL
//! does, `map → odom` on `/tf` from the robot's own `odom → base_link` there, republished at
//! 10 Hz while the bridge lingers, and never while another localiser publishes it.

use std::time::{Duration, Instant};

use rustdds::no_key::{DataReader, DataWriter};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{CDRDeserializerAdapter, GUID, RTPSEntity, ReadCondition};
use rustdds::{DomainParticipant, DomainParticipantBuilder, QosPolicyBuilder, TopicKind};
use tsloc_solver::nalgebra::{Quaternion as NaQuaternion, UnitQuaternion, Vector3 as Vec3};
use tsloc_solver::{Base, Pose as TslocPose, PoseWithCovariance as TslocPoseWithCovariance};

use crate::convert::{ros_pose_with_covariance, ros_transform};
use crate::msg::{
    DiagnosticArray, DiagnosticStatus, Gid, GidLayout, Header, KeyValue, NodeEntitiesInfo,
    ParticipantEntitiesInfo, PoseWithCovarianceStamped, RosMessage, TfMessage, Time,
    TransformStamped,
};

/// How the bridge names things and where it publishes.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeConfig {
    /// DDS domain (ROS_DOMAIN_ID).
    pub domain: u16,
    /// ROS namespace of the topics (`""` or `/robot1`).
    pub namespace: String,
    /// The fixed frame poses are in (REP 105 `map`).
    pub frame_id: String,
    /// The robot base frame (REP 105 `base_link`).
    pub base_frame: String,
    /// The station setup's frame on `/tf_static`.
    pub station_frame: String,
    /// Subtracted from every published position (see [`crate::convert`]), map frame, metres.
    pub origin: Vec3<f64>,
    /// Only these local interface addresses are used and advertised (empty: all), e.g.
    /// `127.0.0.1` for loopback only.
    pub only_networks: Vec<std::net::IpAddr>,
    /// Publish `map → <odom_frame>` on `/tf` from the robot's `<odom_frame> → base` (REP 105),
    /// as AMCL does; `None`: not at all.
    pub odom_frame: Option<String>,
    /// The ROS 2 distribution the graph message (`ros_discovery_info`) is laid out for.
    pub gid_layout: GidLayout,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            domain: 0,
            namespace: String::new(),
            frame_id: "map".into(),
            base_frame: "base_link".into(),
            station_frame: "tsloc_station".into(),
            origin: Vec3::zeros(),
            only_networks: Vec::new(),
            odom_frame: None,
            gid_layout: GidLayout::default(),
        }
    }
}

/// Reliable QoS with `durability`, keeping the last `depth` samples.
fn reliable(durability: Durability, depth: i32) -> rustdds::QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(100),
        })
        .durability(durability)
        .history(History::KeepLast { depth })
        .build()
}

/// The DDS domain from `ROS_DOMAIN_ID`, else 0; an unusable value is an error naming it.
pub fn domain_from_env() -> Result<u16, BridgeError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => v
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= MAX_DOMAIN)
            .ok_or_else(|| BridgeError::Domain(format!("ROS_DOMAIN_ID {v:?}"))),
    }
}

/// The largest DDS domain id a participant can use: RTPS maps domain d to UDP ports
/// 7400 + 250 d + …, which stay below 65 536 only up to 232.
pub const MAX_DOMAIN: u16 = 232;

/// Checks that DDS has somewhere to go: every address in `only` belongs to an interface of
/// this host that is up, and (with none given) some interface is up.
pub fn check_networks(only: &[std::net::IpAddr]) -> Result<(), BridgeError> {
    let up: Vec<std::net::IpAddr> = netdev::get_interfaces()
        .into_iter()
        .filter(|i| i.is_up())
        .flat_map(|i| {
            let v4 = i.ipv4.iter().map(|n| std::net::IpAddr::V4(n.addr()));
            let v6 = i.ipv6.iter().map(|n| std::net::IpAddr::V6(n.addr()));
            v4.chain(v6).collect::<Vec<_>>()
        })
        .collect();
    if let Some(missing) = only.iter().find(|a| !up.contains(a)) {
        return Err(BridgeError::Network(format!(
            "{missing} is not an address of an interface of this host that is up (up: {})",
            if up.is_empty() {
                "none".to_string()
            } else {
                up.iter()
                    .map(|a| a.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        )));
    }
    if up.is_empty() {
        return Err(BridgeError::Network(
            "no network interface is up (not even loopback): nothing could receive the pose".into(),
        ));
    }
    Ok(())
}

/// Why the bridge could not publish.
#[derive(Debug)]
pub enum BridgeError {
    /// `ROS_DOMAIN_ID` (or the domain asked for) is not a domain (0–232): which, and its
    /// value.
    Domain(String),
    /// No interface of this host can carry DDS: an address asked for is not this host's, or
    /// no interface is up.
    Network(String),
    /// A namespace or frame name ROS would refuse.
    Name(String),
    /// DDS refused (its message).
    Dds(String),
}

impl std::fmt::Display for BridgeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BridgeError::Domain(v) => {
                write!(f, "{v} is not a DDS domain id (0–{MAX_DOMAIN})")
            }
            BridgeError::Name(e) => write!(f, "{e}"),
            BridgeError::Network(e) => write!(f, "network: {e}"),
            BridgeError::Dds(e) => write!(f, "DDS: {e}"),
        }
    }
}

impl std::error::Error for BridgeError {}

fn dds<E: std::fmt::Debug>(e: E) -> BridgeError {
    BridgeError::Dds(format!("{e:?}"))
}

/// A ROS namespace: empty, or `/` followed by `/`-separated names of letters, digits and `_`
/// that do not start with a digit.
fn check_namespace(ns: &str) -> Result<String, BridgeError> {
    let trimmed = ns.trim_end_matches('/');
    if trimmed.is_empty() {
        return Ok(String::new());
    }
    let bad = || {
        BridgeError::Name(format!(
            "namespace {ns:?}: ROS names are /a/b with letters, digits and _, not starting with a digit"
        ))
    };
    let rest = trimmed.strip_prefix('/').ok_or_else(bad)?;
    let ok = rest.split('/').all(|part| {
        !part.is_empty()
            && !part.starts_with(|c: char| c.is_ascii_digit())
            && part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    });
    if ok {
        Ok(trimmed.to_string())
    } else {
        Err(bad())
    }
}

/// A frame id: non-empty, no leading `/` (tf2 refuses one), no whitespace.
fn check_frame(name: &str, what: &str) -> Result<(), BridgeError> {
    if name.is_empty() || name.starts_with('/') || name.chars().any(char::is_whitespace) {
        return Err(BridgeError::Name(format!(
            "{what} {name:?}: a frame id is non-empty, without a leading / or spaces"
        )));
    }
    Ok(())
}

/// One localisation to publish.
#[derive(Debug, Clone)]
pub struct Localisation<M> {
    /// When it was measured (the last observation), since the Unix epoch.
    pub stamp: Duration,
    /// The robot base in the map frame.
    pub pose: TslocPoseWithCovariance<Base, M>,
    /// The station setup in the map frame.
    pub station: TslocPose<tsloc_solver::Station, M>,
    /// The quality gate's verdict.
    pub passed: bool,
    /// A sentence for the diagnostics.
    pub message: String,
    /// The figures for the diagnostics (χ², dof, p, predicted error at the targets, …).
    pub values: Vec<(String, String)>,
}

/// A task's state on `/diagnostics` beside the localisation's, as diagnostic_updater
/// publishes each task of a node: the monitor's watch of the base.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskStatus {
    /// The task: the status's name is `tsloc<ns>: <task>`.
    pub task: String,
    /// [`DiagnosticStatus::OK`], `WARN` or `ERROR`.
    pub level: u8,
    /// A sentence.
    pub message: String,
    /// The figures.
    pub values: Vec<(String, String)>,
    /// When, since the Unix epoch.
    pub stamp: Duration,
}

/// A localisation's verdict as the status of `task`: OK when it passed its gate, else WARN, its
/// figures and `gate_passed`.
fn verdict_status<M>(task: &str, l: &Localisation<M>) -> TaskStatus {
    let mut values = l.values.clone();
    values.push(("gate_passed".into(), l.passed.to_string()));
    TaskStatus {
        task: task.into(),
        level: if l.passed {
            DiagnosticStatus::OK
        } else {
            DiagnosticStatus::WARN
        },
        message: l.message.clone(),
        values,
        stamp: l.stamp,
    }
}

/// What one publication did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Published {
    /// The pose went out (it passed the gate, or failed ones are published too).
    pub pose: bool,
}

/// The robot's odometry frame (REP 105 `odom`).
#[derive(Debug, Clone, Copy)]
pub struct Odom;

/// How long a localisation waits for the first message on `/tf` when none has come yet.
const FIRST_TF_WAIT: Duration = Duration::from_secs(2);

/// How long another localiser's `map → odom` keeps tsloc from publishing its own.
const OWNED_FOR: Duration = Duration::from_secs(5);

/// `map → odom` on `/tf`: the reader of the robot's odometry, the writer of the correction.
struct OdomLink {
    odom_frame: String,
    reader: DataReader<TfMessage, CDRDeserializerAdapter<TfMessage>>,
    writer: DataWriter<TfMessage>,
    /// The latest base pose in odom (the robot's odometry).
    odom_from_base: Option<TslocPose<Base, Odom>>,
    /// When another writer last published map → odom.
    owned_elsewhere: Option<Instant>,
    /// The last localisation's base pose in the map.
    pose: Option<TslocPose<Base, MapFrame>>,
    /// The correction map ← odom of the last localisation.
    correction: Option<crate::msg::Transform>,
}

/// The map frame, whatever tsloc's frame behind it (station, site).
#[derive(Debug, Clone, Copy)]
struct MapFrame;

/// A ROS transform as a pose of the child in the parent.
fn pose_of<F, T>(t: &crate::msg::Transform) -> TslocPose<F, T> {
    let q = t.rotation;
    let r = UnitQuaternion::from_quaternion(NaQuaternion::new(q.w, q.x, q.y, q.z));
    TslocPose::new(
        r.to_rotation_matrix(),
        Vec3::new(t.translation.x, t.translation.y, t.translation.z),
    )
}

impl OdomLink {
    /// Reads what `/tf` brought: the robot's odometry, and whether someone else owns
    /// map → odom.
    fn poll(&mut self, map: &str, base: &str) {
        let own: GUID = self.writer.guid();
        while let Ok(samples) = self.reader.take(64, ReadCondition::any()) {
            if samples.is_empty() {
                break;
            }
            for s in samples {
                let writer = s.sample_info().writer_guid();
                for t in &s.value().transforms {
                    let (parent, child) = (t.header.frame_id.as_str(), t.child_frame_id.as_str());
                    if parent == self.odom_frame && child == base {
                        self.odom_from_base = Some(pose_of(&t.transform));
                    } else if parent == map && child == self.odom_frame && writer != own {
                        self.owned_elsewhere = Some(Instant::now());
                    }
                }
            }
        }
    }

    fn owned_elsewhere(&self) -> bool {
        self.owned_elsewhere
            .is_some_and(|seen| seen.elapsed() < OWNED_FOR)
    }

    /// map ← odom = (map ← base) ∘ (odom ← base)⁻¹ from the last localisation and the latest
    /// odometry; none while another localiser owns it.
    fn update_correction(&mut self, origin: &Vec3<f64>) {
        self.correction = match (self.pose, self.odom_from_base) {
            _ if self.owned_elsewhere() => None,
            (Some(map_from_base), Some(odom_from_base)) => {
                let map_from_odom: TslocPose<Odom, MapFrame> =
                    map_from_base.compose(&odom_from_base.inverse());
                Some(ros_transform(&map_from_odom, origin))
            }
            _ => None,
        };
    }

    /// Writes the correction stamped `stamp`.
    fn send(&self, map: &str, stamp: Time) -> Result<(), BridgeError> {
        let Some(transform) = self.correction else {
            return Ok(());
        };
        self.writer
            .write(
                TfMessage {
                    transforms: vec![TransformStamped {
                        header: Header {
                            stamp,
                            frame_id: map.to_string(),
                        },
                        child_frame_id: self.odom_frame.clone(),
                        transform,
                    }],
                },
                None,
            )
            .map_err(dds)
    }
}

/// The participant and its writers.
pub struct Bridge {
    config: BridgeConfig,
    _participant: DomainParticipant,
    pose: DataWriter<PoseWithCovarianceStamped>,
    /// `<ns>/tsloc/pose_refining`: a sweep's pose as it is refined (volatile: never a late
    /// subscriber's pose).
    refining: DataWriter<PoseWithCovarianceStamped>,
    tf_static: DataWriter<TfMessage>,
    diagnostics: DataWriter<DiagnosticArray>,
    /// The node on ROS 2's graph, kept for late joiners.
    _graph: DataWriter<ParticipantEntitiesInfo>,
    /// `tsloc<ns>`: the statuses' names on `/diagnostics` are `tsloc<ns>: <task>`.
    status_prefix: String,
    /// Every task's latest status (the localisation's, the monitor's), all in each message:
    /// the topic keeps one message for late subscribers.
    statuses: Vec<DiagnosticStatus>,
    odom: Option<OdomLink>,
    last: Instant,
}

/// The node's name on ROS 2's graph.
pub const NODE_NAME: &str = "tsloc";

/// Where the diagnostics go: the global topic ROS's diagnostics tools read (a namespaced one
/// would be seen by none of them).
const DIAGNOSTICS_TOPIC: &str = "rt/diagnostics";

impl std::fmt::Debug for Bridge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bridge")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl Bridge {
    /// Joins the domain and creates the writers.
    pub fn new(config: BridgeConfig) -> Result<Self, BridgeError> {
        let namespace = check_namespace(&config.namespace)?;
        check_frame(&config.frame_id, "frame id")?;
        check_frame(&config.base_frame, "base frame")?;
        check_frame(&config.station_frame, "station frame")?;
        if !config.origin.iter().all(|x| x.is_finite()) {
            return Err(BridgeError::Name("the local origin must be finite".into()));
        }
        if config.domain > MAX_DOMAIN {
            return Err(BridgeError::Domain(format!("domain {}", config.domain)));
        }
        check_networks(&config.only_networks)?;
        let mut builder = DomainParticipantBuilder::new(config.domain);
        if !config.only_networks.is_empty() {
            builder = builder.with_only_networks(config.only_networks.iter().copied());
        }
        let participant = builder.build().map_err(dds)?;
        let latched = reliable(Durability::TransientLocal, 1);
        let publisher = participant.create_publisher(&latched).map_err(dds)?;
        fn writer<M: RosMessage>(
            participant: &DomainParticipant,
            publisher: &rustdds::Publisher,
            name: String,
            qos: &rustdds::QosPolicies,
        ) -> Result<DataWriter<M>, BridgeError> {
            let topic = participant
                .create_topic(name, M::TYPE_NAME.to_string(), qos, TopicKind::NoKey)
                .map_err(dds)?;
            publisher
                .create_datawriter_no_key_cdr::<M>(&topic, Some(qos.clone()))
                .map_err(dds)
        }
        let pose = writer(
            &participant,
            &publisher,
            format!("rt{namespace}/tsloc/pose"),
            &latched,
        )?;
        let tf_static = writer(&participant, &publisher, "rt/tf_static".into(), &latched)?;
        let refining = writer(
            &participant,
            &publisher,
            format!("rt{namespace}/tsloc/pose_refining"),
            &reliable(Durability::Volatile, 1),
        )?;
        // The last verdict stays for late subscribers too (a volatile reader, as the
        // diagnostic aggregator's, matches it all the same).
        let diagnostics = writer(&participant, &publisher, DIAGNOSTICS_TOPIC.into(), &latched)?;
        let odom = match &config.odom_frame {
            None => None,
            Some(odom_frame) => {
                check_frame(odom_frame, "odom frame")?;
                // /tf as tf2 publishes it: reliable, volatile, depth 100.
                let tf_qos = reliable(Durability::Volatile, 100);
                let topic = participant
                    .create_topic(
                        "rt/tf".into(),
                        TfMessage::TYPE_NAME.to_string(),
                        &tf_qos,
                        TopicKind::NoKey,
                    )
                    .map_err(dds)?;
                let subscriber = participant.create_subscriber(&tf_qos).map_err(dds)?;
                let reader = subscriber
                    .create_datareader_no_key_cdr::<TfMessage>(&topic, Some(tf_qos.clone()))
                    .map_err(dds)?;
                let writer = publisher
                    .create_datawriter_no_key_cdr::<TfMessage>(&topic, Some(tf_qos))
                    .map_err(dds)?;
                Some(OdomLink {
                    odom_frame: odom_frame.clone(),
                    reader,
                    writer,
                    odom_from_base: None,
                    owned_elsewhere: None,
                    pose: None,
                    correction: None,
                })
            }
        };
        // ROS 2 knows a node only from `ros_discovery_info` (rmw_dds_common's graph cache): the
        // participant's one node, `tsloc` in the namespace, with its readers and writers.
        // The topic keeps ROS's conventions off (no `rt/`); reliable, transient local, depth 1.
        let graph = writer::<ParticipantEntitiesInfo>(
            &participant,
            &publisher,
            "ros_discovery_info".into(),
            &latched,
        )?;
        let gid = |guid: GUID| Gid::new(guid.to_bytes(), config.gid_layout);
        // rmw lists a node's own topics, not the graph writer (no `rt/`: outside ROS's names).
        let mut writers = vec![
            gid(pose.guid()),
            gid(refining.guid()),
            gid(tf_static.guid()),
            gid(diagnostics.guid()),
        ];
        let mut readers = Vec::new();
        if let Some(link) = &odom {
            writers.push(gid(link.writer.guid()));
            readers.push(gid(link.reader.guid()));
        }
        graph
            .write(
                ParticipantEntitiesInfo {
                    gid: gid(participant.guid()),
                    node_entities_info_seq: vec![NodeEntitiesInfo {
                        node_namespace: if namespace.is_empty() {
                            "/".into()
                        } else {
                            namespace.clone()
                        },
                        node_name: NODE_NAME.into(),
                        reader_gid_seq: readers,
                        writer_gid_seq: writers,
                    }],
                },
                None,
            )
            .map_err(dds)?;
        Ok(Self {
            config,
            status_prefix: format!("tsloc{namespace}"),
            statuses: Vec::new(),
            _participant: participant,
            pose,
            refining,
            tf_static,
            diagnostics,
            _graph: graph,
            odom,
            last: Instant::now(),
        })
    }

    /// The topic names (ROS names) the bridge publishes on.
    pub fn topics(&self) -> [String; 3] {
        let ns = check_namespace(&self.config.namespace).unwrap_or_default();
        [
            format!("{ns}/tsloc/pose"),
            "/tf_static".into(),
            "/diagnostics".into(),
        ]
    }

    /// Publishes a localisation: the diagnostics always, `/tf_static` and the pose when it
    /// passed the gate or `publish_failed` is set.
    pub fn publish<M>(
        &mut self,
        l: &Localisation<M>,
        publish_failed: bool,
    ) -> Result<Published, BridgeError> {
        let config = self.config.clone();
        let c = &config;
        let stamp: Time = crate::convert::ros_time(l.stamp);
        let header = |frame: &str| Header {
            stamp,
            frame_id: frame.to_string(),
        };
        let mut status = verdict_status("localisation", l);
        let send_pose = l.passed || publish_failed;
        if let Some(link) = self.odom.as_mut() {
            // The first localisation may come before /tf has been discovered: up to
            // FIRST_TF_WAIT for the robot's odometry (or another localiser's map → odom).
            let waited = Instant::now();
            loop {
                link.poll(&c.frame_id, &c.base_frame);
                let heard = link.odom_from_base.is_some() || link.owned_elsewhere.is_some();
                if heard || waited.elapsed() >= FIRST_TF_WAIT {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            if send_pose {
                link.pose = Some(l.pose.pose.cast_frames());
            }
            link.update_correction(&c.origin);
            let verdict = if !send_pose {
                "not published: the pose did not pass the gate".to_string()
            } else if link.owned_elsewhere() {
                format!(
                    "not published: another localiser publishes {} -> {}",
                    c.frame_id, link.odom_frame
                )
            } else if link.correction.is_some() {
                "published".to_string()
            } else {
                format!(
                    "waiting for {} -> {} on /tf (published once it comes)",
                    link.odom_frame, c.base_frame
                )
            };
            status.values.push(("map_to_odom".into(), verdict));
        }
        self.publish_status(&status)?;
        if send_pose {
            self.tf_static
                .write(
                    TfMessage {
                        transforms: vec![TransformStamped {
                            header: header(&c.frame_id),
                            child_frame_id: c.station_frame.clone(),
                            transform: ros_transform(&l.station, &c.origin),
                        }],
                    },
                    None,
                )
                .map_err(dds)?;
            self.pose.write(self.pose_message(l), None).map_err(dds)?;
        }
        if let Some(link) = &self.odom {
            link.send(&c.frame_id, stamp)?;
        }
        self.last = Instant::now();
        Ok(Published { pose: send_pose })
    }

    /// Publishes a pose that is still being refined (a sweep's after one of its lines): its
    /// verdict as the task `refining` on `/diagnostics` always, the pose on
    /// `<ns>/tsloc/pose_refining` (volatile: no late subscriber gets it) when it passed its own
    /// gate or `publish_failed` is set; never on the pose topic, `/tf_static` or `map → odom`,
    /// which carry results only.
    pub fn publish_refining<M>(
        &mut self,
        l: &Localisation<M>,
        publish_failed: bool,
    ) -> Result<(), BridgeError> {
        self.publish_status(&verdict_status("refining", l))?;
        if l.passed || publish_failed {
            self.refining
                .write(self.pose_message(l), None)
                .map_err(dds)?;
        }
        Ok(())
    }

    /// A localisation's pose as ROS has it, in the map frame, stamped when it was measured.
    fn pose_message<M>(&self, l: &Localisation<M>) -> PoseWithCovarianceStamped {
        PoseWithCovarianceStamped {
            header: Header {
                stamp: crate::convert::ros_time(l.stamp),
                frame_id: self.config.frame_id.clone(),
            },
            pose: ros_pose_with_covariance(&l.pose, &self.config.origin),
        }
    }

    /// Publishes a task's status on `/diagnostics`, beside the latest of every other task's.
    pub fn publish_status(&mut self, t: &TaskStatus) -> Result<(), BridgeError> {
        if t.task.is_empty() || t.task.chars().any(char::is_control) {
            return Err(BridgeError::Name(format!(
                "task {:?}: a status name is non-empty, without control characters",
                t.task
            )));
        }
        let status = DiagnosticStatus {
            level: t.level,
            name: format!("{}: {}", self.status_prefix, t.task),
            message: t.message.clone(),
            hardware_id: "tsloc".into(),
            values: t
                .values
                .iter()
                .map(|(key, value)| KeyValue {
                    key: key.clone(),
                    value: value.clone(),
                })
                .collect(),
        };
        self.write_diagnostics(crate::convert::ros_time(t.stamp), status)?;
        self.last = Instant::now();
        Ok(())
    }

    /// Replaces the status of `status`'s name and writes every task's, stamped `stamp`.
    fn write_diagnostics(
        &mut self,
        stamp: Time,
        status: DiagnosticStatus,
    ) -> Result<(), BridgeError> {
        match self.statuses.iter_mut().find(|s| s.name == status.name) {
            Some(kept) => *kept = status,
            None => self.statuses.push(status),
        }
        self.diagnostics
            .write(
                DiagnosticArray {
                    header: Header {
                        stamp,
                        frame_id: self.config.frame_id.clone(),
                    },
                    status: self.statuses.clone(),
                },
                None,
            )
            .map_err(dds)
    }

    /// Sends `map → odom` again, stamped with the time, from the latest odometry on `/tf`
    /// (when published at all: tf keeps no transform for later times); for a caller that goes
    /// on working after a localisation (`tsloc monitor`), about every 100 ms.
    pub fn tick(&mut self) -> Result<(), BridgeError> {
        let (map, base) = (self.config.frame_id.clone(), self.config.base_frame.clone());
        if let Some(link) = self.odom.as_mut() {
            link.poll(&map, &base);
            link.update_correction(&self.config.origin);
            link.send(&map, crate::convert::ros_time(crate::convert::now()))?;
        }
        Ok(())
    }

    /// Keeps the participant up until `linger` after the last publication, so that late
    /// subscribers get the transient-local pose and `/tf_static`; `map → odom`, when published,
    /// is sent again every 100 ms stamped with the time (tf keeps no transform for later
    /// times), until another localiser takes it over.
    pub fn linger(&mut self, linger: Duration) -> Result<(), BridgeError> {
        let until = self.last + linger;
        loop {
            let now = Instant::now();
            if now >= until {
                return Ok(());
            }
            self.tick()?;
            std::thread::sleep((until - now).min(Duration::from_millis(100)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_graph_message_has_the_gid_size_of_the_distribution() {
        use rustdds::CDRSerializerAdapter;
        use rustdds::no_key::SerializerAdapter;
        let guid: [u8; 16] = core::array::from_fn(|i| i as u8 + 1);
        let message = |layout| ParticipantEntitiesInfo {
            gid: Gid::new(guid, layout),
            node_entities_info_seq: vec![NodeEntitiesInfo {
                node_namespace: "/".into(),
                node_name: NODE_NAME.into(),
                reader_gid_seq: vec![],
                writer_gid_seq: vec![Gid::new(guid, layout)],
            }],
        };
        let bytes = |layout| {
            CDRSerializerAdapter::<ParticipantEntitiesInfo>::to_bytes(&message(layout))
                .unwrap()
                .to_vec()
        };
        let (humble, jazzy) = (bytes(GidLayout::Humble), bytes(GidLayout::IronOrLater));
        // Gid, sequence length 1, "/" (4 + 2), "tsloc" (4 + 6, padded to 4), no readers, one
        // writer: two Gids more in Humble's layout cost 2 × 8 bytes.
        assert_eq!(&jazzy[..16], &guid);
        assert_eq!(humble.len(), jazzy.len() + 16, "{humble:?}\n{jazzy:?}");
        assert_eq!(&humble[16..24], &[0; 8]);
        assert_eq!(&jazzy[16..20], &1u32.to_le_bytes());
        assert_eq!(&jazzy[jazzy.len() - 16..], &guid);
    }

    #[test]
    fn names_are_checked_as_ros_checks_them() {
        assert_eq!(check_namespace("").unwrap(), "");
        assert_eq!(check_namespace("/robot_1/").unwrap(), "/robot_1");
        assert!(check_namespace("robot").is_err());
        assert!(check_namespace("/1robot").is_err());
        assert!(check_namespace("/ro bot").is_err());
        assert!(check_frame("map", "frame").is_ok());
        assert!(check_frame("/map", "frame").is_err());
        assert!(check_frame("", "frame").is_err());
    }
}
