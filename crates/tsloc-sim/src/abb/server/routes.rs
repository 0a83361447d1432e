//! The resources of both RWS generations, each family answered by its own handler from the
//! controller's state: the system and the panel, RAPID execution, mastership, the motion
//! system's targets, the event log, RAPID symbols, the file service, the program pointer and
//! module loading.

use std::sync::Mutex;

use tsloc_robot::abb::http::{Request, form_decode};
use tsloc_robot::abb::rapid;
use tsloc_robot::abb::rws::{ControllerState, OperationMode, RwsVersion};

use super::Reply;
use super::auth::Sessions;
use super::outcome::{
    E_MASTERSHIP, E_NOT_ALLOWED, E_NOT_FOUND, E_VALUE, Outcome, entry, mastership_held,
    not_allowed, write_outcome,
};
use crate::abb::controller::{
    approximate_joints, data_type, format_num, reported_pose, valid_literal,
};
use crate::abb::{AbbState, Shared, lock};

/// Splits a target into its path (percent-decoded) and query pairs.
fn split_target(target: &str) -> (String, Vec<(String, String)>) {
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    let path = form_decode(&format!("p={}", path.replace('+', "%2B")))
        .and_then(|mut v| v.pop())
        .map_or_else(|| path.to_string(), |(_, p)| p);
    (path, form_decode(query).unwrap_or_default())
}

/// One request as the handlers read it: who asks, in which generation, the method, the
/// resource and its action (RWS 1.0 `?action=x`, RWS 2.0 a last path segment), the query and
/// the form.
struct Call<'a> {
    request: &'a Request,
    session: &'a str,
    version: RwsVersion,
    method: &'a str,
    path: &'a str,
    resource: &'a str,
    action: Option<&'a str>,
    query: &'a [(String, String)],
    form: &'a [(String, String)],
}

impl Call<'_> {
    /// A query parameter.
    fn q(&self, k: &str) -> Option<&str> {
        self.query
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| v.as_str())
    }

    /// A form field.
    fn f(&self, k: &str) -> Option<String> {
        self.form
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| v.clone())
    }
}

/// The answer to a method or resource no handler has.
fn no_such_resource(call: &Call<'_>) -> Outcome {
    Outcome::Error(
        404,
        E_NOT_FOUND,
        format!("{} {}: no such resource", call.method, call.path),
    )
}

/// Routes a request to the handler of its resource's family and writes the outcome.
pub(super) fn route(
    request: &Request,
    session: &str,
    state: &Shared,
    version: RwsVersion,
    sessions: &Mutex<Sessions>,
) -> Reply {
    let (path, query) = split_target(&request.target);
    let q = |k: &str| query.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str());
    let json = version == RwsVersion::V2 || q("json") == Some("1");
    let form: Vec<(String, String)> = std::str::from_utf8(&request.body)
        .ok()
        .and_then(form_decode)
        .unwrap_or_default();
    let method = request.method.as_str();
    // The action: RWS 1.0 `?action=x`, RWS 2.0 a last path segment.
    let (resource, action) = match version {
        RwsVersion::V1 => (path.clone(), q("action").map(str::to_string)),
        RwsVersion::V2 => {
            let known = [
                "start", "stop", "resetpp", "request", "release", "loadmod", "routine",
            ];
            match path.rsplit_once('/') {
                Some((head, last)) if method == "POST" && known.contains(&last) => {
                    (head.to_string(), Some(last.to_string()))
                }
                _ => (path.clone(), None),
            }
        }
    };
    let call = Call {
        request,
        session,
        version,
        method,
        path: &path,
        resource: &resource,
        action: action.as_deref(),
        query: &query,
        form: &form,
    };
    let mut c = lock(state);
    let r = call.resource;
    let outcome = if version == RwsVersion::V2 && !versioned_body(request) {
        // RobotWare 7 takes only versioned media types: every RWS 2.0 client sends
        // `…;v=2.0` (abb_librws v2_0, ABB's OmniCore SDK).
        Outcome::Error(
            415,
            E_VALUE,
            format!(
                "Content-Type {:?}: RWS 2.0 takes application/x-www-form-urlencoded;v=2.0 or text/plain;v=2.0",
                request.headers.get("content-type").unwrap_or("")
            ),
        )
    } else if r == "/logout" {
        logout(&mut c, &call, sessions)
    } else if r == "/rw/system" || r.starts_with("/rw/panel/") {
        system_and_panel(&mut c, &call)
    } else if r == "/rw/rapid/execution" {
        execution(&mut c, &call)
    } else if mastership_domain(version, r).is_some() {
        mastership_resource(&mut c, &call)
    } else if r.starts_with("/rw/motionsystem/") {
        motion_system(&mut c, &call)
    } else if r.starts_with("/rw/elog/") {
        event_log(&mut c, &call)
    } else if r.starts_with("/rw/rapid/symbol/") {
        symbol(&mut c, session, method, r, version, &|k| call.f(k))
    } else if r.starts_with("/fileservice/") {
        file_service(&mut c, &call)
    } else if r.starts_with("/rw/rapid/tasks/") {
        task(&mut c, &call)
    } else {
        no_such_resource(&call)
    };
    drop(c);
    write_outcome(outcome, version, json, &path)
}

