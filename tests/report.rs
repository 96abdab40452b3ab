//! Report integration tests: every figure is a valid PNG and SVG, the HTML page is
//! self-contained, output is deterministic and sharding does not change it.

mod common;

use std::path::{Path, PathBuf};

use insbench::report::{allan_plot, write_report};
use insbench::results::{RunOptions, Shard, merge, run};
use insbench::sensors::allan::AllanPoint;

/// NSY, WDN (wavelet) and FOS, so every figure family (including the paired FOS-over-WDN
/// histogram) is drawn.
const METHODS: &str = r#"
[[method]]
label = "NSY"
kind = "raw"

[[method]]
label = "WDN"
kind = "wavelet"
params = { wavelet = "db3", level = 4, threshold = "rigrsure", mode = "soft", rescaling = "one" }
segmentation = { segment_s = 5.0 }

[[method]]
label = "FOS"
kind = "fos"
segmentation = { segment_s = 5.0 }
params = { band_hz = [0.0, 0.6], constant = "first", max_terms = 6, acceptance_fraction = 0.04, iterative_passes = 1 }
"#;

fn opts(out: &Path, shard: Shard) -> RunOptions {
    RunOptions {
        jobs: Some(2),
        shard,
        out: Some(out.to_path_buf()),
        progress: false,
        ..Default::default()
    }
}

/// (stem, width, height) of every figure the small scenario must produce.
fn expected() -> Vec<(String, u32, u32)> {
    let mut v = Vec::new();
    for a in ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"] {
        v.push((format!("signals_{a}"), 1000, 800));
        v.push((format!("psd_{a}"), 1000, 600));
    }
    v.push(("trajectory".into(), 1000, 800));
    for s in [
        "horiz_error",
        "horiz_error_outage0",
        "mc_horiz_error",
        "mc_outage_horiz_error",
        "mc_improvement_fos_vs_wdn",
    ] {
        v.push((s.into(), 1000, 600));
    }
    v
}

