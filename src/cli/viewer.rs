//! Rerun's web viewer, copied into a report folder so that a run opens in a browser with no network.
//!
//! The pip wheel (`pip install rerun-sdk==0.36.3`) ships only the `rerun` binary; the web viewer's files are
//! built into it and served by `rerun --serve-web`. drape starts that server on 127.0.0.1 on two free ports,
//! fetches the files over HTTP, saves them in `DIR/viewer/` with a `VERSION` file, and stops the server
//! (its whole process group: the pip `rerun` is a Python wrapper around the real binary).
//!
//! ```text
//! DIR/viewer/index.html  re_viewer.js  re_viewer_bg.wasm (~40 MB)  sw.js  favicon.ico  ...  VERSION
//! ```
//!
//! The viewer opens `index.html?url=<absolute http URL of a .rrd>&hide_welcome_screen`. Without the
//! binary, reports link to the hosted viewer of the same version ([`hosted_url`]).
//!
//! The copy stays off the network ([`offline_index`]): Rerun's `index.html` links the Inter font from Google's
//! servers, and the viewer's wasm posts analytics to `tel.rerun.io` when it is online. The copied page drops
//! the font links (the page falls back to `sans-serif`) and carries a Content-Security-Policy that lets it
//! fetch only from its own origin (`connect-src 'self'`, `font-src 'self'`), so the browser refuses any call
//! out before it is made. Recordings are served from the report's own origin (`drape serve`), so they load.

use anyhow::{bail, Context, Result};
use std::io::Read;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The Rerun version drape records with; the viewer must be the same.
pub const VERSION: &str = "0.36.3";

/// The viewer's files as `rerun --serve-web` serves them, and whether each is needed.
const FILES: [(&str, bool); 8] = [
    ("index.html", true),
    ("re_viewer.js", true),
    ("re_viewer_bg.wasm", true),
    ("sw.js", false),
    ("favicon.ico", false),
    ("apple-touch-icon.png", false),
    ("signed-in", false),
    ("signed-out", false),
];

/// How long the server may take to answer its first request.
const START_TIMEOUT: Duration = Duration::from_secs(30);

/// Where a report's viewer links go.
#[derive(Clone, Debug, PartialEq)]
pub enum Viewer {
    /// `DIR/viewer/` holds the web viewer.
    Local,
    /// The hosted viewer, and why there is no local one.
    Hosted(String),
}

/// The hosted web viewer of [`VERSION`].
pub fn hosted_url() -> String {
    format!("https://app.rerun.io/version/{VERSION}/index.html")
}

/// True when `dir/viewer/` already holds a complete viewer of [`VERSION`].
pub fn present(dir: &Path) -> bool {
    let v = dir.join("viewer");
    std::fs::read_to_string(v.join("VERSION")).is_ok_and(|s| s.trim() == VERSION)
        && FILES.iter().filter(|(_, needed)| *needed).all(|(f, _)| v.join(f).is_file())
}

/// Makes sure `dir/viewer/` holds the web viewer, copying it from the installed `rerun` when needed.
pub fn install(dir: &Path) -> Viewer {
    if present(dir) {
        return Viewer::Local;
    }
    match installed_version() {
        Err(why) => Viewer::Hosted(why),
        Ok(v) if !v.contains(&format!(" {VERSION} ")) => Viewer::Hosted(format!(
            "the installed `rerun` is not {VERSION} ({}); pip install rerun-sdk=={VERSION}",
            v.split(" (").next().unwrap_or(&v)
        )),
        Ok(_) => match copy_from_server(dir) {
            Ok(()) => Viewer::Local,
            Err(e) => Viewer::Hosted(format!("copying the web viewer from `rerun --serve-web` failed: {e:#}")),
        },
    }
}

fn installed_version() -> Result<String, String> {
    match Command::new("rerun").arg("--version").stdin(Stdio::null()).output() {
        Ok(o) if o.status.success() => Ok(String::from_utf8_lossy(&o.stdout).trim().to_owned()),
        Ok(o) => Err(format!("`rerun --version` failed: {}", String::from_utf8_lossy(&o.stderr).trim())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(format!("the `rerun` binary is not installed (pip install rerun-sdk=={VERSION})"))
        }
        Err(e) => Err(format!("cannot run `rerun`: {e}")),
    }
}

