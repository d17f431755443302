//! `drape report`: `run --all` writes index.html and summary.md by itself; failures and divergences come
//! first; the page opens in headless Chromium with every run, its verdict, its picture and a viewer link
//! built from `location`; the failure's colour stands out in screenshots at desktop and phone widths.

use super::common::*;
use super::tools::*;
use std::path::Path;

/// A small hanging cloth: 30 frames.
pub const SMALL: &str =
    "[simulation]\nduration = 0.5\n[cloth]\nmesh = { grid = { size = [1.0, 1.0], cells = [4, 4] } }\n\
                         [[fixers]]\ncenter = [-0.5, 0.0, 0.0]\nhalf_extents = [0.01, 0.01, 0.6]\n";

/// Writes `calm` (fine), `boom` (diverges: explicit Euler, stiff, one substep) and `broken` (invalid).
pub fn three_scenes(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("calm.toml"), format!("name = \"calm\"\n{SMALL}")).unwrap();
    let boom = SMALL
        .replace("duration = 0.5", "duration = 0.5\nsubsteps = 1\nintegrator = \"explicit\"")
        .replace("[[fixers]]", "stiffness = 40000.0\ndamping = 0.0\n[[fixers]]");
    std::fs::write(dir.join("boom.toml"), format!("name = \"boom\"\n{boom}")).unwrap();
    std::fs::write(dir.join("broken.toml"), "[cloth]\nstifness = 3\n").unwrap();
}

/// JavaScript's encodeURIComponent.
fn encode_uri_component(s: &str) -> String {
    s.bytes()
        .map(|b| {
            if b.is_ascii_alphanumeric() || b"-_.!~*'()".contains(&b) {
                (b as char).to_string()
            } else {
                format!("%{b:02X}")
            }
        })
        .collect()
}

/// The `<article>` elements of a page, in order.
fn articles(dom: &str) -> Vec<&str> {
    dom.split("<article ").skip(1).map(|a| a.split("</article>").next().unwrap()).collect()
}

/// `run --all` over [`three_scenes`] in a scratch folder `test` (with `env` set), and what its report must
/// say whatever is installed: the summaries, `summary.md` with the failure first. Returns the folder and OUT.
fn report_of_three(test: &str, env: &[(&str, &str)]) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = scratch(test);
    three_scenes(&dir.join("scenes"));
    // run --all renders the thumbnails itself when the viewer is installed, and says so when it is not.
    let viewer = !env.iter().any(|(k, _)| *k == "DRAPE_NO_VIEWER");
    let o = drape()
        .args(["run", "--all", "scenes", "--out-dir", "out"])
        .envs(env.iter().copied())
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "an invalid scene comes before a divergence: exit 2\n{}", stderr(&o));
    let said = if viewer { "thumbnails: 2 of 2 rendered" } else { "no thumbnails: the Rerun viewer is not installed" };
    assert!(stderr(&o).contains(said), "{}", stderr(&o));
    assert!(stderr(&o).contains("report: 1 of 3 runs passed"), "{}", stderr(&o));
    let out = dir.join("out").canonicalize().unwrap();
    let failed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("broken.summary.json")).unwrap()).unwrap();
    assert!(failed["failed"].as_str().unwrap().contains("stifness"), "{failed}");
    assert_eq!(failed["exit_code"], 2);
    // Every summary reads back as its type: the runs as runs, the invalid scene as a failure.
    use drape::cli::summary::SummaryFile;
    for (name, run) in [("calm", true), ("boom", true), ("broken", false)] {
        let parsed = SummaryFile::read(&out.join(format!("{name}.summary.json"))).unwrap();
        assert_eq!(matches!(parsed, SummaryFile::Run(_)), run, "{name}: {parsed:?}");
    }

    if viewer {
        // A card's picture is the 3D view alone (5:3, as the card), the cloth in it: a diverged run's too,
        // at its last recorded frame (it used to be the frame of the divergence's event, with no cloth).
        for name in ["calm", "boom"] {
            let (w, h, rgba) = read_png(&out.join(format!("{name}.png")));
            assert_eq!(w * 3, h * 5, "{name}: {w} x {h}");
            let cloth = rgba.chunks_exact(4).filter(|p| p[2] > 150 && p[2] as i32 > p[0] as i32 + 60).count();
            assert!(cloth > 2000, "{name}: the blue cloth is in the picture ({cloth} px)");
        }
        let o = run_in(&dir, &["report", "out"]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stderr(&o).contains("web viewer in viewer/"), "{}", stderr(&o));
        for f in ["index.html", "re_viewer.js", "re_viewer_bg.wasm", "VERSION"] {
            assert!(out.join("viewer").join(f).is_file(), "viewer/{f}: {:?}", listing(&out.join("viewer")));
        }
        let wasm = std::fs::read(out.join("viewer/re_viewer_bg.wasm")).unwrap();
        assert!(wasm.starts_with(b"\0asm") && wasm.len() > 1_000_000, "a real wasm module");
    }
    assert!(!listing(&out).iter().any(|f| f.contains("partial")), "{:?}", listing(&out));

    // summary.md: one row per run, failures first.
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("**1 of 3 runs passed** (1 failed, 1 diverged)"), "{md}");
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| |")).collect();
    assert_eq!(rows.len(), 3, "{md}");
    assert!(rows[0].contains("| broken |") && rows[0].contains("failed:") && rows[0].contains("stifness"), "{md}");
    assert!(rows[1].contains("| boom |") && rows[1].contains("diverged at frame"), "{md}");
    // A diverged run's frames say how far it got of the frames planned (this used to read a field, last_frame,
    // that no summary wrote, so it showed only the frames).
    assert!(rows[1].contains(" of 30 |"), "boom's frames as F of 30: {md}");
    assert!(rows[2].contains("| calm |") && rows[2].contains("| ok |"), "{md}");

    (dir, out)
}