/// `/logout`: the session ends, and the mastership it held with it.
fn logout(c: &mut AbbState, call: &Call<'_>, sessions: &Mutex<Sessions>) -> Outcome {
    match (call.method, call.resource, call.action) {
        ("GET", "/logout", _) => {
            sessions
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .live
                .remove(call.session);
            if c.mastership.as_deref() == Some(call.session) {
                c.mastership = None;
            }
            if c.motion_mastership.as_deref() == Some(call.session) {
                c.motion_mastership = None;
            }
            Outcome::NoContent
        }
        _ => no_such_resource(call),
    }
}

/// `/rw/system` and the panel: the controller state (motors on and off) and the mode.
fn system_and_panel(c: &mut AbbState, call: &Call<'_>) -> Outcome {
    match (call.method, call.resource, call.action) {
        ("GET", "/rw/system", _) => Outcome::States(vec![entry(
            call.version.system_class(),
            "system",
            &[
                ("name", "tsloc-sim".into()),
                (
                    "rwversion",
                    crate::abb::robotware_version(call.version).into(),
                ),
                ("sysid", "{00000000-0000-0000-0000-000000000000}".into()),
                (
                    "rwversionname",
                    crate::abb::robotware_version(call.version).into(),
                ),
            ],
        )]),
        ("GET", "/rw/panel/ctrlstate", _) | ("GET", "/rw/panel/ctrl-state", _) => {
            Outcome::States(vec![entry(
                "pnl-ctrlstate",
                if call.version == RwsVersion::V1 {
                    "ctrlstate"
                } else {
                    "ctrl-state"
                },
                &[("ctrlstate", c.controller_state.name().into())],
            )])
        }
        ("POST", "/rw/panel/ctrlstate", Some("setctrlstate"))
        | ("POST", "/rw/panel/ctrl-state", None) => {
            match (call.f("ctrl-state").as_deref(), c.operation_mode) {
                (Some("motoron"), OperationMode::Auto) => {
                    c.controller_state = ControllerState::MotorOn;
                    Outcome::NoContent
                }
                (Some("motoron"), _) => {
                    not_allowed("motors can be switched on remotely only in AUTO")
                }
                (Some("motoroff"), _) => {
                    c.controller_state = ControllerState::MotorOff;
                    c.running = false;
                    Outcome::NoContent
                }
                _ => Outcome::Error(
                    400,
                    E_VALUE,
                    "ctrl-state must be motoron or motoroff".into(),
                ),
            }
        }
        ("GET", "/rw/panel/opmode", _) => Outcome::States(vec![entry(
            "pnl-opmode",
            "opmode",
            &[("opmode", c.operation_mode.name().into())],
        )]),
        _ => no_such_resource(call),
    }
}

