//! A file of a newer minor version reads, with one warning on stderr naming the file and
//! both versions, however often the process opens it. The test runs itself as a child
//! process (`FOAM_NEWER_MINOR_CHILD=FILE`) to see that process's stderr.

use foam_formats::bubbles::{BubblesReader, ParquetFrameWriter, SCHEMA};
use foam_testkit::fixture::{bubbles_meta, sample_run};
use std::process::Command;

#[test]
fn a_newer_minor_version_reads_with_one_warning_on_stderr() {
    if let Some(p) = std::env::var_os("FOAM_NEWER_MINOR_CHILD") {
        let p = std::path::PathBuf::from(p);
        for _ in 0..3 {
            let r = BubblesReader::open(&p).unwrap();
            assert_eq!(r.read_frame(0).unwrap(), sample_run(0)[0]);
        }
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("newer.parquet");
    let frames = sample_run(0);
    let mut m = bubbles_meta(&frames, "", "");
    m.schema = "foam.bubbles/1.4".into();
    let mut w = ParquetFrameWriter::create(&p).unwrap();
    for f in &frames {
        w.write_frame(f).unwrap();
    }
    w.finish(&m, &p).unwrap();
    let o = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "a_newer_minor_version_reads_with_one_warning_on_stderr",
        ])
        .arg("--nocapture")
        .env("FOAM_NEWER_MINOR_CHILD", &p)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let warnings: Vec<&str> = err.lines().filter(|l| l.starts_with("warning:")).collect();
    assert_eq!(warnings.len(), 1, "{err}");
    for needle in [
        p.display().to_string(),
        "\"foam.bubbles/1.4\"".to_string(),
        format!("\"{SCHEMA}\""),
    ] {
        assert!(
            warnings[0].contains(&needle),
            "{needle} not in {}",
            warnings[0]
        );
    }
}
