//! Two-sphere collisions through the full engine against closed forms
//! (Luding's lecture; MercuryDPM's and LAMMPS' documentation). Each test names its formula
//! and tolerance.

use clap::Parser;
use grainlaw::cli::collide::{run, CollideArgs, CollideReport};

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: CollideArgs,
}

fn collide(flags: &str) -> CollideReport {
    let argv = std::iter::once("collide").chain(flags.split_whitespace());
    let cli = Cli::try_parse_from(argv).expect("valid flags");
    run(&cli.args).expect("the collision runs")
}

fn rel(measured: f64, analytic: Option<f64>) -> f64 {
    let a = analytic.expect("a closed form exists for this case");
    ((measured - a) / a).abs()
}

/// Errors (duration, restitution, max overlap) at one set-up.
fn errors(flags: &str) -> [f64; 3] {
    let r = collide(flags);
    [
        rel(r.measured.contact_duration, r.analytic.contact_duration),
        rel(r.measured.restitution, r.analytic.restitution),
        rel(r.measured.max_overlap, r.analytic.max_overlap),
    ]
}

/// Linear spring-dashpot, both parameterisations: t_c = π/ω, e = exp(−η0 t_c),
/// δ_max = (v/ω0) exp(−(η0/ω) arctan(ω/η0)). Spec: within 1e-3 at dt = t_c/50 and
/// within 1e-5 at t_c/500, falling as dt². The impact instant is swept across the step
/// so that no figure rests on a lucky alignment.
#[test]
fn linear_spring_dashpot_converges_second_order_in_both_parameterisations() {
    let cases = [
        "--contact-time 1e-3 --restitution 0.8",
        // The reference's canonical case: m = 1, k = 1e5, e = 0.8 -> γ = 31.6852.
        "--stiffness 1e5 --damping 31.6852",
    ];
    for case in cases {
        for phase in [0.0, 0.25, 0.5, 0.75, 0.95] {
            let coarse = errors(&format!("{case} --dt-fraction 50 --onset-phase {phase}"));
            let fine = errors(&format!("{case} --dt-fraction 500 --onset-phase {phase}"));
            for k in 0..3 {
                assert!(
                    coarse[k] < 1e-3,
                    "{case} phase {phase} quantity {k}: {:e} at t_c/50",
                    coarse[k]
                );
                assert!(
                    fine[k] < 1e-5,
                    "{case} phase {phase} quantity {k}: {:e} at t_c/500",
                    fine[k]
                );
                // Second order: a tenth of dt gives a hundredth of the error; 40 leaves
                // room for the error's own phase dependence (first order would give 10).
                if coarse[k] > 1e-6 {
                    assert!(
                        coarse[k] / fine[k] > 40.0,
                        "{case} phase {phase} quantity {k}: ratio {}",
                        coarse[k] / fine[k]
                    );
                }
            }
        }
    }
}

/// Stronger damping is still second order, with a constant that grows with η0 dt (the
/// dashpot's predicted velocity lags the jump at touching by O(dt)): worst phase
/// measured 2.3e-3 (e = 0.5) and 5.2e-3 (e = 0.3) at t_c/50, a hundredth of that at
/// t_c/500. The bound is the e = 0.3 measurement plus 20 %.
#[test]
fn strongly_damped_linear_contact_is_second_order_too() {
    for (e, phase) in [(0.5, 0.0), (0.5, 0.6), (0.3, 0.0), (0.3, 0.5), (0.3, 0.9)] {
        let case = format!("--contact-time 1e-3 --restitution {e} --onset-phase {phase}");
        let coarse = errors(&format!("{case} --dt-fraction 50"));
        let fine = errors(&format!("{case} --dt-fraction 500"));
        for k in 0..3 {
            assert!(
                coarse[k] < 6.3e-3 && fine[k] < 6.3e-5,
                "phase {phase} quantity {k}: {coarse:?} {fine:?}"
            );
            assert!(
                coarse[k] / fine[k] > 40.0,
                "phase {phase} quantity {k}: {coarse:?} {fine:?}"
            );
        }
    }
}

