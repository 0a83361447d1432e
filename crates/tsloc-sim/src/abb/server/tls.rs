//! The RWS 2.0 server's TLS: a self-signed certificate made at start, as an OmniCore makes
//! its own, and its SHA-256 fingerprint for the client to pin.

use std::io;
use std::sync::Arc;

use sha2::{Digest as _, Sha256};

/// A server certificate and its fingerprint.
pub struct Tls {
    /// rustls' server configuration.
    pub config: Arc<rustls::ServerConfig>,
    /// SHA-256 of the certificate, colon-separated upper-case hex.
    pub fingerprint: String,
}

/// Makes a self-signed certificate for `host` (and `localhost`, 127.0.0.1), as an OmniCore
/// makes its own.
pub fn self_signed(host: &str) -> io::Result<Tls> {
    let mut names = vec!["localhost".to_string(), "127.0.0.1".to_string()];
    if !names.iter().any(|n| n == host) {
        names.push(host.to_string());
    }
    let cert = rcgen::generate_simple_self_signed(names).map_err(io::Error::other)?;
    let der = cert.cert.der().to_vec();
    let fingerprint = Sha256::digest(&der)
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect::<Vec<_>>()
        .join(":");
    let key = rustls::pki_types::PrivateKeyDer::Pkcs8(rustls::pki_types::PrivatePkcs8KeyDer::from(
        cert.signing_key.serialize_der(),
    ));
    // ring builds with a C compiler alone; see the client.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = rustls::ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(io::Error::other)?
        .with_no_client_auth()
        .with_single_cert(vec![rustls::pki_types::CertificateDer::from(der)], key)
        .map_err(io::Error::other)?;
    Ok(Tls {
        config: Arc::new(config),
        fingerprint,
    })
}
