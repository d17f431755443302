//! `drape serve`: a report folder over HTTP on 127.0.0.1. The page, the viewer link's target (the web
//! viewer's files when the Rerun viewer is installed) and the recording come back; `..`, absolute paths
//! and symbolic links out of the folder are refused; other methods too; SIGINT stops it with exit 0.

use super::common::*;
use super::report::SMALL;
use super::tools::*;
use std::io::{BufRead, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Stdio};
use std::time::Duration;

/// A raw HTTP/1.1 request (so that nothing normalises the path on the way); returns the status code.
fn raw(port: u16, request_line: &str) -> u16 {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "{request_line}\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n").unwrap();
    let mut reply = String::new();
    let _ = s.read_to_string(&mut reply);
    reply.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or_else(|| panic!("no status: {reply:?}"))
}

/// GET over HTTP: (status, content type, body).
fn get(url: &str) -> (u16, String, Vec<u8>) {
    let agent: ureq::Agent = ureq::Agent::config_builder().http_status_as_error(false).build().into();
    let response = agent.get(url).call().unwrap_or_else(|e| panic!("GET {url}: {e}"));
    let status = response.status().as_u16();
    let kind = response.headers().get("content-type").map_or("", |v| v.to_str().unwrap_or("")).to_owned();
    let mut body = Vec::new();
    response.into_body().into_reader().read_to_end(&mut body).unwrap();
    (status, kind, body)
}

/// Stops the server when the test ends, even on a failed assertion.
struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Opens `url` in headless Chromium (WebGL on SwiftShader, as the viewer needs) with its console on stderr,
/// until a line holds `until` or 90 s pass; stops the browser's whole process group; returns the log.
fn console_until(browser: &std::path::Path, dir: &std::path::Path, url: &str, until: &str) -> String {
    use std::os::unix::process::CommandExt as _;
    let log_path = dir.join("chromium-console.log");
    let child = std::process::Command::new(browser)
        .args(["--headless", "--no-sandbox", "--no-first-run", "--disable-background-networking"])
        .args(["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=800,600"])
        .args(["--enable-logging=stderr", "--v=0"])
        .arg(format!("--user-data-dir={}", dir.join("console-profile").display()))
        .arg(url)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log_path).unwrap())
        .process_group(0)
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    let mut log = String::new();
    while start.elapsed() < Duration::from_secs(90) {
        std::thread::sleep(Duration::from_millis(250));
        log = String::from_utf8_lossy(&std::fs::read(&log_path).unwrap()).into_owned();
        if log.contains(until) {
            // A moment more for the calls the viewer makes once the recording is in.
            std::thread::sleep(Duration::from_secs(2));
            log = String::from_utf8_lossy(&std::fs::read(&log_path).unwrap()).into_owned();
            break;
        }
    }
    // SAFETY: kill(2) on the browser's own process group; it touches no memory.
    unsafe {
        libc::kill(-(child.id() as libc::pid_t), libc::SIGKILL);
    }
    let mut child = child;
    let _ = child.wait();
    log
}

/// Percent-decodes a query value.
fn decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            out.push(u8::from_str_radix(&s[i + 1..i + 3], 16).unwrap());
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).unwrap()
}

/// One small scene run by `run --all` into `out` of a scratch folder `test` (with `env` set), a symbolic link
/// out of it and a file beside it, and `drape serve out` on a free port: the folder, the server, its base URL
/// and its port.
fn served(test: &str, env: &[(&str, &str)]) -> (std::path::PathBuf, Server, String, u16) {
    let dir = scratch(test);
    std::fs::create_dir(dir.join("scenes")).unwrap();
    std::fs::write(dir.join("scenes/calm.toml"), format!("name = \"calm\"\n{SMALL}")).unwrap();
    let o = drape()
        .args(["run", "--all", "scenes", "--out-dir", "out", "-q"])
        .envs(env.iter().copied())
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    std::os::unix::fs::symlink("/etc", dir.join("out/etc")).unwrap();
    std::fs::write(dir.join("secret.txt"), "not to be served").unwrap();

    let mut child = drape()
        .args(["serve", "out", "--port", "0"])
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let server = Server(child);
    let base = line.trim().to_owned();
    assert!(base.starts_with("http://127.0.0.1:") && base.ends_with('/'), "the URL first: {line:?}");
    let port: u16 = base["http://127.0.0.1:".len()..base.len() - 1].parse().unwrap();

    (dir, server, base, port)
}

