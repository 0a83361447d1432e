//! What a resource answers ([`Outcome`]) and how it is written: JSON as each RWS generation
//! shapes it, or RWS 1.0's default XHTML; RobotWare's error codes.

use serde_json::{Map, Value, json};
use tsloc_robot::abb::rws::RwsVersion;

use super::Reply;

/// What a route answers before it is written out.
pub(super) enum Outcome {
    /// State entries (`_type`, `_title` and fields), for `base` (the resource's self link).
    States(Vec<Map<String, Value>>),
    /// Done, nothing to say.
    NoContent,
    /// A file's bytes.
    Bytes(Vec<u8>),
    /// An error: HTTP status, RobotWare code, message.
    Error(u16, i64, String),
}

pub(super) fn entry(kind: &str, title: &str, fields: &[(&str, String)]) -> Map<String, Value> {
    let mut m = Map::new();
    m.insert("_type".into(), Value::String(kind.into()));
    m.insert("_title".into(), Value::String(title.into()));
    for (k, v) in fields {
        m.insert((*k).into(), Value::String(v.clone()));
    }
    m
}

/// RobotWare's error for an operation refused in the current state.
pub(super) const E_NOT_ALLOWED: i64 = -1073445865;
/// A resource that does not exist.
pub(super) const E_NOT_FOUND: i64 = -1073442798;
/// Mastership held by someone else.
pub(super) const E_MASTERSHIP: i64 = -1073447928;
/// A value RAPID cannot take.
pub(super) const E_VALUE: i64 = -1073442793;

pub(super) fn not_allowed(why: &str) -> Outcome {
    Outcome::Error(400, E_NOT_ALLOWED, why.into())
}

/// The refusal of a write while another client holds mastership.
pub(super) fn mastership_held() -> Outcome {
    Outcome::Error(
        403,
        E_MASTERSHIP,
        "mastership is held by another client".into(),
    )
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Writes an outcome: JSON as each generation shapes it, or RWS 1.0's default XHTML.
pub(super) fn write_outcome(
    outcome: Outcome,
    version: RwsVersion,
    json: bool,
    path: &str,
) -> Reply {
    let content_type = match (version, json) {
        (RwsVersion::V2, _) => "application/hal+json;v=2.0",
        (RwsVersion::V1, true) => "application/json",
        (RwsVersion::V1, false) => "application/xhtml+xml",
    };
    let base = format!("{}/", path.trim_end_matches('/'));
    let (status, body) = match outcome {
        Outcome::NoContent => (204, Vec::new()),
        Outcome::Bytes(b) => {
            return Reply {
                status: 200,
                headers: vec![("Content-Type".into(), "application/octet-stream".into())],
                body: b,
            };
        }
        Outcome::States(states) if json => {
            let list = Value::Array(states.into_iter().map(Value::Object).collect());
            let doc = match version {
                RwsVersion::V1 => {
                    json!({"_links": {"base": {"href": base}}, "_embedded": {"_state": list}})
                }
                RwsVersion::V2 => json!({"_links": {"base": {"href": base}}, "state": list}),
            };
            (200, doc.to_string().into_bytes())
        }
        Outcome::States(states) => {
            let mut items = String::new();
            for s in states {
                let kind = s.get("_type").and_then(Value::as_str).unwrap_or("");
                let title = s.get("_title").and_then(Value::as_str).unwrap_or("");
                items.push_str(&format!(
                    "<li class=\"{}\" title=\"{}\">",
                    escape(kind),
                    escape(title)
                ));
                for (k, v) in &s {
                    if !k.starts_with('_') {
                        items.push_str(&format!(
                            "<span class=\"{}\">{}</span>",
                            escape(k),
                            escape(v.as_str().unwrap_or(""))
                        ));
                    }
                }
                items.push_str("</li>");
            }
            let doc = format!(
                "<?xml version=\"1.0\" encoding=\"utf-8\"?><html xmlns=\"http://www.w3.org/1999/xhtml\"><head><base href=\"{}\"/></head><body><div class=\"state\"><ul>{items}</ul></div></body></html>",
                escape(&base)
            );
            (200, doc.into_bytes())
        }
        Outcome::Error(status, code, msg) => {
            let status_doc = json!({"code": code, "msg": msg});
            let doc = match version {
                RwsVersion::V1 => {
                    json!({"_links": {"base": {"href": base}}, "_embedded": {"status": status_doc}})
                }
                RwsVersion::V2 => json!({"_links": {"base": {"href": base}}, "status": status_doc}),
            };
            let ct = match version {
                RwsVersion::V1 => "application/json",
                RwsVersion::V2 => "application/hal+json;v=2.0",
            };
            return Reply {
                status,
                headers: vec![("Content-Type".into(), ct.into())],
                body: doc.to_string().into_bytes(),
            };
        }
    };
    Reply {
        status,
        headers: vec![("Content-Type".into(), content_type.into())],
        body,
    }
}