/// The report without a browser or a viewer (`DRAPE_NO_VIEWER=1`, so the result is the same whatever is
/// installed): one card per run in the page, failures first, each without a picture, links to the hosted
/// viewer.
#[test]
fn run_all_writes_a_report_with_failures_first() {
    let (_, out) = report_of_three("report_static", &[("DRAPE_NO_VIEWER", "1")]);
    assert!(!out.join("viewer").exists(), "no viewer copied");
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let cards = articles(&html);
    let scenes: Vec<&str> =
        cards.iter().map(|c| c.split("data-scene=\"").nth(1).unwrap().split('"').next().unwrap()).collect();
    assert_eq!(scenes, ["broken", "boom", "calm"], "failures first, then divergences");
    for card in &cards[1..] {
        assert!(card.contains("no picture"), "{card}");
    }
    assert!(html.contains("hosted Rerun 0.36.3 viewer"), "the report says links go to the hosted viewer");
}

/// The same report with its pictures and the copied web viewer, opened in headless Chromium: every card, its
/// verdict, its picture and its viewer link as the page builds it from `location`, the failure's colour at
/// desktop and phone widths.
#[test]
#[ignore = "needs Chromium and the Rerun viewer: .ci/run runs it (cargo test --release -- --include-ignored)"]
fn the_report_opens_in_a_browser_with_its_pictures_and_the_copied_viewer() {
    let test = "report_browser";
    let browser = viewer_and_chromium(test);
    // run --all rendered the pictures and `drape report` copied the viewer (checked in report_of_three).
    let (dir, out) = report_of_three(test, &[]);
    let url = format!("file://{}/index.html", out.display());
    let dom = dump_dom(&browser, &dir.join("profile"), &url);
    assert!(dom.contains("data-links=\"2\""), "the page's script ran and found two recordings:\n{dom}");
    assert!(dom.contains("1 of 3</b> runs passed"), "{dom}");
    assert!(dom.contains("id=\"file-note\">"), "opened from a file, the page says to serve it:\n{dom}");
    let cards = articles(&dom);
    let scenes: Vec<&str> =
        cards.iter().map(|c| c.split("data-scene=\"").nth(1).unwrap().split('"').next().unwrap()).collect();
    assert_eq!(scenes, ["broken", "boom", "calm"], "failures first, then divergences");
    assert!(cards[0].starts_with("class=\"card failed\"") && cards[0].contains("failed: "), "{}", cards[0]);
    assert!(cards[0].contains("broken.toml"), "the failure names the file: {}", cards[0]);
    assert!(cards[1].starts_with("class=\"card diverged\"") && cards[1].contains("diverged at frame"), "{}", cards[1]);
    assert!(cards[2].starts_with("class=\"card ok\"") && cards[2].contains("<p class=\"verdict\">ok</p>"));
    for (card, name) in cards[1..].iter().zip(["boom", "calm"]) {
        for field in ["integrator", "frames", "wall time", "steps/s", "max strain", "energy drift"] {
            assert!(card.contains(&format!("<dt>{field}</dt>")), "{name}: {field}");
        }
        let rrd = encode_uri_component(&format!("file://{}/{name}.rrd", out.display()));
        let link = format!("href=\"file://{}/viewer/index.html?url={rrd}&amp;hide_welcome_screen\"", out.display());
        assert!(card.contains(&link), "{name}: viewer link {link} in\n{card}");
        assert!(
            card.contains(&format!("href=\"{name}.rrd\"")) && card.contains(&format!("href=\"{name}.summary.json\""))
        );
        assert!(card.contains(&format!("src=\"{name}.png\"")) && card.contains("data-loaded=\"1\""), "{card}");
    }
    assert!(dom.contains("copied into <code>viewer/</code>"), "the report says where the viewer is");

    // Screenshots: the failure's red stands out near the top at desktop and at phone width.
    for (size, name) in [((1400, 900), "desktop.png"), ((390, 844), "phone.png")] {
        let (w, h, rgba) = screenshot(&browser, &dir.join("profile"), &url, &dir.join(name), size);
        assert_eq!(w, size.0, "{name}");
        let red_rows: Vec<usize> = rgba
            .chunks_exact(4)
            .enumerate()
            .filter(|(_, p)| p[..3] == [0xcf, 0x22, 0x2e])
            .map(|(i, _)| i / w as usize)
            .collect();
        assert!(red_rows.len() > 200, "{name}: the failed card's red border and badge ({} px)", red_rows.len());
        assert!(red_rows[0] < h as usize / 2, "{name}: the failure is in the top half (row {})", red_rows[0]);
    }
}

