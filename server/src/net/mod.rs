//! The listening socket, bounded so that no anonymous client can exhaust the server (issue 21):
//! a cap on concurrent connections per client address and in all (beyond them a connection
//! is closed as soon as it is accepted), a deadline for a connection's first request head
//! (slowloris: one header line every few seconds never completes a request) and an idle
//! timeout on every connection (the telemetry WebSocket pings its clients, so a live socket
//! is never idle). Under TLS ([`tls::TlsListener`]) the same caps and deadlines apply, the
//! handshake counting against the first request's deadline.

pub mod certificate;
pub mod tls;

use std::collections::HashMap;
use std::future::Future;
use std::io;
use std::net::{IpAddr, SocketAddr};
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::time::{Instant, Sleep};

/// Concurrent connections from one client address at most (a clinic behind one NAT shares
/// an address: dozens of tablets with a few connections each).
pub const MAX_CONNECTIONS_PER_ADDRESS: usize = 256;
/// Concurrent connections in all at most (well under the process's 20 000 file descriptors:
/// the database, the devices and the loops need theirs).
pub const MAX_CONNECTIONS: usize = 8192;
/// A connection must have sent its first complete request head within this, from accept.
pub const HEADER_READ_TIMEOUT: Duration = Duration::from_secs(10);
/// A connection that sends nothing for this long is closed (keep-alive and WebSocket alike).
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(60);

#[derive(Debug, Default)]
struct Counts {
    total: usize,
    by_address: HashMap<IpAddr, usize>,
}

/// A TCP listener that admits connections within the caps (see the module docs).
#[derive(Debug)]
pub struct GuardedListener {
    inner: TcpListener,
    counts: Arc<Mutex<Counts>>,
    /// Connections closed at accept since the last warning.
    refused: u64,
    last_warning: Option<Instant>,
}

impl GuardedListener {
    pub fn new(inner: TcpListener) -> Self {
        Self {
            inner,
            counts: Arc::default(),
            refused: 0,
            last_warning: None,
        }
    }

    fn admit(&self, address: IpAddr) -> Option<Slot> {
        let mut c = self.counts.lock().unwrap_or_else(|p| p.into_inner());
        let mine = c.by_address.get(&address).copied().unwrap_or(0);
        if c.total >= MAX_CONNECTIONS || mine >= MAX_CONNECTIONS_PER_ADDRESS {
            return None;
        }
        c.total += 1;
        *c.by_address.entry(address).or_default() += 1;
        Some(Slot {
            counts: self.counts.clone(),
            address,
        })
    }

    fn note_refusal(&mut self, address: IpAddr) {
        self.refused += 1;
        let now = Instant::now();
        // One line every 10 s at most: a flood must not fill the log either.
        if self
            .last_warning
            .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(10))
        {
            tracing::warn!(%address, refused = self.refused, "connection limit reached; closing new connections");
            self.last_warning = Some(now);
            self.refused = 0;
        }
    }
}

impl GuardedListener {
    /// The next connection within the caps, with its place under them.
    async fn accept_admitted(&mut self) -> (TcpStream, Slot, SocketAddr) {
        loop {
            let (stream, address) = axum::serve::Listener::accept(&mut self.inner).await;
            match self.admit(address.ip()) {
                Some(slot) => return (stream, slot, address),
                None => {
                    self.note_refusal(address.ip());
                    drop(stream);
                }
            }
        }
    }
}

impl axum::serve::Listener for GuardedListener {
    type Io = GuardedStream<TcpStream>;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        let (stream, slot, address) = self.accept_admitted().await;
        let deadline = Instant::now() + HEADER_READ_TIMEOUT;
        (GuardedStream::new(stream, slot, deadline), address)
    }

    fn local_addr(&self) -> io::Result<Self::Addr> {
        self.inner.local_addr()
    }
}

/// A connection's place under the caps, given back when the connection ends.
#[derive(Debug)]
pub struct Slot {
    counts: Arc<Mutex<Counts>>,
    address: IpAddr,
}

impl Drop for Slot {
    fn drop(&mut self) {
        let mut c = self.counts.lock().unwrap_or_else(|p| p.into_inner());
        c.total = c.total.saturating_sub(1);
        if let Some(n) = c.by_address.get_mut(&self.address) {
            *n -= 1;
            if *n == 0 {
                c.by_address.remove(&self.address);
            }
        }
    }
}

/// An admitted connection (plain TCP, or TLS over it): reads fail with `TimedOut` past the
/// first request's deadline or after [`IDLE_TIMEOUT`] without a byte.
#[derive(Debug)]
pub struct GuardedStream<S> {
    inner: S,
    _slot: Slot,
    /// The first request head is complete (`\r\n\r\n` seen).
    head_seen: bool,
    /// The last bytes read, to find `\r\n\r\n` across reads.
    tail: [u8; 3],
    head_deadline: Instant,
    timer: Pin<Box<Sleep>>,
}

