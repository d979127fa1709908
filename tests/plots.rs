//! The shared plot ticks (`outputs::plot::ticks`) and the CF units of the NetCDF files
//! (`scene::Units`), README "Units and pictures".

use grainlaw::outputs::plot::{label_width, ticks, Along, LABEL_GAP, TICK_FONT};
use grainlaw::scene::{Dim, Units};
use std::process::Command;

/// Ranges the issue names (1.25e5…1.3e5 ran into "125000.0130000.0…"), a tiny one, one
/// across zero, huge and tiny magnitudes, a narrow one far from zero.
const RANGES: [(f64, f64); 9] = [
    (1.25e5, 1.3e5),
    (0.0, 1e-7),
    (-3.0, 4e3),
    (-1e30, 1e30),
    (0.0, 3.2e30),
    (1e-30, 7e-30),
    (0.6440, 0.6630),
    (100.0001, 100.0002),
    (-0.0213, 0.0),
];

/// Plotting lengths the figures use (chart widths and heights of `panels`, compare's
/// curve and polar panels) and a small one.
const AXIS_PX: [u32; 5] = [420, 330, 280, 240, 120];

/// Every label fits: count × (widest label + gap) ≤ axis length along x, count ×
/// (font height + gap) along y; labels are distinct, read back to the tick values
/// (label × factor within 1e-9 of the span), ticks lie inside the range, an axis of
/// 240 px or more gets at least two ticks (any at least one).
#[test]
fn ticks_never_overlap_and_read_back() {
    let reduced = Units::Reduced;
    for &(lo, hi) in &RANGES {
        for &px in &AXIS_PX {
            for along in [Along::X, Along::Y] {
                for (dim, units) in [
                    (Dim::One, &reduced),
                    (Dim::Stress, &Units::Si),
                    (Dim::Length, &Units::Si),
                    (Dim::Stress, &reduced),
                ] {
                    let t = ticks(lo..hi, dim, units, px, along);
                    let what = format!("{lo}..{hi}, {px} px, {along:?}, {dim:?}: {t:?}");
                    let n = t.labels.len() as u32;
                    let each = match along {
                        Along::X => t
                            .labels
                            .iter()
                            .map(|l| label_width(l, TICK_FONT))
                            .max()
                            .unwrap_or(0),
                        Along::Y => TICK_FONT,
                    };
                    assert!(n * (each + LABEL_GAP) <= px, "overlap: {what}");
                    let least = if px >= 240 { 2 } else { 1 };
                    assert!(n >= least, "too few ticks: {what}");
                    let mut distinct = t.labels.clone();
                    distinct.sort();
                    distinct.dedup();
                    assert_eq!(distinct.len(), t.labels.len(), "repeated label: {what}");
                    for (v, l) in t.values.iter().zip(&t.labels) {
                        let slack = 1e-9 * (hi - lo);
                        assert!(*v >= lo - slack && *v <= hi + slack, "outside: {what}");
                        let back: f64 = l.parse().unwrap_or(f64::NAN);
                        assert!(
                            (back * t.factor - v).abs() <= 1e-9 * (hi - lo),
                            "label {l} is not {v}: {what}"
                        );
                    }
                }
            }
        }
    }
    // SI prefixes from the range: 1.25e5…1.3e5 Pa is 125…130 kPa, 0…1e-7 m is 0…100 nm.
    let t = ticks(1.25e5..1.3e5, Dim::Stress, &Units::Si, 420, Along::X);
    assert_eq!(t.unit, "kPa", "{t:?}");
    assert_eq!(t.labels.first().map(String::as_str), Some("125"), "{t:?}");
    let t = ticks(0.0..1e-7, Dim::Length, &Units::Si, 420, Along::X);
    assert_eq!(t.unit, "nm", "{t:?}");
    // A dimensionless 1e30 span: a power of ten in the axis label, short tick labels.
    let t = ticks(-1e30..1e30, Dim::One, &Units::Reduced, 420, Along::X);
    assert_eq!(t.unit, "10³⁰", "{t:?}");
}

