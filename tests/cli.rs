//! The `grainlaw` binary end to end.

use std::process::Command;

fn grainlaw(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_grainlaw"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// `collide --json` prints one object `{"measured": {...}, "analytic": {...}}` with the
/// documented keys; the canonical linear case (contact_laws.md) reads back its t_c.
#[test]
fn collide_json_has_measured_and_analytic_objects() {
    let out = grainlaw(&[
        "collide",
        "--normal",
        "linear",
        "--contact-time",
        "1e-3",
        "--restitution",
        "0.8",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for side in ["measured", "analytic"] {
        for key in [
            "contact_duration",
            "restitution",
            "max_overlap",
            "tangential_restitution",
        ] {
            assert!(v[side].get(key).is_some(), "{side}.{key} missing in {v}");
        }
    }
    let t_c = v["measured"]["contact_duration"].as_f64().unwrap();
    assert!((t_c - 1e-3).abs() < 1e-6, "t_c = {t_c}");
    assert!(v["analytic"]["tangential_restitution"].is_null());
}

#[test]
fn collide_table_and_clear_errors() {
    let out = grainlaw(&["collide", "--normal", "hertz", "--youngs", "2e5"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("contact_duration") && text.contains("rel. err"),
        "{text}"
    );
    let out = grainlaw(&["collide", "--normal", "hertz"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("youngs"), "{err}");
}
