//! `grainlaw compare` (issue 12, section 2): the compare file's validation, which variants
//! share the common preparation, and end to end on the shipped friction example at a
//! small size, with the known friction trend.

use grainlaw::scene::generate::random_packing;
use grainlaw::studies::compare::{CompareFile, Preparation};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn example(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/scenes")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("grainlaw_compare_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn parse(text: &str) -> Result<CompareFile, String> {
    CompareFile::from_toml(text, Path::new("."))
}

/// The friction example with one part of its text replaced (which must be there).
fn friction_with(from: &str, to: &str) -> String {
    let text = example("compare_friction_rolling.toml");
    assert!(text.contains(from), "{from:?} is in the example");
    text.replacen(from, to, 1)
}

#[test]
fn examples_parse_and_share_what_they_say() {
    // Friction and rolling coefficients are set by a stage after a frictionless
    // preparation: the four variants share it.
    let f = parse(&example("compare_friction_rolling.toml")).unwrap();
    assert_eq!(f.variants.len(), 4);
    assert!(f
        .variants
        .iter()
        .all(|v| v.preparation == Preparation::Shared));
    // Another normal law makes another packing: only the base law shares.
    let c = parse(&example("compare_contact_models.toml")).unwrap();
    let prep: Vec<Preparation> = c.variants.iter().map(|v| v.preparation).collect();
    assert_eq!(
        prep,
        [
            Preparation::Shared,
            Preparation::Own,
            Preparation::Own,
            Preparation::Own
        ]
    );
    assert!(c.variants[1].why_own.contains("normal law"));
    assert_eq!(c.paths.len(), 2);
}

#[test]
fn seed_k_is_one_packing_for_every_variant() {
    // Seed k of every variant, shared or prepared on its own, starts from one random
    // packing; different seeds from different ones.
    let c = parse(&example("compare_contact_models.toml")).unwrap();
    let packing = |v: usize, k: usize| {
        let s = c.scene(v, k);
        random_packing(&s.particles, s.preparation.initial_volume_fraction, s.seed)
            .unwrap()
            .particles
            .x
    };
    for k in 0..c.seeds {
        for v in 1..c.variants.len() {
            assert_eq!(packing(v, k), packing(0, k), "variant {v}, seed {k}");
        }
    }
    assert_ne!(packing(0, 0), packing(0, 1));
}

#[test]
fn a_rolling_model_the_base_lacks_is_prepared_on_its_own() {
    // Without the base's μ_r = 0 rolling part the rolling variant has another kernel.
    let text = friction_with(
        "[contact.rolling]\nmodel = \"coulomb\"\nfriction = 0.0\n",
        "",
    )
    .replace(
        "contact.rolling = { friction = 0.1 }",
        "contact.rolling = { model = \"coulomb\", friction = 0.1 }",
    );
    let f = parse(&text).unwrap();
    let v = &f.variants[3];
    assert_eq!(v.preparation, Preparation::Own);
    assert!(v.why_own.contains("rolling model"), "{}", v.why_own);
    assert_eq!(f.variants[0].preparation, Preparation::Shared);
}

#[test]
fn bad_files_are_refused_with_field_value_and_range() {
    let cases: [(&str, &str, &[&str]); 9] = [
        (
            "seeds = 3",
            "seeds = 1",
            &["compare.seeds", "= 1", "2 ..= 1000"],
        ),
        (
            "name = \"mu0.1\"",
            "name = \"mu0\"",
            &["compare.variant.name", "mu0", "distinct"],
        ),
        (
            "name = \"mu0.1\"",
            "name = \"mu 0.1/x\"",
            &["compare.variant.name", "mu 0.1/x", "A-Z a-z 0-9"],
        ),
        (
            "strain = 0.15",
            "strain = 0.15\nfriction = 0.3",
            &[
                "compare.path[0].friction",
                "the variants set the contact law",
            ],
        ),
        (
            "strain = 0.15",
            "strain = 0.15\nuntil = \"q/p > 0.5\"",
            &["compare.path[0].strain", "one strain axis"],
        ),
        (
            "contact.tangential = { friction = 0.1 }",
            "contact.tangential = { friction = -0.1 }",
            &["mu0.1", "friction", "-0.1", ">= 0"],
        ),
        (
            "contact.tangential = { friction = 0.1 }",
            "contact.tangential = { friction = 0.1 }\nscene = \"x.toml\"",
            &["mu0.1", "contact, scene", "both", "one of them"],
        ),
        (
            "name = \"mu0.1\"",
            "name = \"mu0.1\"\nseed = 3",
            &["[compare]", "unknown field", "seed"],
        ),
        (
            "[compare]",
            "[compare]\n[[stage]]",
            &["[[stage]]", "[[compare.path]]"],
        ),
    ];
    for (from, to, wanted) in cases {
        let e = parse(&friction_with(from, to)).expect_err(to);
        for w in wanted {
            assert!(e.contains(w), "{to:?}: {e:?} should name {w:?}");
        }
    }
    let e = parse("[particles]\ncount = 10\n").unwrap_err();
    assert!(e.contains("no [compare] table"), "{e}");
}

/// `compare.csv` as (variant → column → value).
fn read_compare_csv(path: &Path) -> HashMap<String, HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let row: HashMap<String, String> = header
                .iter()
                .zip(&cells)
                .map(|(h, c)| (h.to_string(), c.to_string()))
                .collect();
            (row["variant"].clone(), row)
        })
        .collect()
}