/// `/rw/rapid/execution`: RAPID's state, start, stop and the program pointer's reset.
fn execution(c: &mut AbbState, call: &Call<'_>) -> Outcome {
    match (call.method, call.resource, call.action) {
        ("GET", "/rw/rapid/execution", None) => Outcome::States(vec![entry(
            "rap-execution",
            "execution",
            &[
                (
                    "ctrlexecstate",
                    if c.running { "running" } else { "stopped" }.into(),
                ),
                ("cycle", "forever".into()),
            ],
        )]),
        ("POST", "/rw/rapid/execution", Some("start")) => {
            if !may_write(c, call.session) {
                mastership_held()
            } else if c.operation_mode != OperationMode::Auto {
                not_allowed("Operation not allowed in current operating mode")
            } else if c.controller_state != ControllerState::MotorOn {
                not_allowed("Operation not allowed: motors are off")
            } else if c.program_pointer.is_none() {
                not_allowed("no program pointer in task T_ROB1: reset it or set it to a routine")
            } else {
                c.running = true;
                Outcome::NoContent
            }
        }
        ("POST", "/rw/rapid/execution", Some("stop")) => {
            if !may_write(c, call.session) {
                mastership_held()
            } else {
                crate::abb::controller::halt(c);
                Outcome::NoContent
            }
        }
        ("POST", "/rw/rapid/execution", Some("resetpp")) => {
            if c.running {
                not_allowed("RAPID is running")
            } else {
                c.program_pointer = Some(crate::abb::program::MAIN.into());
                Outcome::NoContent
            }
        }
        _ => no_such_resource(call),
    }
}

/// The mastership resources: request and release.
fn mastership_resource(c: &mut AbbState, call: &Call<'_>) -> Outcome {
    match (call.method, call.resource, call.action) {
        ("POST", p, Some(act @ ("request" | "release")))
            if mastership_domain(call.version, p).is_some() =>
        {
            let domain = mastership_domain(call.version, p).unwrap_or(Domain::All);
            mastership(c, call.session, domain, act == "request")
        }
        _ => no_such_resource(call),
    }
}

/// The motion system: the TCP (robtarget, with a tool) and the joints.
fn motion_system(c: &mut AbbState, call: &Call<'_>) -> Outcome {
    match (call.method, call.resource, call.action) {
        ("GET", p, _) if p.starts_with("/rw/motionsystem/mechunits/ROB_1/robtarget") => {
            let tool = call.q("tool").unwrap_or("tool0");
            match tool {
                "tool0" | rapid::TOOL => {
                    // tool0 is the flange; the prism is tsloc_prism's frame on it.
                    let (pos, quat) = if tool == rapid::TOOL {
                        reported_pose(c)
                    } else {
                        crate::abb::controller::flange_pose(c)
                    };
                    let mut fields: Vec<(&str, String)> = vec![
                        ("x", format!("{:.3}", pos[0] * 1e3)),
                        ("y", format!("{:.3}", pos[1] * 1e3)),
                        ("z", format!("{:.3}", pos[2] * 1e3)),
                        ("q1", format!("{:.7}", quat[0])),
                        ("q2", format!("{:.7}", quat[1])),
                        ("q3", format!("{:.7}", quat[2])),
                        ("q4", format!("{:.7}", quat[3])),
                        ("cf1", "0".into()),
                        ("cf4", "0".into()),
                        ("cf6", "0".into()),
                        ("cfx", "0".into()),
                    ];
                    for k in ["eaxa", "eaxb", "eaxc", "eaxd", "eaxe", "eaxf"] {
                        fields.push((k, "9E+09".into()));
                    }
                    Outcome::States(vec![entry("ms-robtargets", "ROB_1", &fields)])
                }
                other => Outcome::Error(400, E_NOT_FOUND, format!("tool {other} not found")),
            }
        }
        ("GET", "/rw/motionsystem/mechunits/ROB_1/jointtarget", _) => {
            let (pos, quat) = reported_pose(c);
            let j = approximate_joints(pos, quat);
            let mut fields: Vec<(&str, String)> =
                ["rax_1", "rax_2", "rax_3", "rax_4", "rax_5", "rax_6"]
                    .iter()
                    .zip(j)
                    .map(|(k, v)| (*k, format!("{v}")))
                    .collect();
            for k in ["eax_a", "eax_b", "eax_c", "eax_d", "eax_e", "eax_f"] {
                fields.push((k, "9E+09".into()));
            }
            Outcome::States(vec![entry("ms-jointtarget", "ROB_1", &fields)])
        }
        _ => no_such_resource(call),
    }
}

