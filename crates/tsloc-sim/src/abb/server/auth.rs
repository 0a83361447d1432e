//! Who may ask: Digest (RWS 1.0) or Basic (RWS 2.0) authentication against the one user, and
//! the session cookies (`-http-session-`, `ABBCX`) RobotWare issues once a request passed.

use std::collections::HashMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use tsloc_robot::abb::auth::{ABB_REALM, DigestAnswer, DigestChallenge, parse_basic};
use tsloc_robot::abb::http::Request;
use tsloc_robot::abb::rws::RwsVersion;

use super::Reply;

/// The credentials accepted.
#[derive(Debug, Clone)]
pub struct Auth {
    /// User.
    pub user: String,
    /// Password.
    pub password: String,
}

/// Sessions and nonces of the server.
#[derive(Debug, Default)]
pub(super) struct Sessions {
    /// Session id → ABBCX value.
    pub(super) live: HashMap<String, u64>,
    /// Nonces issued.
    nonces: Vec<String>,
}

static COUNTER: AtomicU64 = AtomicU64::new(1);

fn token() -> String {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    format!(
        "{:016x}",
        (t ^ n.rotate_left(32)).wrapping_mul(0x9E37_79B9_7F4A_7C15)
    )
}

fn cookie(request: &Request, name: &str) -> Option<String> {
    request.headers.all("cookie").find_map(|c| {
        c.split(';').find_map(|pair| {
            let (k, v) = pair.split_once('=')?;
            (k.trim() == name).then(|| v.trim().to_string())
        })
    })
}

/// A header line to send.
type Header = (String, String);

/// The session a request belongs to, authenticating it: `Ok(session)`, or the 401 to send.
pub(super) fn authenticate(
    request: &Request,
    version: RwsVersion,
    auth: &Auth,
    sessions: &Mutex<Sessions>,
) -> Result<(String, Option<Vec<Header>>), Reply> {
    let mut s = sessions.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(id) = cookie(request, "-http-session-")
        && s.live.contains_key(&id)
    {
        return Ok((id, None));
    }
    let authorised = request
        .headers
        .get("authorization")
        .is_some_and(|h| match version {
            RwsVersion::V1 => DigestAnswer::parse(h).is_some_and(|a| {
                a.username == auth.user
                    && s.nonces.iter().any(|n| {
                        let challenge = DigestChallenge {
                            realm: ABB_REALM.into(),
                            nonce: n.clone(),
                            qop: Some("auth".into()),
                            opaque: None,
                            algorithm: None,
                        };
                        a.verify(&challenge, &auth.password, &request.method)
                    })
            }),
            RwsVersion::V2 => {
                parse_basic(h).is_some_and(|(u, p)| u == auth.user && p == auth.password)
            }
        });
    if authorised {
        let id = token();
        let abbcx = COUNTER.fetch_add(1, Ordering::Relaxed);
        s.live.insert(id.clone(), abbcx);
        let cookies = vec![
            (
                "Set-Cookie".to_string(),
                format!("-http-session-={id}; Path=/; httponly"),
            ),
            ("Set-Cookie".to_string(), format!("ABBCX={abbcx}; Path=/")),
        ];
        return Ok((id, Some(cookies)));
    }
    let challenge = match version {
        RwsVersion::V1 => {
            let nonce = token();
            s.nonces.push(nonce.clone());
            if s.nonces.len() > 64 {
                s.nonces.remove(0);
            }
            DigestChallenge {
                realm: ABB_REALM.into(),
                nonce,
                qop: Some("auth".into()),
                opaque: Some("799d5".into()),
                algorithm: Some("MD5".into()),
            }
            .header()
        }
        RwsVersion::V2 => format!("Basic realm=\"{ABB_REALM}\""),
    };
    Err(Reply {
        status: 401,
        headers: vec![
            ("WWW-Authenticate".into(), challenge),
            ("Content-Type".into(), "text/plain".into()),
        ],
        body: b"Access denied. Login required".to_vec(),
    })
}