impl<S> GuardedStream<S> {
    /// `head_deadline`: when the first request head must be complete (from accept).
    fn new(inner: S, slot: Slot, head_deadline: Instant) -> Self {
        Self {
            inner,
            _slot: slot,
            head_seen: false,
            tail: [0; 3],
            head_deadline,
            timer: Box::pin(tokio::time::sleep_until(head_deadline)),
        }
    }

    /// The deadline now: the head's until it is seen, then the idle one from the last read.
    fn rearm(&mut self, read_something: bool) {
        let deadline = if self.head_seen {
            Instant::now() + IDLE_TIMEOUT
        } else if read_something {
            self.head_deadline.min(Instant::now() + IDLE_TIMEOUT)
        } else {
            return;
        };
        self.timer.as_mut().reset(deadline);
    }

    fn scan_for_head_end(&mut self, bytes: &[u8]) {
        if self.head_seen || bytes.is_empty() {
            return;
        }
        let mut window = [0u8; 4];
        window[..3].copy_from_slice(&self.tail);
        for &b in bytes {
            window.rotate_left(1);
            window[3] = b;
            if &window == b"\r\n\r\n" {
                self.head_seen = true;
                return;
            }
        }
        self.tail.copy_from_slice(&window[1..]);
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for GuardedStream<S> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = &mut *self;
        let before = buf.filled().len();
        match Pin::new(&mut this.inner).poll_read(cx, buf) {
            Poll::Ready(Ok(())) => {
                let new = &buf.filled()[before..];
                this.scan_for_head_end(new);
                this.rearm(!new.is_empty());
                Poll::Ready(Ok(()))
            }
            Poll::Ready(Err(e)) => Poll::Ready(Err(e)),
            Poll::Pending => match this.timer.as_mut().poll(cx) {
                Poll::Ready(()) => Poll::Ready(Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    if this.head_seen {
                        "connection idle too long"
                    } else {
                        "request head not complete in time"
                    },
                ))),
                Poll::Pending => Poll::Pending,
            },
        }
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for GuardedStream<S> {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    /// Reads until the stream fails; its error's kind.
    async fn read_until_error(mut stream: GuardedStream<TcpStream>) -> io::ErrorKind {
        let mut buf = [0u8; 64];
        loop {
            match stream.read(&mut buf).await {
                Ok(0) => panic!("closed"),
                Ok(_) => continue,
                Err(e) => return e.kind(),
            }
        }
    }

    async fn pair() -> (GuardedListener, SocketAddr) {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let a = l.local_addr().unwrap();
        (GuardedListener::new(l), a)
    }

    #[tokio::test]
    async fn an_address_over_its_cap_is_closed_at_once_and_others_are_admitted() {
        let (listener, _) = pair().await;
        let a: IpAddr = "10.0.0.1".parse().unwrap();
        let slots: Vec<_> = (0..MAX_CONNECTIONS_PER_ADDRESS)
            .map(|_| listener.admit(a).expect("within the cap"))
            .collect();
        assert!(listener.admit(a).is_none());
        assert!(listener.admit("10.0.0.2".parse().unwrap()).is_some());
        drop(slots);
        assert!(listener.admit(a).is_some(), "slots are given back");
    }

    #[tokio::test(start_paused = true)]
    async fn a_request_head_that_never_completes_times_out() {
        let (mut listener, address) = pair().await;
        let client = tokio::spawn(async move {
            let mut c = TcpStream::connect(address).await.unwrap();
            // One header line every 4 s: each read resets nothing but the idle timer.
            for _ in 0..5 {
                c.write_all(b"X-Slow: 1\r\n").await.unwrap();
                tokio::time::sleep(Duration::from_secs(4)).await;
            }
            c
        });
        let (stream, _) = axum::serve::Listener::accept(&mut listener).await;
        let started = Instant::now();
        assert_eq!(read_until_error(stream).await, io::ErrorKind::TimedOut);
        let waited = started.elapsed();
        assert!(
            waited >= HEADER_READ_TIMEOUT - Duration::from_millis(10)
                && waited < HEADER_READ_TIMEOUT + Duration::from_secs(1),
            "{waited:?}"
        );
        drop(client);
    }

    #[tokio::test(start_paused = true)]
    async fn after_a_complete_head_only_silence_times_out() {
        let (mut listener, address) = pair().await;
        let client = tokio::spawn(async move {
            let mut c = TcpStream::connect(address).await.unwrap();
            c.write_all(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")
                .await
                .unwrap();
            tokio::time::sleep(Duration::from_secs(30)).await;
            c.write_all(b"more").await.unwrap();
            tokio::time::sleep(Duration::from_secs(120)).await;
            c
        });
        let (stream, _) = axum::serve::Listener::accept(&mut listener).await;
        let started = Instant::now();
        assert_eq!(read_until_error(stream).await, io::ErrorKind::TimedOut);
        // 30 s to the second write, then the idle timeout.
        let waited = started.elapsed();
        assert!(
            waited >= Duration::from_secs(30) + IDLE_TIMEOUT - Duration::from_millis(10),
            "{waited:?}"
        );
        drop(client);
    }
}
