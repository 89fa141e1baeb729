//! The HTTP/1 connection loop, with the limits a public service needs and `axum::serve` does
//! not set: a deadline for a request's headers (which also ends idle keep-alive connections),
//! a deadline for its body, a deadline for a stalled response write, and a connection limit
//! below the process's file-descriptor limit, which [`raise_fd_limit`] raises at start-up.
//!
//! A connection over the limit is answered 503 with `Retry-After` and closed, so a client
//! learns why instead of waiting in the kernel's backlog. At shutdown the loop stops
//! accepting, asks every connection to finish its request in flight (hyper's graceful
//! shutdown closes idle ones at once), and drops what is left after the grace.

use super::error::ApiError;
use axum::body::Body;
use axum::extract::Request;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{ready, Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{watch, Semaphore};
use tokio::task::JoinSet;

/// What a connection may take, from the settings (`config::Limits`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConnectionLimits {
    /// From the connection's start, or the end of its last response, to the end of the next
    /// request's headers.
    pub header_timeout: Duration,
    /// From the end of the headers to the end of the body; also the longest a response write
    /// may wait for the client to read.
    pub body_timeout: Duration,
    /// Connections served at once.
    pub max_connections: usize,
}

/// File descriptors kept free of connections: the database's connections (API and workers),
/// checkpoint and output files, the log, the listener.
pub const RESERVED_FDS: u64 = 128;

/// Raises the soft limit on open files to the hard limit (at most 1 048 576) and returns the
/// limit in force. A service under the common default of 1024 would otherwise run out of file
/// descriptors at about a thousand connections, and then fail to open its own files.
pub fn raise_fd_limit() -> u64 {
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit and setrlimit read and write the one struct passed.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) != 0 {
            return 1024;
        }
        let wanted = limit.rlim_max.min(1 << 20);
        if wanted > limit.rlim_cur {
            let raised = libc::rlimit { rlim_cur: wanted, rlim_max: limit.rlim_max };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) == 0 {
                limit.rlim_cur = wanted;
            }
        }
    }
    limit.rlim_cur
}

/// The connection limit in force: the setting, or fewer where the file-descriptor limit
/// `fds` leaves less room after [`RESERVED_FDS`].
pub fn connection_limit(setting: usize, fds: u64) -> usize {
    let room = fds.saturating_sub(RESERVED_FDS).max(16);
    setting.min(usize::try_from(room).unwrap_or(usize::MAX))
}

/// Serves `router` on `listener` until `drain` turns true, then drains for at most `grace`.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    limits: ConnectionLimits,
    mut drain: watch::Receiver<bool>,
    grace: Duration,
) {
    let permits = Arc::new(Semaphore::new(limits.max_connections));
    let (closing, close_rx) = watch::channel(false);
    let mut connections = JoinSet::new();
    loop {
        tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((stream, _)) => {
                    let _ = stream.set_nodelay(true);
                    match permits.clone().try_acquire_owned() {
                        Ok(permit) => {
                            let (router, close_rx) = (router.clone(), close_rx.clone());
                            connections.spawn(async move {
                                connection(stream, router, limits, close_rx).await;
                                drop(permit);
                            });
                        }
                        Err(_) => {
                            connections.spawn(refuse(stream));
                        }
                    }
                }
                // Out of file descriptors (or another transient failure): wait for
                // connections to close rather than spin on accept.
                Err(e) => {
                    tracing::warn!(error = %e, "accepting a connection failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
            },
            Some(_) = connections.join_next(), if !connections.is_empty() => {}
            _ = drain.wait_for(|d| *d) => break,
        }
    }
    drop(listener);
    let _ = closing.send(true);
    let drained =
        tokio::time::timeout(grace, async { while connections.join_next().await.is_some() {} }).await;
    if drained.is_err() {
        tracing::warn!(
            open = connections.len(),
            grace_seconds = grace.as_secs_f64(),
            "connections still open at the end of the shutdown grace: closing them"
        );
        connections.shutdown().await;
    }
}

async fn connection(
    stream: TcpStream,
    router: Router,
    limits: ConnectionLimits,
    mut closing: watch::Receiver<bool>,
) {
    let io = TokioIo::new(WriteDeadline::new(stream, limits.body_timeout));
    let service = TowerToHyperService::new(router);
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder.timer(TokioTimer::new()).header_read_timeout(limits.header_timeout).keep_alive(true);
    let conn = builder.serve_connection(io, service);
    tokio::pin!(conn);
    tokio::select! {
        served = conn.as_mut() => {
            if let Err(e) = served {
                tracing::debug!(error = %e, "connection ended with an error");
            }
            return;
        }
        _ = closing.wait_for(|c| *c) => {}
    }
    conn.as_mut().graceful_shutdown();
    let _ = conn.await;
}

/// The answer to a connection over the limit: 503 with `Retry-After`, then close.
async fn refuse(mut stream: TcpStream) {
    const BODY: &str = "{\"error\":\"overloaded\",\"detail\":\"the server holds as many connections as it takes; retry in a second\"}";
    let response = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\nretry-after: 1\r\n\
         connection: close\r\ncontent-length: {}\r\n\r\n{BODY}",
        BODY.len()
    );
    let _ = tokio::time::timeout(Duration::from_secs(1), async {
        let _ = stream.write_all(response.as_bytes()).await;
        let _ = stream.shutdown().await;
    })
    .await;
}