fn free_port() -> Result<u16> {
    Ok(TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// A child process in a process group of its own, stopped (group and all) when dropped.
struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let pgid = self.0.id() as libc::pid_t;
        // SAFETY: kill(2) with a negative pid signals that process group; it touches no memory.
        unsafe {
            libc::kill(-pgid, libc::SIGTERM);
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        // SAFETY: as above.
        unsafe {
            libc::kill(-pgid, libc::SIGKILL);
        }
        let _ = self.0.wait();
    }
}

fn copy_from_server(dir: &Path) -> Result<()> {
    use std::os::unix::process::CommandExt as _;
    let (web, grpc) = (free_port()?, free_port()?);
    if web == grpc {
        bail!("no two free ports on 127.0.0.1");
    }
    let child = Command::new("rerun")
        .args(["--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", &web.to_string()])
        .args(["--port", &grpc.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .context("cannot start `rerun --serve-web`")?;
    let mut server = Server(child);
    let base = format!("http://127.0.0.1:{web}");
    let start = Instant::now();
    let index = loop {
        match fetch(&format!("{base}/index.html")) {
            Ok(bytes) => break bytes,
            Err(e) => {
                if let Ok(Some(status)) = server.0.try_wait() {
                    bail!("`rerun --serve-web` exited ({status}) before serving the viewer");
                }
                if start.elapsed() > START_TIMEOUT {
                    bail!("`rerun --serve-web` did not serve the viewer within {} s: {e:#}", START_TIMEOUT.as_secs());
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    };
    let temp: PathBuf = dir.join(format!(".viewer.{}.partial", std::process::id()));
    let _ = std::fs::remove_dir_all(&temp);
    std::fs::create_dir_all(&temp).with_context(|| format!("cannot create {}", temp.display()))?;
    let result = (|| -> Result<()> {
        let index = String::from_utf8(index).context("index.html is not UTF-8")?;
        std::fs::write(temp.join("index.html"), offline_index(&index)?)?;
        for (name, needed) in FILES.iter().skip(1) {
            match fetch(&format!("{base}/{name}")) {
                Ok(bytes) => std::fs::write(temp.join(name), bytes)?,
                Err(e) if *needed => return Err(e.context(format!("fetching {name}"))),
                Err(_) => {}
            }
        }
        std::fs::write(temp.join("VERSION"), format!("{VERSION}\n"))?;
        let target = dir.join("viewer");
        if target.exists() {
            std::fs::remove_dir_all(&target).with_context(|| format!("cannot replace {}", target.display()))?;
        }
        std::fs::rename(&temp, &target).with_context(|| format!("cannot move the viewer to {}", target.display()))
    })();
    drop(server);
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&temp);
    }
    result
}

/// The policy the copied viewer page carries: fetches, fonts and styles only from its own origin (inline
/// styles allowed: the page has one `<style>`), nothing else restricted (the page's inline scripts, its wasm
/// and its service worker run as served).
pub const OFFLINE_POLICY: &str = "connect-src 'self'; font-src 'self'; style-src 'self' 'unsafe-inline'";

/// Rerun's viewer page `index` without its calls out: every `<link>` element to Google's font servers removed,
/// and [`OFFLINE_POLICY`] as a `<meta http-equiv="Content-Security-Policy">` first in `<head>`. An error when
/// the page has no `<head>` (a viewer page this code does not know).
pub fn offline_index(index: &str) -> Result<String> {
    let mut out = String::with_capacity(index.len() + 200);
    let mut rest = index;
    while let Some(start) = rest.find("<link") {
        let Some(len) = rest[start..].find('>') else { break };
        let element = &rest[start..start + len + 1];
        out.push_str(&rest[..start]);
        if !(element.contains("fonts.googleapis.com") || element.contains("fonts.gstatic.com")) {
            out.push_str(element);
        }
        rest = &rest[start + len + 1..];
    }
    out.push_str(rest);
    let head = out.find("<head>").context("the viewer's index.html has no <head>: not a page drape knows")?;
    let meta = format!("\n    <meta http-equiv=\"Content-Security-Policy\" content=\"{OFFLINE_POLICY}\" />");
    out.insert_str(head + "<head>".len(), &meta);
    Ok(out)
}

/// GETs a URL on 127.0.0.1; any status but 200 is an error.
fn fetch(url: &str) -> Result<Vec<u8>> {
    let response = ureq::get(url).call().with_context(|| format!("GET {url}"))?;
    let mut bytes = Vec::new();
    response.into_body().into_reader().read_to_end(&mut bytes).with_context(|| format!("reading {url}"))?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The head of Rerun 0.36.3's `index.html`, as `rerun --serve-web` serves it.
    const HEAD: &str = r#"<!doctype html>
<html lang="en">
  <head>
    <link rel="icon" href="favicon.ico" sizes="16x16 32x32 48x48" />
    <link rel="preconnect" href="https://fonts.googleapis.com" />
    <link rel="preconnect" href="https://fonts.gstatic.com" crossorigin />
    <link
      href="https://fonts.googleapis.com/css2?family=Inter:wght@100;500&display=swap"
      rel="stylesheet"
    />
    <title>Rerun Viewer</title>
  </head>"#;

    #[test]
    fn the_copied_page_drops_the_font_links_and_allows_only_its_own_origin() {
        let page = offline_index(HEAD).unwrap();
        assert!(!page.contains("googleapis") && !page.contains("gstatic"), "{page}");
        assert!(page.contains(r#"<link rel="icon" href="favicon.ico""#), "other links stay: {page}");
        assert!(page.contains("<title>Rerun Viewer</title>"), "{page}");
        let meta = format!(
            r#"<head>
    <meta http-equiv="Content-Security-Policy" content="{OFFLINE_POLICY}" />"#
        );
        assert!(page.contains(&meta), "{page}");
        assert!(offline_index("<html><body></body></html>").is_err(), "a page without <head>");
    }
}