fn run(name: &str, units: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("grainlaw_plots_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene.toml");
    std::fs::write(
        &scene,
        format!(
            "{units}\n[particles]\ncount = 100\n[preparation]\npressure = 100.0\n\
             kinetic_ratio = 1e-3\n[[stage]]\npath = \"triaxial\"\nrate = 1e-4\n\
             strain = 0.002\n[output]\nrows_per_stage = 5\nparquet = false\n"
        ),
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_grainlaw"))
        .args([
            "run",
            scene.to_str().unwrap(),
            "--quiet",
            "--threads",
            "1",
            "--out",
        ])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("out/plot.png").exists(), "plot.png missing");
    dir
}

fn attr(a: Option<netcdf::Attribute>) -> String {
    match a.map(|a| a.value().unwrap()) {
        Some(netcdf::AttributeValue::Str(s)) => s,
        other => panic!("not a string attribute: {other:?}"),
    }
}

/// `series.nc` carries CF units from the scene's `units`: SI symbols for an SI scene;
/// for a reduced scene with scales the scale in SI (σ₀ = m₀/(l₀ t₀²)), the variable's
/// `reduced_units` and the reference scales as global attributes, read back with the
/// netcdf crate.
#[test]
fn netcdf_variables_carry_cf_units() {
    let (si, reduced) = std::thread::scope(|s| {
        let a = s.spawn(|| run("si", "units = \"SI\""));
        let b = s.spawn(|| {
            run(
                "reduced",
                "[units]\nsystem = \"reduced\"\nlength = 1e-3\nmass = 2e-6\ntime = 1e-4",
            )
        });
        (a.join().unwrap(), b.join().unwrap())
    });
    let f = netcdf::open(si.join("out/series.nc")).unwrap();
    for (name, unit) in [
        ("time", "s"),
        ("stress_xx", "Pa"),
        ("p", "Pa"),
        ("q", "Pa"),
        ("strain_zz", "1"),
        ("phi", "1"),
        ("kinetic_energy", "J"),
        ("mean_plastic_overlap", "m"),
    ] {
        let v = f.variable(name).unwrap();
        assert_eq!(attr(v.attribute("units")), unit, "{name}");
        assert!(v.attribute("reduced_units").is_none(), "{name}");
    }
    assert_eq!(attr(f.attribute("units_system")), "SI");

    let f = netcdf::open(reduced.join("out/series.nc")).unwrap();
    // σ₀ = 2e-6 kg / (1e-3 m · (1e-4 s)²) = 2e5 Pa; E₀ = 2e-6 · 1e-6 / 1e-8 = 2e-4 J;
    // t₀ = 1e-4 s; strain stays dimensionless.
    let expect = |name: &str, value: f64, symbol: &str| {
        let v = f.variable(name).unwrap();
        let u = attr(v.attribute("units"));
        let (number, sym) = u.split_once(' ').unwrap_or_else(|| panic!("{name}: {u}"));
        let x: f64 = number.parse().unwrap();
        assert!((x / value - 1.0).abs() < 1e-12, "{name}: {u}");
        assert_eq!(sym, symbol, "{name}");
        assert!(v.attribute("reduced_units").is_some(), "{name}");
    };
    expect("p", 2e5, "Pa");
    expect("kinetic_energy", 2e-4, "J");
    expect("time", 1e-4, "s");
    expect("mean_plastic_overlap", 1e-3, "m");
    assert_eq!(
        attr(f.variable("strain_zz").unwrap().attribute("units")),
        "1"
    );
    assert!(attr(f.attribute("reference_length")).contains("= 1e-3 m"));
    let stress = attr(f.attribute("reference_stress"));
    let x: f64 = stress
        .split("= ")
        .last()
        .and_then(|t| t.strip_suffix(" Pa"))
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("{stress}"));
    assert!((x / 2e5 - 1.0).abs() < 1e-12, "{stress}");
    for d in [si, reduced] {
        std::fs::remove_dir_all(d).unwrap();
    }
}