/// Reads the whole request body within the body deadline (the extractors then find it in
/// memory): a client that sends its headers and then trickles or withholds the body gets 408
/// and its connection closed, instead of holding a connection and a request slot for ever.
pub async fn read_body(
    axum::extract::State(BodyRead { timeout, limit }): axum::extract::State<BodyRead>,
    req: Request,
    next: Next,
) -> Response {
    let (parts, body) = req.into_parts();
    match tokio::time::timeout(timeout, axum::body::to_bytes(body, limit)).await {
        Ok(Ok(bytes)) => next.run(Request::from_parts(parts, Body::from(bytes))).await,
        Ok(Err(e)) if is_length_limit(&e) => {
            ApiError::TooLarge("the request body exceeds the server's limit (max_body_bytes)".into())
                .into_response()
        }
        Ok(Err(e)) => ApiError::BadRequest(format!("reading the request body: {e}")).into_response(),
        Err(_) => ApiError::RequestTimeout(timeout).into_response(),
    }
}

/// How [`read_body`] reads: within `timeout`, at most `limit` bytes (`max_body_bytes`).
#[derive(Clone, Copy, Debug)]
pub struct BodyRead {
    pub timeout: Duration,
    pub limit: usize,
}

fn is_length_limit(e: &axum::Error) -> bool {
    let mut source: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(s) = source {
        if s.is::<http_body_util::LengthLimitError>() {
            return true;
        }
        source = s.source();
    }
    false
}

/// A stream whose writes fail with `TimedOut` once one has waited `timeout` for the client to
/// read: a client that stops reading a response cannot hold its connection for ever.
struct WriteDeadline<S> {
    stream: S,
    timeout: Duration,
    stalled: Option<Pin<Box<tokio::time::Sleep>>>,
}

impl<S> WriteDeadline<S> {
    fn new(stream: S, timeout: Duration) -> Self {
        Self { stream, timeout, stalled: None }
    }

    /// `Pending` from the stream: arms the deadline, or fails once it has passed.
    fn pending<T>(&mut self, cx: &mut Context<'_>) -> Poll<io::Result<T>> {
        let timeout = self.timeout;
        let stalled = self.stalled.get_or_insert_with(|| Box::pin(tokio::time::sleep(timeout)));
        ready!(stalled.as_mut().poll(cx));
        Poll::Ready(Err(io::Error::new(io::ErrorKind::TimedOut, "the client stopped reading the response")))
    }

    fn progress<T>(&mut self, polled: Poll<io::Result<T>>, cx: &mut Context<'_>) -> Poll<io::Result<T>> {
        match polled {
            Poll::Pending => self.pending(cx),
            done => {
                self.stalled = None;
                done
            }
        }
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for WriteDeadline<S> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_read(cx, buf)
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for WriteDeadline<S> {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        let polled = Pin::new(&mut self.stream).poll_write(cx, buf);
        self.progress(polled, cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let polled = Pin::new(&mut self.stream).poll_write_vectored(cx, bufs);
        self.progress(polled, cx)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let polled = Pin::new(&mut self.stream).poll_flush(cx);
        self.progress(polled, cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let polled = Pin::new(&mut self.stream).poll_shutdown(cx);
        self.progress(polled, cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_write_the_client_does_not_read_fails_after_the_deadline_and_one_it_reads_does_not() {
        let (near, mut far) = tokio::io::duplex(64);
        let mut stream = WriteDeadline::new(near, Duration::from_millis(200));
        let started = std::time::Instant::now();
        let stalled = stream.write_all(&[7; 1024]).await.unwrap_err();
        assert_eq!(stalled.kind(), io::ErrorKind::TimedOut);
        assert!(started.elapsed() >= Duration::from_millis(200));
        drop(stream);
        let mut taken = Vec::new();
        tokio::io::AsyncReadExt::read_to_end(&mut far, &mut taken).await.unwrap();
        assert_eq!(taken.len(), 64, "the stalled stream delivered what its buffer held");
        let (near, far2) = tokio::io::duplex(64);
        let mut stream = WriteDeadline::new(near, Duration::from_millis(200));
        let reader = tokio::spawn(async move {
            let mut far2 = far2;
            let mut got = Vec::new();
            let mut chunk = [0u8; 16];
            while got.len() < 1024 {
                tokio::time::sleep(Duration::from_millis(5)).await;
                let n = tokio::io::AsyncReadExt::read(&mut far2, &mut chunk).await.unwrap();
                got.extend_from_slice(&chunk[..n]);
            }
            got
        });
        // Each write waits at most ~5 ms for the reader, far under the deadline, though the
        // whole transfer takes longer than it.
        stream.write_all(&[9; 1024]).await.unwrap();
        assert_eq!(reader.await.unwrap(), vec![9; 1024]);
    }

    #[test]
    fn the_connection_limit_leaves_room_for_the_servers_own_files() {
        assert_eq!(connection_limit(4096, 1024), 1024 - RESERVED_FDS as usize);
        assert_eq!(connection_limit(4096, 1 << 20), 4096);
        assert_eq!(connection_limit(4096, 10), 16);
    }

    #[test]
    fn the_fd_limit_is_raised_to_the_hard_limit() {
        let raised = raise_fd_limit();
        let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
        // SAFETY: getrlimit writes the one struct passed.
        assert_eq!(unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) }, 0);
        assert_eq!(raised, limit.rlim_cur);
        assert_eq!(limit.rlim_cur, limit.rlim_max.min(1 << 20));
    }
}