/// Without the viewer (`DRAPE_NO_VIEWER=1`, the same whatever is installed): the page, the summary and the
/// recording come back; paths out of the folder and other methods are refused; SIGINT stops it with exit 0.
#[test]
fn serve_gives_back_the_page_and_the_recording_and_refuses_paths_out_of_the_folder() {
    let (dir, server, base, port) = served("serve", &[("DRAPE_NO_VIEWER", "1")]);
    let (status, kind, page) = get(&base);
    assert_eq!((status, kind.as_str()), (200, "text/html; charset=utf-8"));
    let page = String::from_utf8(page).unwrap();
    assert_eq!(page, std::fs::read_to_string(dir.join("out/index.html")).unwrap());
    let (status, _, md) = get(&format!("{base}summary.md"));
    assert_eq!(status, 200);
    assert!(String::from_utf8(md).unwrap().contains("| calm |"));
    let (status, _, rrd) = get(&format!("{base}calm.rrd"));
    assert_eq!(status, 200);
    assert_eq!(rrd, std::fs::read(dir.join("out/calm.rrd")).unwrap(), "the recording, byte for byte");

    // Refused: out of the folder by `..` (raw and encoded), absolute paths, a symbolic link; other methods.
    for bad in ["GET /../secret.txt HTTP/1.1", "GET /%2e%2e/secret.txt HTTP/1.1", "GET //etc/passwd HTTP/1.1"] {
        assert_eq!(raw(port, bad), 403, "{bad}");
    }
    assert_eq!(raw(port, "GET /etc/passwd HTTP/1.1"), 403, "a symbolic link out of the folder");
    assert_eq!(raw(port, "GET /nothing-here.rrd HTTP/1.1"), 404);
    assert_eq!(raw(port, "DELETE /calm.rrd HTTP/1.1"), 405);
    assert_eq!(raw(port, "HEAD /calm.rrd HTTP/1.1"), 200);
    assert!(dir.join("out/calm.rrd").is_file(), "still there");

    // SIGINT: a clean stop, exit 0.
    let mut server = server;
    let sent = std::process::Command::new("kill").args(["-INT", &server.0.id().to_string()]).status().unwrap();
    assert!(sent.success());
    let mut waited = 0;
    let status = loop {
        if let Some(s) = server.0.try_wait().unwrap() {
            break s;
        }
        assert!(waited < 100, "drape serve did not stop within 10 s of SIGINT");
        std::thread::sleep(Duration::from_millis(100));
        waited += 1;
    };
    assert_eq!(status.code(), Some(0));
    let mut err = String::new();
    server.0.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(err.contains("refused, `..` in the path") && err.contains("stopped serving out"), "{err}");
}

/// With the Rerun viewer installed, the report's copy of its web viewer is served too, the page's link (as
/// Chromium builds it from `location`) opens it on the served recording, and it stays off the network.
#[test]
#[ignore = "needs Chromium and the Rerun viewer: .ci/run runs it (cargo test --release -- --include-ignored)"]
fn serve_gives_back_the_copied_viewer_and_the_page_links_to_it() {
    let test = "serve_viewer";
    let browser = viewer_and_chromium(test);
    let (dir, _server, base, _) = served(test, &[]);
    let dom = dump_dom(&browser, &dir.join("profile"), &base);
    let a = dom.split("<a class=\"open\"").nth(1).expect("a viewer link");
    let link = a.split("href=\"").nth(1).unwrap().split('"').next().unwrap().replace("&amp;", "&");
    assert!(!dom.contains("id=\"file-note\">"), "served over HTTP: no file warning");
    let (target, query) = link.split_once('?').unwrap();
    let rrd_url = decode(query.strip_prefix("url=").unwrap().strip_suffix("&hide_welcome_screen").unwrap());
    assert_eq!(rrd_url, format!("{base}calm.rrd"), "the viewer is pointed at the served recording");
    assert_eq!(target, format!("{base}viewer/index.html"));
    let (status, kind, html) = get(&link);
    assert_eq!((status, kind.as_str()), (200, "text/html; charset=utf-8"));
    let html = String::from_utf8(html).unwrap();
    assert!(html.contains("re_viewer.js"), "Rerun's viewer page");
    // Off the network: no font from Google, and a policy that lets the page fetch from its own origin only.
    assert!(!html.contains("fonts.googleapis.com") && !html.contains("fonts.gstatic.com"), "{html}");
    assert!(html.contains(r#"http-equiv="Content-Security-Policy" content="connect-src 'self';"#), "{html}");
    // The viewer in a real browser: it loads the served recording, and every call out it tries (Rerun's
    // analytics to tel.rerun.io) is refused by the page's policy before it leaves.
    let log = console_until(&browser, &dir, &format!("{link}&renderer=webgl"), "Finished decoding .rrd");
    assert!(log.contains(&format!("Finished decoding .rrd file from \"{base}calm.rrd\"")), "{log}");
    for line in log.lines().filter(|l| l.contains("tel.rerun.io") || l.contains("fonts.g")) {
        assert!(line.contains("Content Security Policy"), "a call out not refused: {line}");
    }
    let (status, kind, js) = get(&format!("{base}viewer/re_viewer.js"));
    assert_eq!((status, kind.as_str(), js.len() > 10_000), (200, "text/javascript; charset=utf-8", true));
    let (status, kind, wasm) = get(&format!("{base}viewer/re_viewer_bg.wasm"));
    assert_eq!((status, kind.as_str()), (200, "application/wasm"));
    assert!(wasm.starts_with(b"\0asm"), "a wasm module");
    assert_eq!(wasm.len() as u64, std::fs::metadata(dir.join("out/viewer/re_viewer_bg.wasm")).unwrap().len());
}

#[test]
fn serve_rejects_a_missing_folder() {
    let dir = scratch("serve_missing");
    let o = run_in(&dir, &["serve", "nowhere", "--port", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("serve nowhere"), "{}", stderr(&o));
}