fn crc32(bytes: &[u8]) -> u32 {
    // CRC-32 (ISO 3309), bitwise: what the PNG specification (§5.5) uses for chunk CRCs.
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Check PNG structure: signature, IHDR first with the expected size, valid CRC on every
/// chunk, at least one IDAT, IEND last. Returns (width, height).
fn check_png(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(
        &b[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} signature",
        path.display()
    );
    let mut i = 8;
    let mut chunks = Vec::new();
    let mut size = (0, 0);
    while i + 12 <= b.len() {
        let len = u32::from_be_bytes(b[i..i + 4].try_into().unwrap()) as usize;
        let kind = std::str::from_utf8(&b[i + 4..i + 8]).unwrap().to_string();
        let data = &b[i + 8..i + 8 + len];
        let crc = u32::from_be_bytes(b[i + 8 + len..i + 12 + len].try_into().unwrap());
        assert_eq!(
            crc,
            crc32(&b[i + 4..i + 8 + len]),
            "{} {kind} CRC",
            path.display()
        );
        if kind == "IHDR" {
            size = (
                u32::from_be_bytes(data[0..4].try_into().unwrap()),
                u32::from_be_bytes(data[4..8].try_into().unwrap()),
            );
            assert_eq!(data[8], 8, "bit depth");
        }
        chunks.push(kind);
        i += 12 + len;
    }
    assert_eq!(i, b.len(), "{}: trailing bytes", path.display());
    assert_eq!(chunks.first().map(String::as_str), Some("IHDR"));
    assert_eq!(chunks.last().map(String::as_str), Some("IEND"));
    assert!(chunks.iter().any(|c| c == "IDAT"));
    size
}

/// Check an SVG document: starts with <svg, ends with </svg>, has text, and its tags balance.
fn check_svg(path: &Path) {
    let s = std::fs::read_to_string(path).unwrap();
    assert!(s.starts_with("<svg"), "{}", path.display());
    assert!(s.trim_end().ends_with("</svg>"), "{}", path.display());
    assert!(s.contains("<text"), "{}: no text (labels)", path.display());
    assert!(s.contains("viewBox=\"0 0 "), "{}", path.display());
    // Every element is either self-closed or closed: count opening and closing tags.
    let opens = s.matches('<').count();
    let closes = s.matches("</").count();
    let self_closed = s.matches("/>").count();
    assert_eq!(
        opens,
        2 * closes + self_closed,
        "{}: unbalanced tags",
        path.display()
    );
}

fn build(dir: &Path) -> (PathBuf, PathBuf) {
    let s = common::small_scenario(dir, 4, 2, METHODS);
    let out = dir.join("whole");
    run(&s, &opts(&out, Shard::ALL)).unwrap();
    (s, out)
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn every_figure_is_written_and_the_page_is_self_contained() {
    let dir = tempfile::tempdir().unwrap();
    let (_, out) = build(dir.path());
    let rep = write_report(&out).unwrap();
    assert_eq!(rep, out.join("report"));
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    let html = std::fs::read_to_string(rep.join("report.html")).unwrap();
    for (stem, w, h) in expected() {
        let png = rep.join(format!("{stem}.png"));
        let svg = rep.join(format!("{stem}.svg"));
        assert_eq!(check_png(&png), (w, h), "{stem}.png size");
        let n = std::fs::metadata(&png).unwrap().len();
        assert!(n > 10_000 && n <= 200_000, "{stem}.png is {n} bytes");
        check_svg(&svg);
        let n = std::fs::metadata(&svg).unwrap().len();
        assert!(n > 5_000, "{stem}.svg is only {n} bytes");
        assert!(
            md.contains(&format!("]({stem}.png)")),
            "report.md misses {stem}.png"
        );
        assert!(
            html.contains(&format!("({stem}.png, {stem}.svg)")),
            "report.html misses {stem}"
        );
    }
    // One inline SVG per figure, and nothing fetched from outside the page.
    assert_eq!(html.matches("<svg").count(), expected().len());
    let lower = html.to_lowercase();
    for bad in [
        "http:", "https:", "src=", "url(", "<link", "<script", "href=", "@import",
    ] {
        assert!(!lower.contains(bad), "report.html contains `{bad}`");
    }
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    // Table 3 beside ours: the paper's values and our median with its interval.
    for needle in [
        "204.0",
        "118.8",
        "192.6",
        "110.4",
        "27.80",
        "17.50",
        "86.40 / 85.20",
    ] {
        assert!(md.contains(needle), "report.md lacks paper value {needle}");
    }
    assert!(md.contains("| NSY (raw) | 204.0 |"), "{md}");
    assert!(md.contains("| FOS (fos) | 27.80 |"), "{md}");
}

#[test]
fn report_is_deterministic_and_equal_for_merged_shards() {
    let dir = tempfile::tempdir().unwrap();
    let (s, whole) = build(dir.path());
    let a = write_report(&whole).unwrap();
    let first: Vec<Vec<u8>> = expected()
        .iter()
        .flat_map(|(stem, _, _)| ["png", "svg"].map(|e| read(&a.join(format!("{stem}.{e}")))))
        .collect();
    let md = read(&a.join("report.md"));
    let html = read(&a.join("report.html"));
    // Same inputs, same bytes.
    write_report(&whole).unwrap();
    let again: Vec<Vec<u8>> = expected()
        .iter()
        .flat_map(|(stem, _, _)| ["png", "svg"].map(|e| read(&a.join(format!("{stem}.{e}")))))
        .collect();
    assert!(first == again, "a second report of the same folder differs");
    assert_eq!(md, read(&a.join("report.md")));

    let parts: Vec<PathBuf> = (0..2)
        .map(|k| {
            let p = dir.path().join(format!("part{k}"));
            run(&s, &opts(&p, Shard { index: k, count: 2 })).unwrap();
            p
        })
        .collect();
    let merged = dir.path().join("merged");
    merge(&parts, &merged).unwrap();
    let b = write_report(&merged).unwrap();
    assert_eq!(
        md,
        read(&b.join("report.md")),
        "report.md differs after merging"
    );
    assert!(
        html == read(&b.join("report.html")),
        "report.html differs after merging"
    );
    for (stem, _, _) in expected() {
        for e in ["svg", "png"] {
            let f = format!("{stem}.{e}");
            assert!(
                read(&a.join(&f)) == read(&b.join(&f)),
                "{f} differs after merging"
            );
        }
    }
}

#[test]
fn absent_inputs_skip_their_figures() {
    let dir = tempfile::tempdir().unwrap();
    let (_, out) = build(dir.path());
    for f in [
        "outages.parquet",
        "outage_errors.parquet",
        "signals.parquet",
    ] {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    let rep = write_report(&out).unwrap();
    assert!(rep.join("trajectory.png").exists());
    assert!(rep.join("mc_horiz_error.svg").exists());
    for gone in ["signals_gyro_x", "psd_acc_x", "horiz_error_outage0"] {
        assert!(
            !rep.join(format!("{gone}.png")).exists(),
            "{gone} drawn without input"
        );
    }
    let html = std::fs::read_to_string(rep.join("report.html")).unwrap();
    assert!(!html.contains("signals_gyro_x"));

    // Without runs.parquet there is no report, and the error says why.
    std::fs::remove_file(out.join("runs.parquet")).unwrap();
    let err = write_report(&out).unwrap_err().to_string();
    assert!(err.contains("runs.parquet"), "{err}");
}

#[test]
fn allan_plot_writes_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    // White noise: σ_A ∝ τ^(-1/2).
    let points: Vec<AllanPoint> = (0..10)
        .map(|k| {
            let m = 1usize << k;
            AllanPoint {
                tau_s: m as f64 / 100.0,
                m,
                adev: 1e-3 / (m as f64).sqrt(),
                n_terms: 10_000 - 2 * m + 1,
                rel_error: 1.0 / (2.0 * (10_000.0 / m as f64 - 1.0)).sqrt(),
            }
        })
        .collect();
    let png = dir.path().join("a.png");
    let svg = dir.path().join("a.svg");
    allan_plot(&points, "gyro_x_radps", "rad/s", &png).unwrap();
    allan_plot(&points, "gyro_x_radps", "rad/s", &svg).unwrap();
    assert_eq!(check_png(&png), (1000, 600));
    check_svg(&svg);
    let s = std::fs::read_to_string(&svg).unwrap();
    assert!(s.contains("rad/s"));
    let err = allan_plot(&points, "t", "u", &dir.path().join("a.jpg")).unwrap_err();
    assert!(err.to_string().contains("path"), "{err}");
}