/// The event log, newest first.
fn event_log(c: &mut AbbState, call: &Call<'_>) -> Outcome {
    match (call.method, call.resource, call.action) {
        ("GET", p, _) if p == "/rw/elog/0" || p == "/rw/elog/0/" => Outcome::States(
            c.elog
                .iter()
                .rev()
                .map(|m| {
                    entry(
                        "elog-message-li",
                        &format!("/rw/elog/0/{}", m.seqnum),
                        &[
                            ("msgtype", m.msgtype.to_string()),
                            ("code", m.code.to_string()),
                            ("tstamp", "2026-12-18 T  10:00:00".into()),
                            ("title", m.title.clone()),
                            ("desc", m.description.clone()),
                            ("conseqs", String::new()),
                            ("causes", String::new()),
                            ("actions", String::new()),
                            ("argc", "0".into()),
                        ],
                    )
                })
                .collect(),
        ),
        _ => no_such_resource(call),
    }
}

/// The file service: files in HOME written and read.
fn file_service(c: &mut AbbState, call: &Call<'_>) -> Outcome {
    match (call.method, call.resource, call.action) {
        ("PUT", p, _) if p.starts_with("/fileservice/") => match home_file(p) {
            Some(name) => {
                c.files.insert(name.to_string(), call.request.body.clone());
                Outcome::NoContent
            }
            None => Outcome::Error(404, E_NOT_FOUND, format!("{p}: no such directory")),
        },
        ("GET", p, _) if p.starts_with("/fileservice/") => {
            match home_file(p).and_then(|name| c.files.get(name)) {
                Some(b) => Outcome::Bytes(b.clone()),
                None => Outcome::Error(404, E_NOT_FOUND, format!("{p} not found")),
            }
        }
        _ => no_such_resource(call),
    }
}