/// The closed forms themselves against the reference's digits.
#[test]
fn linear_closed_forms_match_the_reference_digits() {
    // Canonical: m1 = m2 = 1 (r = 0.5, ρ = 1.909859), k = 1e5, γ = 31.6852.
    let r = collide("--stiffness 1e5 --damping 31.6852");
    assert!(rel(7.04251e-3, r.analytic.contact_duration) < 2e-6);
    assert!(rel(0.8, r.analytic.restitution) < 2e-6);
    assert!(rel(2.01010e-3, r.analytic.max_overlap) < 5e-6);
    // MercuryDPM: t_c = 1e-3, e = 0.5, mass = 2 m_red = 1 -> k = 5.1750287e6, γ = 693.14718.
    let law = grainlaw_rve::contact::LinearSpringDashpot::from_contact_time(1e-3, 0.5, 0.5);
    assert!(((law.k - 5.1750287e6) / 5.1750287e6).abs() < 1e-7);
    assert!(((law.gamma - 693.14718) / 693.14718).abs() < 1e-7);
}

/// Elastic Hertz: δ_max = (15 m* v²/(16 E* sqrt(R*)))^{2/5}, t_c = 2.94328 δ_max/v.
/// Canonical case d = 1, m = 1, E* = 1e5 (E = 2e5, ν = 0), v = 1: t_c = 0.0286827,
/// δ_max = 0.00974515. Spec: within 1e-3 at t_c/50.
#[test]
fn elastic_hertz_duration_and_overlap() {
    let r = collide("--normal hertz --youngs 2e5 --poisson 0");
    assert!(rel(0.0286827, r.analytic.contact_duration) < 2e-5);
    assert!(rel(0.00974515, r.analytic.max_overlap) < 2e-6);
    for phase in [0.0, 0.5, 0.9] {
        let e = errors(&format!(
            "--normal hertz --youngs 2e5 --onset-phase {phase}"
        ));
        assert!(e[0] < 1e-3 && e[2] < 1e-3, "phase {phase}: {e:?}");
        assert!(e[1] < 1e-4, "elastic restitution {e:?}");
    }
}

/// Damped Hertz (MercuryDPM's D = sqrt(5 ln²e/(ln²e + π²))) gives only approximately
/// the target restitution; MercuryDPM's own test allows 1e-2, and so does the spec.
#[test]
fn damped_hertz_restitution_within_one_percent_of_target() {
    for e in [0.3, 0.5, 0.7, 0.9] {
        let r = collide(&format!("--normal hertz --youngs 2e5 --restitution {e}"));
        let err = (r.measured.restitution - e).abs();
        assert!(err < 1e-2, "e = {e}: measured {}", r.measured.restitution);
    }
}

/// Sticking throughout, no damping: β = −cos(π sqrt(7 k_t / (2 k_n))) for solid spheres.
/// The closed form takes the lever arm as the radius; the engine uses r − δ/2, an
/// O(δ/r) difference (5e-3 at δ/r = 4e-3), so the impact is made stiff and slow:
/// δ/r ≈ 4e-5. Friction 1e12 stands for "infinite"; then, unless k_t/k_n = 2/7, the
/// spring is still loaded when the spheres part, a force jump the engine resolves only
/// to first order (k_t/k_n = 0.5: 1.4e-2 at t_c/100, 2.5e-3 at t_c/500, 5e-4 at
/// t_c/2000), hence dt = t_c/2000. Tolerance 1e-3 (spec). With finite friction the
/// tangential force vanishes with f_n at parting and there is no jump.
#[test]
fn sticking_tangential_restitution() {
    for ratio in [2.0f64 / 7.0, 0.2, 0.5, 1.0] {
        let r = collide(&format!(
            "--stiffness 1e7 --speed 0.1 --tangential-speed 0.001 --friction 1e12 \
             --tangential-stiffness-ratio {ratio} --dt-fraction 2000"
        ));
        let expected = -(std::f64::consts::PI * (3.5 * ratio).sqrt()).cos();
        let got = r.measured.tangential_restitution.unwrap();
        assert!(rel(expected, r.analytic.tangential_restitution) < 1e-12);
        assert!(
            (got - expected).abs() < 1e-3,
            "k_t/k_n = {ratio}: β = {got}, expected {expected}"
        );
    }
}

