//! The simulated controller's web server: HTTP/1.1 with kept-alive connections, plain for
//! RWS 1.0 and TLS (`tls`, [`self_signed`]) for RWS 2.0; each request authenticated (`auth`),
//! routed to its resource (`routes`) and its outcome written in the generation's
//! representation (`outcome`).

mod auth;
mod outcome;
mod routes;
mod tls;

use std::io::{self, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use tsloc_robot::abb::http::{HttpError, MessageReader, Request, write_response};

pub use auth::Auth;
use auth::{Sessions, authenticate};
pub use tls::{Tls, self_signed};

use super::{Shared, lock};

/// Starts the thread that accepts connections and serves each on its own thread.
pub fn spawn_listener(
    listener: TcpListener,
    state: Shared,
    auth: Auth,
    tls: Option<Arc<rustls::ServerConfig>>,
) -> JoinHandle<()> {
    let sessions = Arc::new(Mutex::new(Sessions::default()));
    std::thread::spawn(move || {
        let _ = listener.set_nonblocking(true);
        let mut handlers: Vec<JoinHandle<()>> = Vec::new();
        loop {
            let (shutdown, dropped) = {
                let c = lock(&state);
                (c.shutdown, c.dropped)
            };
            if shutdown {
                break;
            }
            match listener.accept() {
                Ok((stream, _)) if dropped => drop(stream),
                Ok((stream, _)) => {
                    let _ = stream.set_nonblocking(false);
                    let (state, auth, tls, sessions) =
                        (state.clone(), auth.clone(), tls.clone(), sessions.clone());
                    handlers.push(std::thread::spawn(move || {
                        let _ = serve(stream, &state, &auth, tls, &sessions);
                    }));
                }
                Err(_) => std::thread::sleep(Duration::from_millis(2)),
            }
            handlers.retain(|h| !h.is_finished());
        }
        for h in handlers {
            let _ = h.join();
        }
    })
}

enum Conn {
    Plain(TcpStream),
    Tls(Box<rustls::StreamOwned<rustls::ServerConnection, TcpStream>>),
}

impl Conn {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self {
            Conn::Plain(s) => s.read(buf),
            Conn::Tls(s) => s.read(buf),
        }
    }

    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self {
            Conn::Plain(s) => s.write_all(bytes).and_then(|()| s.flush()),
            Conn::Tls(s) => s.write_all(bytes).and_then(|()| s.flush()),
        }
    }

    fn close(&mut self) {
        let tcp = match self {
            Conn::Plain(s) => &*s,
            Conn::Tls(s) => s.get_ref(),
        };
        let _ = tcp.shutdown(std::net::Shutdown::Both);
    }
}

fn serve(
    stream: TcpStream,
    state: &Shared,
    auth: &Auth,
    tls: Option<Arc<rustls::ServerConfig>>,
    sessions: &Mutex<Sessions>,
) -> io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_millis(50)))?;
    let mut conn = match tls {
        Some(config) => {
            let server = rustls::ServerConnection::new(config).map_err(io::Error::other)?;
            Conn::Tls(Box::new(rustls::StreamOwned::new(server, stream)))
        }
        None => Conn::Plain(stream),
    };
    let mut reader = MessageReader::request();
    let mut chunk = [0u8; 8192];
    // Bytes received and not yet given to the reader (after a request: the start of the
    // next one, which may be whole already).
    let mut received: Vec<u8> = Vec::new();
    loop {
        {
            let c = lock(state);
            if c.shutdown || c.dropped {
                conn.close();
                return Ok(());
            }
        }
        match reader.push_request(&std::mem::take(&mut received)) {
            Ok(Some((request, used))) => {
                received = reader.rest(used).to_vec();
                reader = MessageReader::request();
                let closes = request.headers.closes();
                let response = answer(&request, state, auth, sessions);
                if lock(state).dropped {
                    // The cable is out: the answer never arrives.
                    conn.close();
                    return Ok(());
                }
                conn.write_all(&response)?;
                if closes {
                    conn.close();
                    return Ok(());
                }
                continue;
            }
            Ok(None) => {}
            Err(e) => return refuse(&mut conn, e),
        }
        match conn.read(&mut chunk) {
            Ok(0) => return Ok(()),
            Ok(n) => received.extend_from_slice(&chunk[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) => {}
            Err(e) => return Err(e),
        }
    }
}

/// Answers a request that does not parse with 400 and closes the connection.
fn refuse(conn: &mut Conn, e: HttpError) -> io::Result<()> {
    let body = e.to_string();
    let _ = conn.write_all(&write_response(
        400,
        "Bad Request",
        &[("Connection", "close")],
        body.as_bytes(),
    ));
    conn.close();
    Ok(())
}

/// A response under construction.
struct Reply {
    status: u16,
    headers: Vec<(String, String)>,
    body: Vec<u8>,
}

fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        201 => "Created",
        204 => "No Content",
        400 => "Bad Request",
        401 => "Unauthorized",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        409 => "Conflict",
        _ => "Error",
    }
}

fn answer(request: &Request, state: &Shared, auth: &Auth, sessions: &Mutex<Sessions>) -> Vec<u8> {
    let version = lock(state).version;
    let reply = match authenticate(request, version, auth, sessions) {
        Err(reply) => reply,
        Ok((session, cookies)) => {
            let mut reply = routes::route(request, &session, state, version, sessions);
            if let Some(c) = cookies {
                reply.headers.extend(c);
            }
            reply
        }
    };
    lock(state).requests += 1;
    let headers: Vec<(&str, &str)> = reply
        .headers
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_str()))
        .collect();
    write_response(reply.status, reason(reply.status), &headers, &reply.body)
}
