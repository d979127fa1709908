//! Contact laws chosen by name: the reshaped code reproduces the stored results of the
//! code before it, and a bad law name, a bad combination, a bad field or an old-form
//! scene is refused before anything runs, with the table, the field, the value and the
//! valid choices.

mod common;
use common::{fresh_dir, grainlaw, repo};

use std::path::Path;

/// A CSV file as its header and rows of numbers.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

/// Every value of `got` equals `want` to round-off: |a − b| ≤ 1e-10 max(|a|, |b|) +
/// 1e-12 × the column's largest magnitude (a column that crosses zero, like an
/// off-diagonal fabric component, is compared on its own scale).
///
/// The references were written before the reshaping of issue 10 and written again
/// once, deliberately, when the springs' half-step increments took the half-step
/// geometry (issue 11's energy bookkeeping: it made a frictional packing's energy
/// second order in dt), and a second time when the servo came to read the contact
/// virial the force pass sums (issue 13: the stress at the positions the forces were
/// evaluated at, before the O(dt²) position corrections of the pairs that touched or
/// parted, which moves the servo's last bits and so draws another realisation of each
/// packing; `rve/tests/energy.rs` bounds the difference); they guard against every
/// other change of the dynamics.
///
/// Why round-off and not bit for bit: the reference was written before the reshaping,
/// whose one definition of the sphere volume (4/3 π r^3 by `powi`, was r·r·r in the
/// coarse graining) moves the fabric by up to 2e-13 relative. Everything the dynamics
/// depends on (masses, the packing's cell, the law's coefficients, the kernel's order of
/// operations) is unchanged, so strain, stress, φ and coordination match bit for bit; a
/// change there would make the sheared packing diverge from the reference far beyond
/// 1e-10 (it is chaotic), so this test would catch it.
fn assert_same_table(reference: &Path, got: &Path) {
    let (h0, r0) = read_csv(reference);
    let (h1, r1) = read_csv(got);
    assert_eq!(r0.len(), r1.len(), "rows of {}", got.display());
    // Columns added since the reference (new outputs) are allowed; every reference
    // column must be there with its values.
    for (c, name) in h0.iter().enumerate() {
        let Some(c1) = h1.iter().position(|h| h == name) else {
            panic!("{}: column {name} is gone", got.display());
        };
        let scale = r0
            .iter()
            .map(|r| r[c].abs())
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max);
        for (k, (a, b)) in r0.iter().zip(&r1).enumerate() {
            let (a, b) = (a[c], b[c1]);
            if a.is_nan() && b.is_nan() {
                continue;
            }
            let tol = 1e-10 * a.abs().max(b.abs()) + 1e-12 * scale;
            assert!(
                (a - b).abs() <= tol,
                "{}: row {k}, {name}: reference {a:e}, now {b:e}",
                got.display()
            );
        }
    }
}

/// Issue 10, item 1: the quickstart (500 spheres, frictionless preparation, triaxial
/// compression with μ = 0.5 to ε = 0.05) gives the series the code before the
/// reshaping wrote (`tests/reference/quickstart/series.csv`, from the old-form scene of
/// the same content).
#[test]
fn quickstart_reproduces_the_reference_series() {
    let out = fresh_dir("quickstart");
    let o = grainlaw(&[
        "run",
        repo("data/scenes/quickstart.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_table(
        &repo("tests/reference/quickstart/series.csv"),
        &out.join("series.csv"),
    );
    std::fs::remove_dir_all(&out).unwrap();
}

/// Issue 10, item 1: one sweep state (300 spheres at p = 300: probes, a triaxial and an
/// oedometric path) gives the table and the path series of the code before.
#[test]
fn sweep_state_reproduces_the_reference_table() {
    let out = fresh_dir("sweep_state");
    let o = grainlaw(&[
        "table",
        repo("tests/reference/sweep_state.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let reference = repo("tests/reference/sweep_state");
    for file in [
        "table.csv",
        "paths/triaxial_p300.csv",
        "paths/oedometric_p300.csv",
    ] {
        assert_same_table(&reference.join(file), &out.join(file));
    }
    std::fs::remove_dir_all(&out).unwrap();
}

const HEAD: &str = r#"
[particles]
count = 50
[preparation]
pressure = 100.0
[[stage]]
path = "triaxial"
strain = 0.01
"#;

/// `grainlaw run` of `HEAD` plus `contact`: its stderr, after checking that it failed
/// and wrote nothing.
fn refused(name: &str, contact: &str) -> String {
    let dir = fresh_dir(name);
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, format!("{HEAD}\n{contact}")).unwrap();
    let out = dir.join("out");
    let o = grainlaw(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success(), "{name}: must be refused");
    assert!(
        !out.exists(),
        "{name}: refused before anything runs or is written"
    );
    std::fs::remove_dir_all(&dir).unwrap();
    err
}

/// Issue 10, item 4: each refusal names the table, the field, the value and the valid
/// choices.
#[test]
fn bad_laws_combinations_and_fields_are_refused_with_the_valid_choices() {
    // A law name that is not registered.
    let err = refused("name", "[contact.normal]\nmodel = \"hertzian\"\n");
    for part in [
        "[contact.normal]",
        "model",
        "\"hertzian\"",
        "linear",
        "hertz",
    ] {
        assert!(err.contains(part), "bad name, `{part}` missing: {err}");
    }
    // A bad combination: a stage that sets friction on a frictionless law.
    let err = refused(
        "combination",
        "[contact.tangential]\nmodel = \"none\"\n[[stage]]\npath = \"isotropic\"\nstrain = 0.01\nfriction = 0.3\n",
    );
    for part in [
        "stage[1].friction",
        "tangential.friction",
        "model = \"coulomb\"",
    ] {
        assert!(
            err.contains(part),
            "bad combination, `{part}` missing: {err}"
        );
    }
    // A field out of range.
    let err = refused(
        "field",
        "[contact.tangential]\nmodel = \"coulomb\"\nfriction = 0.3\ndynamic_friction = 0.4\n",
    );
    for part in [
        "[contact.tangential]",
        "dynamic_friction",
        "0.4",
        "<= friction = 0.3",
    ] {
        assert!(err.contains(part), "bad field, `{part}` missing: {err}");
    }
    // A field the law does not have.
    let err = refused(
        "unknown",
        "[contact.normal]\nmodel = \"hertz\"\nstiffness = 1e5\n",
    );
    for part in ["stiffness", "youngs", "poisson", "restitution"] {
        assert!(err.contains(part), "unknown field, `{part}` missing: {err}");
    }
}

/// Issue 10: an old-form `[contact]` is refused with the same scene's contact in the
/// new form, which then runs.
#[test]
fn an_old_form_scene_is_shown_its_new_form() {
    let err = refused(
        "old",
        "[contact]\nstiffness = 2e5\nrestitution = 0.4\nfriction = 0.3\n",
    );
    let new_form = err
        .split_once("new form:\n\n")
        .map(|(_, f)| f.to_string())
        .unwrap_or_else(|| panic!("no new form in: {err}"));
    for part in [
        "[contact.normal]",
        "model = \"linear\"",
        "stiffness = 200000",
        "restitution = 0.4",
        "[contact.tangential]",
        "model = \"coulomb\"",
        "friction = 0.3",
    ] {
        assert!(new_form.contains(part), "`{part}` missing: {new_form}");
    }
    let scene: String = format!("{HEAD}\n{new_form}");
    let parsed = grainlaw::scene::Scene::from_toml(&scene);
    assert!(parsed.is_ok(), "the new form parses: {parsed:?}");
}
