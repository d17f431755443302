//! Outside programs some tests need: headless Chromium (to open reports) and the Rerun viewer (to render
//! thumbnails and to ship its web viewer). Tests install nothing. When a program is missing a test says so
//! and passes, unless it is required: `.ci/run` installs both and sets `DRAPE_REQUIRE_BROWSER=1` (Chromium)
//! and `DRAPE_REQUIRE_VIEWER=1` (`rerun`), and then a missing program fails the test loudly.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(name)).find(|p| p.is_file())
}

fn required(var: &str) -> bool {
    std::env::var(var).is_ok_and(|v| v == "1")
}

/// Headless Chromium, or `None` (after saying so) when it is not installed and not required.
pub fn chromium(test: &str) -> Option<PathBuf> {
    let found = ["chromium", "chromium-browser", "google-chrome"].iter().find_map(|n| on_path(n));
    if found.is_none() {
        assert!(
            !required("DRAPE_REQUIRE_BROWSER"),
            "{test}: DRAPE_REQUIRE_BROWSER=1 but Chromium is not installed (apt-get install -y chromium)"
        );
        eprintln!("{test}: SKIPPED, Chromium is not installed (apt-get install -y chromium; .ci/run does it)");
    }
    found
}

/// True when the `rerun` viewer is on PATH; false (after saying so) when it is not and not required.
pub fn rerun_viewer(test: &str) -> bool {
    let found = on_path("rerun").is_some();
    if !found {
        assert!(
            !required("DRAPE_REQUIRE_VIEWER"),
            "{test}: DRAPE_REQUIRE_VIEWER=1 but `rerun` is not installed (pip install rerun-sdk==0.36.3)"
        );
        eprintln!(
            "{test}: the Rerun viewer is not installed: its parts are not checked (pip install rerun-sdk==0.36.3)"
        );
    }
    found
}

/// Runs headless Chromium on `url` with `args` (e.g. `--dump-dom`), a profile of its own in `profile`.
pub fn run_chromium(browser: &Path, profile: &Path, args: &[&str], url: &str) -> Output {
    let out = Command::new(browser)
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run"])
        .args(["--disable-extensions", "--hide-scrollbars", "--virtual-time-budget=10000"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(url)
        .output()
        .expect("chromium runs");
    assert!(out.status.success(), "chromium {args:?} {url}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

/// The page's DOM after its scripts ran.
pub fn dump_dom(browser: &Path, profile: &Path, url: &str) -> String {
    String::from_utf8_lossy(&run_chromium(browser, profile, &["--dump-dom"], url).stdout).into_owned()
}

/// A screenshot of the page at `width` x `height`, decoded: (width, height, RGBA bytes).
pub fn screenshot(browser: &Path, profile: &Path, url: &str, png: &Path, size: (u32, u32)) -> (u32, u32, Vec<u8>) {
    let shot = format!("--screenshot={}", png.display());
    let window = format!("--window-size={},{}", size.0, size.1);
    run_chromium(browser, profile, &[&shot, &window], url);
    read_png(png)
}

/// A PNG file, decoded: (width, height, RGBA bytes).
pub fn read_png(png: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::fs::File::open(png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("a size")];
    let info = reader.next_frame(&mut buf).expect("a frame");
    buf.truncate(info.buffer_size());
    let rgba: Vec<u8> = match info.color_type {
        png::ColorType::Rgba => buf,
        png::ColorType::Rgb => buf.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect(),
        other => panic!("unexpected PNG colour type {other:?}"),
    };
    (info.width, info.height, rgba)
}