fn num(row: &HashMap<String, String>, column: &str) -> f64 {
    row[column]
        .parse()
        .unwrap_or_else(|_| panic!("{column} = {}", row[column]))
}

#[test]
fn friction_example_end_to_end_shows_the_friction_trend() {
    let dir = scratch("friction");
    // The shipped example, small: 250 spheres, 2 seeds, an axial strain of 0.05 (past
    // the peak of every variant, which lies below 0.03), plus a Hertz variant read from
    // a scene file, prepared on its own.
    let text = example("compare_friction_rolling.toml")
        .replacen("count = 500", "count = 250", 1)
        .replacen("seeds = 3", "seeds = 2", 1)
        .replacen("strain = 0.15", "strain = 0.05", 1)
        + "\n[[compare.variant]]\nname = \"hertz\"\nscene = \"hertz.toml\"\n";
    std::fs::write(
        dir.join("hertz.toml"),
        "[contact.normal]\nmodel = \"hertz\"\n[contact.tangential]\nmodel = \"coulomb\"\n\
         friction = 0.5\n[contact.rolling]\nmodel = \"coulomb\"\nfriction = 0.0\n",
    )
    .unwrap();
    let file = dir.join("compare.toml");
    std::fs::write(&file, &text).unwrap();
    let out = dir.join("out");
    let started = std::time::Instant::now();
    let run = Command::new(env!("CARGO_BIN_EXE_grainlaw"))
        .args(["compare", file.to_str().unwrap(), "--out"])
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    eprintln!("compare: {:.1} s", started.elapsed().as_secs_f64());
    assert!(
        stderr.contains("variant \"hertz\" is prepared with its own law"),
        "{stderr}"
    );
    for name in ["compare.csv", "curves.nc", "compare.png", "summary.json"] {
        let len = std::fs::metadata(out.join(name)).map_or(0, |m| m.len());
        assert!(len > 0, "{name} written");
    }
    let png = std::fs::read(out.join("compare.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let rows = read_compare_csv(&out.join("compare.csv"));
    let names = ["mu0", "mu0.1", "mu0.5", "mu0.5_rolling0.1", "hertz"];
    for v in names {
        assert!(out.join("curves").join(format!("{v}.csv")).exists(), "{v}");
        let want = if v == "hertz" { "own" } else { "shared" };
        assert_eq!(rows[v]["preparation"], want, "{v}");
        assert_eq!(rows[v]["seeds"], "2");
    }

    // The known trend (Radjai et al. 1998; Azéma & Radjai 2014; for frictionless
    // spheres Peyneau & Roux 2008, residual q/p ≈ 0.2): friction lets the contact
    // network carry shear through tangential forces and sustain a more anisotropic
    // contact fabric, so the residual stress ratio and the contact-normal anisotropy
    // grow from μ = 0 to μ = 0.5. Measured here (250 spheres, 2 seeds, mean ± standard
    // error): q/p 0.18 ± 0.05 against 1.16 ± 0.06, a_c 0.24 ± 0.05 against 1.07 ± 0.03,
    // 13 and 14 standard errors apart (3 seeds of 500 spheres to ε = 0.15: 23 each);
    // three are asked, with the errors of this run.
    for q in ["residual_stress_ratio", "residual_contact_anisotropy"] {
        let (m0, e0) = (
            num(&rows["mu0"], &format!("{q}_mean")),
            num(&rows["mu0"], &format!("{q}_sem")),
        );
        let (m5, e5) = (
            num(&rows["mu0.5"], &format!("{q}_mean")),
            num(&rows["mu0.5"], &format!("{q}_sem")),
        );
        eprintln!("{q}: μ = 0: {m0:.3} ± {e0:.3}; μ = 0.5: {m5:.3} ± {e5:.3}");
        assert!(e0 > 0.0 && e5 > 0.0, "{q}: a standard error over the seeds");
        let z = (m5 - m0) / (e0 * e0 + e5 * e5).sqrt();
        assert!(
            z > 3.0,
            "{q}: μ = 0.5 above μ = 0 by {z:.1} standard errors"
        );
    }

    // Stress–force–fabric (Ouadfel & Rothenburg 2001; Azéma & Radjai): to first order
    // in the anisotropies q/p = 2/5 (a_c + a_l + a_n + a_t). The truncation leaves
    // terms of second order, measured at 1–6 % here (1–14 % at 200 spheres) (largest without friction, where
    // the stress ratio itself is small); 25 % is allowed.
    for v in names {
        let r = &rows[v];
        let qp = num(r, "residual_stress_ratio_mean");
        let sum: f64 = ["contact", "branch", "normal_force", "tangential_force"]
            .iter()
            .map(|a| num(r, &format!("residual_{a}_anisotropy_mean")))
            .sum();
        let rel = (0.4 * sum - qp).abs() / qp;
        eprintln!(
            "{v}: q/p {qp:.3}, 2/5 Σa {:.3} ({:.0} %)",
            0.4 * sum,
            100.0 * rel
        );
        assert!(rel < 0.25, "{v}: q/p {qp} against 2/5 Σa {}", 0.4 * sum);
    }

    // The shared variants start from one packing (the same φ and p at strain 0);
    // the Hertz variant from its own.
    let first = |v: &str, col: &str| -> f64 {
        let text = std::fs::read_to_string(out.join("curves").join(format!("{v}.csv"))).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let k = header.iter().position(|h| *h == col).unwrap();
        lines
            .next()
            .unwrap()
            .split(',')
            .nth(k)
            .unwrap()
            .parse()
            .unwrap()
    };
    for col in ["phi_mean", "p_mean"] {
        for v in ["mu0.1", "mu0.5", "mu0.5_rolling0.1"] {
            assert_eq!(first(v, col), first("mu0", col), "{v} {col}");
        }
        assert_ne!(first("hertz", col), first("mu0", col), "hertz {col}");
    }

    // curves.nc: the variants, the grid and the mean and error of each series.
    let nc = netcdf::open(out.join("curves.nc")).unwrap();
    assert_eq!(nc.dimension("variant").unwrap().len(), names.len());
    assert_eq!(nc.dimension("strain").unwrap().len(), 101);
    for var in [
        "triaxial_strain",
        "triaxial_stress_ratio_mean",
        "triaxial_stress_ratio_sem",
        "triaxial_contact_anisotropy_sem",
        "shared_preparation",
    ] {
        assert!(nc.variable(var).is_some(), "{var} in curves.nc");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