/// Task T_ROB1: the program pointer set to a routine, a module loaded.
fn task(c: &mut AbbState, call: &Call<'_>) -> Outcome {
    match (call.method, call.resource, call.action) {
        ("POST", "/rw/rapid/tasks/T_ROB1/pcp", Some(a)) if a == pp_routine_action(call.version) => {
            let (module, routine) = (
                call.f("module").unwrap_or_default(),
                call.f("routine").unwrap_or_default(),
            );
            let exists = (module == crate::abb::program::MAIN_MODULE
                && routine == crate::abb::program::MAIN)
                || c.server_module
                    .as_ref()
                    .is_some_and(|m| m.name == module && m.routines.contains(&routine));
            if !may_write(c, call.session) {
                mastership_held()
            } else if c.running {
                not_allowed("RAPID is running")
            } else if !exists {
                Outcome::Error(
                    400,
                    E_NOT_FOUND,
                    format!("routine {module}/{routine} not found"),
                )
            } else {
                c.program_pointer = Some(routine);
                Outcome::NoContent
            }
        }
        ("POST", "/rw/rapid/tasks/T_ROB1", Some("loadmod")) => {
            let path = call.f("modulepath").unwrap_or_default();
            let file = home_module(&path);
            let source = file
                .and_then(|f| c.files.get(f))
                .map(|b| String::from_utf8_lossy(b).into_owned());
            match source {
                _ if !may_write(c, call.session) => mastership_held(),
                _ if c.running => not_allowed("RAPID must be stopped to load a module"),
                _ if file.is_none() => Outcome::Error(
                    400,
                    E_NOT_FOUND,
                    format!("modulepath {path:?}: give $HOME/<file>"),
                ),
                Some(s) => match crate::abb::program::read_module(&s) {
                    Ok(m) if m.name == rapid::MODULE => {
                        c.data = crate::abb::controller::module_defaults(&s);
                        c.module_loaded = true;
                        c.server_module = Some(m);
                        // The replaced module's stream and program pointer go with it.
                        c.egm_stream = None;
                        if c.program_pointer.as_deref() != Some(crate::abb::program::MAIN) {
                            c.program_pointer = None;
                        }
                        Outcome::NoContent
                    }
                    Ok(m) => {
                        Outcome::Error(400, E_VALUE, format!("{} is not {}", m.name, rapid::MODULE))
                    }
                    Err(e) => Outcome::Error(400, E_VALUE, e.to_string()),
                },
                None => Outcome::Error(404, E_NOT_FOUND, format!("{path} not found")),
            }
        }
        _ => no_such_resource(call),
    }
}

/// Whether `session` may write: it holds mastership, or nobody does (implicit mastership).
fn may_write(c: &AbbState, session: &str) -> bool {
    c.mastership.as_deref().is_none_or(|m| m == session)
}

/// Whether a request's body (if any) is typed with RWS 2.0's versioned media types.
fn versioned_body(request: &Request) -> bool {
    match request.headers.get("content-type") {
        Some(t) => t.replace(' ', "").to_ascii_lowercase().ends_with(";v=2.0"),
        None => request.body.is_empty(),
    }
}

/// The file a file-service path names in HOME (`/fileservice/$HOME/<file>`, the environment
/// variable in any case, as the RWS 1.0 manual's `$home` samples and ABB's SDK `$HOME` write
/// it); other directories are not served.
fn home_file(path: &str) -> Option<&str> {
    let rest = path.strip_prefix("/fileservice/")?;
    let (dir, name) = rest.split_once('/')?;
    (dir.eq_ignore_ascii_case("$home") && !name.is_empty() && !name.contains('/')).then_some(name)
}

/// The file a `modulepath` names in HOME (`$HOME/<file>`, any case); RWS takes no other
/// form (not RAPID's `HOME:/…` device syntax).
fn home_module(path: &str) -> Option<&str> {
    let (dir, name) = path.split_once('/')?;
    (dir.eq_ignore_ascii_case("$home") && !name.is_empty() && !name.contains('/')).then_some(name)
}

/// The action that sets the program pointer to a routine: RWS 1.0 `?action=set-pp-routine`
/// (the manual's `rapid_task_pcp` page), RWS 2.0 `…/pcp/routine` (ABB's OmniCore SDK).
fn pp_routine_action(version: RwsVersion) -> &'static str {
    match version {
        RwsVersion::V1 => "set-pp-routine",
        RwsVersion::V2 => "routine",
    }
}

/// A mastership domain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Domain {
    /// RAPID's (RWS 1.0 `rapid`, RWS 2.0 `edit`): symbol writes, loads, the program pointer.
    Rapid,
    /// Motion: held by the running program itself.
    Motion,
    /// Every domain (`/rw/mastership` itself).
    All,
}