/// Gross sliding from the first instant (k_t v_t > μ_s k_n v_n throughout): β = −1 +
/// 7 μ_d v_n / v_t (impulse μ_d 2 m_red v_n, contact-point mobility 3.5/m_red).
/// Tolerance 1e-3 at δ/r ≈ 4e-5 (see the sticking test for why).
#[test]
fn gross_sliding_tangential_restitution() {
    let r = collide(
        "--stiffness 1e7 --speed 0.1 --tangential-speed 0.02 --friction 0.01 --dt-fraction 500",
    );
    let expected = -1.0 + 7.0 * 0.01 * 0.1 / 0.02;
    assert!(rel(expected, r.analytic.tangential_restitution) < 1e-12);
    let got = r.measured.tangential_restitution.unwrap();
    assert!(
        (got - expected).abs() < 1e-3,
        "β = {got}, expected {expected}"
    );
}

/// Static vs dynamic friction: with k_t v_t / (k_n v_n) = (2/7)(0.05) ≈ 0.0143 the
/// sticking solution needs μ ≥ 0.0143. μ_s = 0.02 holds it (β = −cos π = 1 whatever μ_d
/// is, since the contact never slides); μ_s = μ_d = 0.01 lets it slide.
#[test]
fn static_friction_distinguished_from_dynamic() {
    let base = "--stiffness 1e7 --speed 0.1 --tangential-speed 0.005 --dt-fraction 500";
    let beta = |mu: &str| {
        collide(&format!("{base} {mu}"))
            .measured
            .tangential_restitution
            .unwrap()
    };
    let stick_hi = beta("--friction 0.02 --dynamic-friction 0.02");
    let stick_lo = beta("--friction 0.02 --dynamic-friction 0.01");
    let slide = beta("--friction 0.01 --dynamic-friction 0.01");
    assert!((stick_hi - 1.0).abs() < 1e-3, "sticking β = {stick_hi}");
    assert_eq!(
        stick_hi, stick_lo,
        "μ_d must not matter while the contact sticks"
    );
    assert!(
        stick_lo - slide > 0.1,
        "μ_s > μ_d must change the outcome: {stick_lo} vs {slide}"
    );
}

#[test]
fn bad_collision_input_is_refused_with_the_field_name() {
    let argv = ["collide", "--contact-time", "1e-3", "--restitution", "1.5"];
    let cli = Cli::try_parse_from(argv).unwrap();
    let err = run(&cli.args).unwrap_err().to_string();
    assert!(
        err.contains("restitution") && err.contains("1.5") && err.contains("0 < e <= 1"),
        "{err}"
    );
    let cli = Cli::try_parse_from(["collide", "--stiffness=-1"]).unwrap();
    let err = run(&cli.args).unwrap_err().to_string();
    assert!(err.contains("stiffness") && err.contains("> 0"), "{err}");
}

/// The scene's parameterisation by stiffness and restitution: the per-mass dashpot
/// gives exactly e for the reference pair (closed form of the damped oscillator,
/// the damped oscillator: e = exp(−η0 π/ω)), to round-off.
#[test]
fn stiffness_and_restitution_give_the_restitution_of_the_reference_pair() {
    use grainlaw_rve::contact::LinearSpringDashpot;
    for e in [0.3, 0.5, 0.8, 0.95] {
        let law = LinearSpringDashpot::with_restitution(1e5, e, 0.26);
        let (_, got, _) = law.analytic(0.26, 1.0).expect("underdamped");
        assert!((got - e).abs() < 1e-12, "e = {e}: {got}");
    }
}
