//! HTTPS on the guarded listener. One port serves both: a connection whose first byte opens
//! a TLS handshake (record type 22) is handshaken; anything else is plain HTTP and gets a
//! `308 Permanent Redirect` to the same host, port and path over `https://`, then is closed
//! (so a bookmarked `http://` address still reaches the dashboard, and never in clear).
//!
//! Handshakes run concurrently inside the listener's `accept` (a slow client holds only its
//! own handshake, within its connection slot and the first request's deadline); axum gets
//! connections that are already decrypted, behind the same [`GuardedStream`] deadlines.

use std::future::Future;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;

use futures_util::StreamExt;
use futures_util::stream::FuturesUnordered;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::time::Instant;
use tokio_rustls::TlsAcceptor;
use tokio_rustls::server::TlsStream;

use super::{GuardedListener, GuardedStream, HEADER_READ_TIMEOUT, Slot};

/// The first byte of a TLS record carrying a handshake (RFC 8446 §5.1, `ContentType`).
const TLS_HANDSHAKE_RECORD: u8 = 22;
/// A plain request head longer than this is not read for a redirect.
const MAX_REDIRECT_HEAD_BYTES: usize = 8192;

type Handshake =
    Pin<Box<dyn Future<Output = Option<(GuardedStream<TlsStream<TcpStream>>, SocketAddr)>> + Send>>;

/// [`GuardedListener`] with TLS (see the module docs).
pub struct TlsListener {
    guard: GuardedListener,
    acceptor: TlsAcceptor,
    handshakes: FuturesUnordered<Handshake>,
}

impl std::fmt::Debug for TlsListener {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TlsListener")
            .field("guard", &self.guard)
            .field("handshakes", &self.handshakes.len())
            .finish_non_exhaustive()
    }
}

impl TlsListener {
    pub fn new(guard: GuardedListener, config: Arc<rustls::ServerConfig>) -> Self {
        Self {
            guard,
            acceptor: TlsAcceptor::from(config),
            handshakes: FuturesUnordered::new(),
        }
    }
}

impl axum::serve::Listener for TlsListener {
    type Io = GuardedStream<TlsStream<TcpStream>>;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        loop {
            tokio::select! {
                (stream, slot, address) = self.guard.accept_admitted() => {
                    self.handshakes.push(Box::pin(handshake(
                        stream,
                        slot,
                        address,
                        self.acceptor.clone(),
                    )));
                }
                Some(done) = self.handshakes.next(), if !self.handshakes.is_empty() => {
                    if let Some(connection) = done {
                        return connection;
                    }
                }
            }
        }
    }

    fn local_addr(&self) -> std::io::Result<Self::Addr> {
        axum::serve::Listener::local_addr(&self.guard)
    }
}

/// TLS for a connection, or a redirect for a plain one; `None` when the connection ends here.
async fn handshake(
    stream: TcpStream,
    slot: Slot,
    address: SocketAddr,
    acceptor: TlsAcceptor,
) -> Option<(GuardedStream<TlsStream<TcpStream>>, SocketAddr)> {
    let deadline = Instant::now() + HEADER_READ_TIMEOUT;
    let done = tokio::time::timeout_at(deadline, async move {
        let mut first = [0u8; 1];
        if stream.peek(&mut first).await.ok()? == 0 {
            return None;
        }
        if first[0] != TLS_HANDSHAKE_RECORD {
            redirect_to_https(stream).await;
            return None;
        }
        match acceptor.accept(stream).await {
            Ok(tls) => Some(tls),
            Err(e) => {
                tracing::debug!(%address, error = %e, "TLS handshake failed");
                None
            }
        }
    })
    .await
    .ok()
    .flatten()?;
    Some((GuardedStream::new(done, slot, deadline), address))
}

/// Reads a plain request's head and answers it with a redirect to `https://` (or 400 when it
/// names no usable host).
async fn redirect_to_https(mut stream: TcpStream) {
    let mut head = Vec::with_capacity(1024);
    let mut buf = [0u8; 1024];
    while !head.windows(4).any(|w| w == b"\r\n\r\n") && head.len() < MAX_REDIRECT_HEAD_BYTES {
        match stream.read(&mut buf).await {
            Ok(0) | Err(_) => return,
            Ok(n) => head.extend_from_slice(&buf[..n]),
        }
    }
    let response = match https_location(&head) {
        Some(location) => format!(
            "HTTP/1.1 308 Permanent Redirect\r\nLocation: {location}\r\nContent-Length: 0\r\n\
             Connection: close\r\n\r\n"
        ),
        None => "HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain\r\nContent-Length: 36\r\n\
                 Connection: close\r\n\r\nthis server speaks HTTPS; use https\n"
            .to_owned(),
    };
    let _ = stream.write_all(response.as_bytes()).await;
    let _ = stream.shutdown().await;
}

/// `https://{Host}{target}` for a plain request head, if its request line and `Host` header
/// are sound (a host of letters, digits, `.-:[]` only, so nothing can be injected into the
/// response; an origin-form target starting with `/`).
fn https_location(head: &[u8]) -> Option<String> {
    let head = std::str::from_utf8(head).ok()?;
    let mut lines = head.split("\r\n");
    let mut request_line = lines.next()?.split(' ');
    let (_method, target) = (request_line.next()?, request_line.next()?);
    if !target.starts_with('/') || target.bytes().any(|b| b.is_ascii_control()) {
        return None;
    }
    let host = lines
        .take_while(|l| !l.is_empty())
        .filter_map(|l| l.split_once(':'))
        .find(|(name, _)| name.trim().eq_ignore_ascii_case("host"))
        .map(|(_, value)| value.trim())?;
    let sound = !host.is_empty()
        && host.len() <= 255
        && host
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b".-:[]".contains(&b));
    sound.then(|| format!("https://{host}{target}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plain_request_is_sent_to_the_same_place_over_https() {
        assert_eq!(
            https_location(b"GET /api/v1/health?x=1 HTTP/1.1\r\nHost: clinic.local:8443\r\n\r\n")
                .as_deref(),
            Some("https://clinic.local:8443/api/v1/health?x=1")
        );
        assert_eq!(
            https_location(b"GET / HTTP/1.1\r\nhost: [::1]:8080\r\nAccept: */*\r\n\r\n").as_deref(),
            Some("https://[::1]:8080/")
        );
    }

    #[test]
    fn a_host_that_could_inject_or_mislead_is_refused() {
        for head in [
            &b"GET / HTTP/1.1\r\n\r\n"[..],
            b"GET / HTTP/1.1\r\nHost: evil.example/x\r\n\r\n",
            b"GET / HTTP/1.1\r\nHost: a@b\r\n\r\n",
            b"GET / HTTP/1.1\r\nHost: \r\n\r\n",
            b"GET http://other/ HTTP/1.1\r\nHost: a\r\n\r\n",
            b"\xff\xfe",
        ] {
            assert_eq!(
                https_location(head),
                None,
                "{:?}",
                String::from_utf8_lossy(head)
            );
        }
    }
}