#[test]
fn report_rejects_a_folder_without_summaries_and_reads_a_comparison_as_one_card() {
    let dir = scratch("report_compare");
    std::fs::create_dir(dir.join("empty")).unwrap();
    let o = run_in(&dir, &["report", "empty"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("report empty: no *.summary.json"), "{}", stderr(&o));
    assert!(listing(&dir.join("empty")).is_empty(), "nothing written");
    let o = run_in(&dir, &["report", "missing"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));

    std::fs::create_dir(dir.join("cmp")).unwrap();
    std::fs::write(dir.join("scene.toml"), format!("name = \"duo\"\n{SMALL}")).unwrap();
    let o = run_in(
        &dir,
        &[
            "compare",
            "scene.toml",
            "--integrators",
            "symplectic,implicit",
            "--save",
            "cmp/duo-compare.rrd",
            "--summary",
            "cmp/duo-compare.summary.json",
            "-q",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run_in(&dir, &["report", "cmp", "--no-viewer"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 of 2 runs passed"), "{}", stderr(&o));
    let html = std::fs::read_to_string(dir.join("cmp/index.html")).unwrap();
    let cards = articles(&html);
    assert_eq!(cards.len(), 1, "a comparison is one card");
    for integrator in ["symplectic", "implicit"] {
        assert!(cards[0].contains(&format!("<td>{integrator}</td><td class=\"v\">ok</td>")), "{}", cards[0]);
    }
    assert!(cards[0].contains("data-rrd=\"duo-compare.rrd\""), "{}", cards[0]);
    assert!(!html.contains("http://") && !html.contains("<link") && !html.contains("<script src"), "self-contained");
}