/// The domain a mastership resource names in `version`; `None` for one it does not have.
fn mastership_domain(version: RwsVersion, resource: &str) -> Option<Domain> {
    match (version, resource) {
        (_, "/rw/mastership") => Some(Domain::All),
        (RwsVersion::V1, "/rw/mastership/rapid") | (RwsVersion::V2, "/rw/mastership/edit") => {
            Some(Domain::Rapid)
        }
        (_, "/rw/mastership/motion") => Some(Domain::Motion),
        _ => None,
    }
}

/// Requests or releases mastership of `domain` for `session`: refused while another client
/// holds it, and motion (or every domain) refused while RAPID runs.
fn mastership(c: &mut AbbState, session: &str, domain: Domain, request: bool) -> Outcome {
    let rapid = matches!(domain, Domain::Rapid | Domain::All);
    let motion = matches!(domain, Domain::Motion | Domain::All);
    if !request {
        if rapid && c.mastership.as_deref() == Some(session) {
            c.mastership = None;
        }
        if motion && c.motion_mastership.as_deref() == Some(session) {
            c.motion_mastership = None;
        }
        return Outcome::NoContent;
    }
    let held_by_other = |m: &Option<String>| m.as_deref().is_some_and(|m| m != session);
    if c.fault == Some(crate::abb::AbbFault::MastershipRefused)
        || (rapid && held_by_other(&c.mastership))
        || (motion && held_by_other(&c.motion_mastership))
    {
        return Outcome::Error(
            403,
            E_MASTERSHIP,
            "Mastership is held by another client (RobotStudio or the FlexPendant)".into(),
        );
    }
    if motion && c.running {
        return Outcome::Error(
            403,
            E_MASTERSHIP,
            "motion mastership is held by the running RAPID program".into(),
        );
    }
    if rapid {
        c.mastership = Some(session.into());
    }
    if motion {
        c.motion_mastership = Some(session.into());
    }
    Outcome::NoContent
}

/// A RAPID symbol: `RAPID/<task>/<module>/<name>` or `RAPID/<task>/<name>` (a task-global
/// PERS), read or set.
fn symbol(
    c: &mut AbbState,
    session: &str,
    method: &str,
    path: &str,
    version: RwsVersion,
    form: &dyn Fn(&str) -> Option<String>,
) -> Outcome {
    let rest = match version {
        RwsVersion::V1 => path.strip_prefix("/rw/rapid/symbol/data/"),
        RwsVersion::V2 => path
            .strip_prefix("/rw/rapid/symbol/")
            .and_then(|r| r.strip_suffix("/data")),
    };
    let Some(rest) = rest else {
        return Outcome::Error(404, E_NOT_FOUND, format!("{path}: no such resource"));
    };
    let parts: Vec<&str> = rest.split('/').collect();
    let name = match parts.as_slice() {
        ["RAPID", "T_ROB1", rapid::MODULE, name] | ["RAPID", "T_ROB1", name] => *name,
        _ => return Outcome::Error(400, E_NOT_FOUND, format!("symbol {rest} not found")),
    };
    if !c.module_loaded || !c.data.contains_key(name) {
        return Outcome::Error(400, E_NOT_FOUND, format!("symbol {rest} not found"));
    }
    match method {
        "GET" => Outcome::States(vec![entry(
            "rap-data",
            rest,
            &[("value", c.data[name].clone())],
        )]),
        "POST" => {
            let Some(value) = form("value") else {
                return Outcome::Error(400, E_VALUE, "no value given".into());
            };
            if !may_write(c, session) {
                return mastership_held();
            }
            if !valid_literal(name, &value) {
                return Outcome::Error(
                    400,
                    E_VALUE,
                    format!("{value:?} is not a {}", data_type(name)),
                );
            }
            let value = match data_type(name) {
                "num" => rapid::parse_num(&value).map_or(value, format_num),
                _ => value,
            };
            c.data.insert(name.to_string(), value);
            Outcome::NoContent
        }
        _ => Outcome::Error(
            405,
            E_NOT_ALLOWED,
            format!("{method} not allowed on a symbol"),
        ),
    }
}
