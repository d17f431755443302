//! Outside programs some tests need: headless Chromium (to open reports) and the Rerun viewer (to render
//! thumbnails and to ship its web viewer). Tests install nothing. A test that needs one is `#[ignore]`d with
//! the reason, so a plain `cargo test --release` runs everything else on a fresh machine and says how many
//! it left out; `.ci/run` installs both and runs every test with `-- --include-ignored`. Run where a program
//! is missing, such a test fails at once, naming it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(name)).find(|p| p.is_file())
}

/// Headless Chromium; a test that calls this is `#[ignore]`d, and fails here when Chromium is missing.
pub fn chromium(test: &str) -> PathBuf {
    ["chromium", "chromium-browser", "google-chrome"].iter().find_map(|n| on_path(n)).unwrap_or_else(|| {
        panic!("{test} needs Chromium, which is not installed (apt-get install -y chromium; .ci/run does it)")
    })
}

/// The Rerun viewer is on PATH; a test that calls this is `#[ignore]`d, and fails here when it is missing.
pub fn rerun_viewer(test: &str) {
    assert!(
        on_path("rerun").is_some(),
        "{test} needs the Rerun viewer, which is not installed (pip install rerun-sdk==0.36.3; .ci/run does it)"
    );
}

/// Both: the Rerun viewer on PATH, and headless Chromium (returned).
pub fn viewer_and_chromium(test: &str) -> PathBuf {
    rerun_viewer(test);
    chromium(test)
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
