//! `drape serve DIR [--port N]`: a report folder over HTTP on 127.0.0.1, so that a downloaded CI artifact
//! (and Rerun's web viewer in it) opens with one command.
//!
//! Read-only and bounded: [`WORKERS`] threads answer `GET` and `HEAD` with files under DIR, nothing else
//! (405 for other methods). A request is refused with 403 when its path holds a `..` segment, is absolute
//! once its leading `/` is taken off (`//etc/passwd`), holds a backslash or NUL, or leads, through a
//! symbolic link, outside DIR; folders answer with their `index.html` and are never listed. The first line
//! on stdout is the address; Ctrl-C or SIGTERM stops it cleanly, with exit 0 (stopping is how a server
//! ends, not a failure).

use super::{stop_requested, Failure, ServeArgs};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// Threads answering requests.
pub const WORKERS: usize = 4;

/// What a request path resolved to.
#[derive(Debug, PartialEq)]
enum Resolved {
    File(PathBuf),
    Refused(&'static str),
    NotFound,
}

/// Percent-decodes a URL path; `None` when it is not valid UTF-8 once decoded.
fn decode(path: &str) -> Option<String> {
    let bytes = path.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3)?;
            if !hex.iter().all(u8::is_ascii_hexdigit) {
                return None;
            }
            out.push(u8::from_str_radix(std::str::from_utf8(hex).ok()?, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Maps a request target to a file under `root` (canonical), or says why not.
fn resolve(root: &Path, target: &str) -> Resolved {
    let path = target.split(['?', '#']).next().unwrap_or("");
    let Some(rest) = path.strip_prefix('/') else { return Resolved::Refused("not an absolute path") };
    let Some(decoded) = decode(rest) else { return Resolved::Refused("bad percent-encoding") };
    if decoded.starts_with('/') || decoded.contains(['\\', '\0']) {
        return Resolved::Refused("an absolute path or a backslash");
    }
    let mut file = root.to_path_buf();
    for part in decoded.split('/') {
        match part {
            ".." => return Resolved::Refused("`..` in the path"),
            "" | "." => {}
            p => file.push(p),
        }
    }
    if file.is_dir() {
        file.push("index.html");
    }
    match file.canonicalize() {
        Ok(real) if !real.starts_with(root) => Resolved::Refused("a symbolic link out of the folder"),
        Ok(real) if real.is_file() => Resolved::File(real),
        _ => Resolved::NotFound,
    }
}

/// The Content-Type for a file name.
fn content_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "html" => "text/html; charset=utf-8",
        "js" => "text/javascript; charset=utf-8",
        "wasm" => "application/wasm",
        "json" => "application/json",
        "md" => "text/markdown; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "png" => "image/png",
        "ico" => "image/x-icon",
        "svg" => "image/svg+xml",
        "txt" | "log" => "text/plain; charset=utf-8",
        _ if path.file_name().is_some_and(|n| n == "signed-in" || n == "signed-out") => "text/html; charset=utf-8",
        _ => "application/octet-stream",
    }
}

fn header(name: &str, value: &str) -> tiny_http::Header {
    tiny_http::Header::from_bytes(name.as_bytes(), value.as_bytes()).expect("a valid header")
}

fn answer(root: &Path, request: tiny_http::Request) {
    use tiny_http::{Method, Response};
    let method = request.method().clone();
    let target = request.url().to_owned();
    let text = |code: u16, body: String| {
        Response::from_string(body)
            .with_status_code(code)
            .with_header(header("Content-Type", "text/plain; charset=utf-8"))
    };
    if !matches!(method, Method::Get | Method::Head) {
        eprintln!("{method} {target} 405");
        let _ = request
            .respond(text(405, "read-only: GET and HEAD only\n".into()).with_header(header("Allow", "GET, HEAD")));
        return;
    }
    let result = match resolve(root, &target) {
        Resolved::File(path) => match std::fs::File::open(&path) {
            Ok(file) => {
                let len = file.metadata().map(|m| m.len() as usize).ok();
                let response = Response::new(
                    tiny_http::StatusCode(200),
                    vec![
                        header("Content-Type", content_type(&path)),
                        header("Cache-Control", "no-cache"),
                        header("X-Content-Type-Options", "nosniff"),
                        // The hosted viewer (the fallback when the report has no viewer/) fetches from here.
                        header("Access-Control-Allow-Origin", "https://app.rerun.io"),
                    ],
                    file,
                    len,
                    None,
                );
                request.respond(response)
            }
            Err(e) => {
                eprintln!("{method} {target} 404 ({e})");
                request.respond(text(404, "not found\n".into()))
            }
        },
        Resolved::Refused(why) => {
            eprintln!("{method} {target} 403: refused, {why}");
            request.respond(text(403, format!("refused: {why}\n")))
        }
        Resolved::NotFound => request.respond(text(404, "not found\n".into())),
    };
    // A client that went away mid-answer is not the server's failure.
    let _ = result;
}

/// `drape serve`.
pub fn serve(args: ServeArgs) -> Result<(), Failure> {
    let shown = args.dir.display().to_string();
    let root = args.dir.canonicalize().map_err(|e| Failure::Input(format!("serve {shown}: {e}")))?;
    if !root.is_dir() {
        return Err(Failure::Input(format!("serve {shown}: not a folder")));
    }
    let server = tiny_http::Server::http(("127.0.0.1", args.port)).map_err(|e| {
        Failure::Other(anyhow::anyhow!("--port {}: cannot listen on 127.0.0.1:{}: {e}", args.port, args.port))
    })?;
    let port = server.server_addr().to_ip().map_or(args.port, |a| a.port());
    outln!("http://127.0.0.1:{port}/");
    let page = if root.join("index.html").is_file() { "" } else { " (it has no index.html: run `drape report` first)" };
    eprintln!("serving {shown} read-only at http://127.0.0.1:{port}/{page}; Ctrl-C to stop");
    let server = Arc::new(server);
    let root = Arc::new(root);
    std::thread::scope(|scope| {
        for _ in 0..WORKERS {
            let (server, root) = (Arc::clone(&server), Arc::clone(&root));
            scope.spawn(move || {
                while !stop_requested() {
                    match server.recv_timeout(Duration::from_millis(100)) {
                        Ok(Some(request)) => answer(&root, request),
                        Ok(None) => {}
                        Err(e) => {
                            eprintln!("serve: {e}");
                            std::thread::sleep(Duration::from_millis(100));
                        }
                    }
                }
            });
        }
    });
    eprintln!("stopped serving {shown}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_outside_the_folder_are_refused() {
        let dir = std::env::temp_dir().join(format!("drape-serve-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::write(dir.join("index.html"), "x").unwrap();
        std::fs::write(dir.join("sub/a b.rrd"), "x").unwrap();
        std::os::unix::fs::symlink("/etc", dir.join("out")).unwrap();
        let root = dir.canonicalize().unwrap();
        assert_eq!(resolve(&root, "/"), Resolved::File(root.join("index.html")));
        assert_eq!(resolve(&root, "/sub/a%20b.rrd?x=1"), Resolved::File(root.join("sub/a b.rrd")));
        assert_eq!(resolve(&root, "/sub/missing"), Resolved::NotFound);
        assert_eq!(resolve(&root, "/sub/index.html"), Resolved::NotFound);
        for bad in ["/../etc/passwd", "/sub/../../x", "/%2e%2e/etc/passwd", "//etc/passwd", "/%2Fetc/passwd", "/a\\b"] {
            assert!(matches!(resolve(&root, bad), Resolved::Refused(_)), "{bad}");
        }
        assert_eq!(resolve(&root, "/out/passwd"), Resolved::Refused("a symbolic link out of the folder"));
        assert_eq!(resolve(&root, "http://evil/x"), Resolved::Refused("not an absolute path"));
        assert_eq!(resolve(&root, "/%zz"), Resolved::Refused("bad percent-encoding"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
