//! Connections that hold the server without finishing a request: half-open ones, idle
//! keep-alive ones, a body that never completes, more connections than the limit.

use crate::support::*;
use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::os::unix::process::CommandExt;
use std::time::{Duration, Instant};

fn fd_limit() -> libc::rlimit {
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes the one struct passed.
    assert_eq!(unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) }, 0);
    limit
}

/// Raises this test process's own open-file limit, so that it can hold the connections.
fn raise_own_fd_limit(at_least: u64) {
    let mut limit = fd_limit();
    assert!(
        limit.rlim_max >= at_least,
        "the hard limit on open files ({}) is below {at_least}",
        limit.rlim_max
    );
    limit.rlim_cur = limit.rlim_cur.max(at_least);
    // SAFETY: setrlimit reads the one struct passed.
    assert_eq!(unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &limit) }, 0);
}

/// Reads from `stream` until the server closes it (EOF or reset) or `within` passes; returns
/// what was read and whether it closed.
fn read_until_closed(stream: &mut TcpStream, within: Duration) -> (String, bool) {
    stream.set_read_timeout(Some(within)).unwrap();
    let mut got = Vec::new();
    let mut chunk = [0u8; 4096];
    let deadline = Instant::now() + within;
    loop {
        match stream.read(&mut chunk) {
            Ok(0) => return (String::from_utf8_lossy(&got).into_owned(), true),
            Ok(n) => got.extend_from_slice(&chunk[..n]),
            Err(e) if matches!(e.kind(), ErrorKind::ConnectionReset | ErrorKind::ConnectionAborted) => {
                return (String::from_utf8_lossy(&got).into_owned(), true)
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                return (String::from_utf8_lossy(&got).into_owned(), false)
            }
            Err(e) => panic!("reading from the server: {e}"),
        }
        if Instant::now() > deadline {
            return (String::from_utf8_lossy(&got).into_owned(), false);
        }
    }
}

/// The server is started under the common soft limit of 1024 open files and raises it; 1,100
/// connections that never finish their headers (half of them send part of a head, half
/// nothing) leave a normal client served at once, and the header deadline closes them all.
#[tokio::test]
async fn eleven_hundred_half_open_connections_do_not_stop_a_normal_client() {
    const HALF_OPEN: usize = 1100;
    raise_own_fd_limit(HALF_OPEN as u64 + 256);
    let hard = fd_limit().rlim_max;
    let dir = scratch();
    let mut command = Server::command(
        &db_path(&dir),
        Runner::StandIn,
        &["--workers", "1", "--header-timeout-seconds", "3"],
        "info,sqlx=warn",
    );
    // SAFETY: setrlimit is async-signal-safe, as pre_exec requires.
    unsafe {
        command.pre_exec(move || {
            let limit = libc::rlimit { rlim_cur: 1024, rlim_max: hard };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &limit) == 0 {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        });
    }
    let server = Server::spawn(command);
    let addr = server.base.trim_start_matches("http://").to_owned();
    let mut held: Vec<TcpStream> = (0..HALF_OPEN)
        .map(|i| {
            let mut s = TcpStream::connect(&addr).expect("the server accepts the connection");
            if i % 2 == 0 {
                s.write_all(b"GET /v1/jobs HTTP/1.1\r\nHost: x\r\n").unwrap();
            }
            s
        })
        .collect();
    let c = client();
    let started = Instant::now();
    let r = c.get(server.url("/healthz")).send().await.expect("a normal client is answered");
    let answered = started.elapsed();
    assert_eq!(r.status(), 200);
    let r = c.get(server.url("/v1/jobs")).send().await.unwrap();
    assert_eq!(r.status(), 200);
    println!(
        "{HALF_OPEN} half-open connections held: /healthz answered in {:.1} ms",
        answered.as_secs_f64() * 1e3
    );
    assert!(answered < Duration::from_secs(2), "answered at once, not after the deadline: {answered:?}");
    // All of them are closed by the header deadline (3 s), none answered with a request's
    // response (a 408 for the partial heads is allowed).
    let mut closed = 0;
    for s in held.iter_mut() {
        let (text, was_closed) = read_until_closed(s, Duration::from_secs(10));
        assert!(text.is_empty() || text.starts_with("HTTP/1.1 408"), "{text}");
        closed += usize::from(was_closed);
    }
    assert_eq!(closed, HALF_OPEN, "every half-open connection is closed by the header deadline");
}

/// An idle keep-alive connection is closed by the header deadline after its last response;
/// a body that does not arrive within the body deadline gets 408 and a closed connection.
#[tokio::test]
async fn idle_keep_alive_and_withheld_bodies_are_closed_after_their_deadlines() {
    let dir = scratch();
    let server = Server::start(
        &db_path(&dir),
        &["--workers", "1", "--header-timeout-seconds", "1", "--body-timeout-seconds", "1"],
    );
    let addr = server.base.trim_start_matches("http://").to_owned();

    let mut idle = TcpStream::connect(&addr).unwrap();
    idle.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let started = Instant::now();
    let (text, closed) = read_until_closed(&mut idle, Duration::from_secs(5));
    let took = started.elapsed();
    assert!(text.starts_with("HTTP/1.1 200"), "{text}");
    assert!(closed, "the idle connection is closed");
    assert!(
        took >= Duration::from_millis(900) && took < Duration::from_secs(4),
        "closed after ~1 s idle: {took:?}"
    );

    let mut slow = TcpStream::connect(&addr).unwrap();
    slow.write_all(
        b"POST /v1/batches HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n{\"enc",
    )
    .unwrap();
    let (text, closed) = read_until_closed(&mut slow, Duration::from_secs(5));
    assert!(text.starts_with("HTTP/1.1 408"), "{text}");
    assert!(text.to_ascii_lowercase().contains("connection: close"), "{text}");
    assert!(text.contains("\"request_timeout\""), "{text}");
    assert!(closed, "the connection is closed after the 408");
    let jobs = get_json(&client(), &server.url("/v1/jobs")).await;
    assert_eq!(jobs["jobs"].as_array().map(Vec::len), Some(0), "nothing stored: {jobs}");
}

/// Beyond `--max-connections` a connection is answered 503 with Retry-After and closed; once
/// the held ones go, clients are served again.
#[tokio::test]
async fn connections_beyond_the_limit_get_503_and_retry_after() {
    let dir = scratch();
    let server = Server::start(&db_path(&dir), &["--workers", "1", "--max-connections", "20"]);
    let addr = server.base.trim_start_matches("http://").to_owned();
    let held: Vec<TcpStream> = (0..20).map(|_| TcpStream::connect(&addr).unwrap()).collect();
    // The server takes the connections in order; give it a moment to have accepted all.
    std::thread::sleep(Duration::from_millis(300));
    let mut extra = TcpStream::connect(&addr).unwrap();
    extra.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let (text, closed) = read_until_closed(&mut extra, Duration::from_secs(5));
    assert!(text.starts_with("HTTP/1.1 503"), "{text}");
    assert!(text.contains("retry-after: 1"), "{text}");
    assert!(text.contains("\"overloaded\""), "{text}");
    assert!(closed);
    drop(held);
    let c = client();
    wait_for(Duration::from_secs(5), "a client served again", || async {
        match c.get(server.url("/healthz")).send().await {
            Ok(r) if r.status() == 200 => Some(()),
            _ => None,
        }
    })
    .await;
}
