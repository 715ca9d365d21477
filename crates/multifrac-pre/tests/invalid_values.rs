//! `PreError::InvalidValue`: every kind of bad value, each triggered once through the public
//! API, carries the parameter, the value given and what was expected.
//!
//! Source of every expected value: the admissible ranges documented on the configs
//! (`MeshConfig`: growth in (1, 2), 3 to 100000 boundary segments; `single_particle`: the
//! particle must fit its cell; templates: a band holds element centroids, a notch lies inside
//! the span; band specimens: whole cells, a band width, no notch, the structured grid; a
//! cracking zone names at least one set) and the inputs written here; numbers are compared
//! exactly because they are the inputs passed through, not computed.
use multifrac_pre::band::{build_band_specimen, BandConfig};
use multifrac_pre::cohesive::CohesiveConfig;
use multifrac_pre::error::{BadValue, Param, PreError, Range, Scope};
use multifrac_pre::generate::{single_particle, SingleCell, POLYGON_MARGIN};
use multifrac_pre::mesher::MeshConfig;
use multifrac_pre::pipeline::{PrepConfig, Source};
use multifrac_pre::templates::{build_specimen, Notch, Specimen, TemplateConfig, TemplateMesh};

/// The parameter and problem of an `InvalidValue`, or a panic naming what came instead.
fn invalid(r: Result<impl std::fmt::Debug, PreError>) -> (Param, BadValue, String) {
    match r {
        Err(e @ PreError::InvalidValue { .. }) => {
            let text = e.to_string();
            let PreError::InvalidValue { param, problem } = e else { unreachable!() };
            (param, problem, text)
        }
        other => panic!("expected InvalidValue, got {other:?}"),
    }
}

/// A three-point-bending band specimen that builds (50 × 10 beam, band 10 wide, cells of 5).
fn band_config() -> BandConfig {
    let mut template = TemplateConfig::new(Specimen::ThreePointBending { span: 50.0, height: 10.0, overhang: 0.0, notch: None }, 5.0);
    template.band_width = Some(10.0);
    BandConfig { template, cell_size: 5.0, fraction: 0.2, shape: SingleCell::Circle, mesh: MeshConfig::new(1.0), cohesive: None }
}

/// Setup: growth rate 2.5 (admissible: the open interval (1, 2)). Expected: OutOfRange at
/// `mesh.growth_rate` with the value and that interval, and a message naming all three.
#[test]
fn real_out_of_range() {
    let cfg = MeshConfig { growth_rate: 2.5, ..MeshConfig::new(0.1) };
    let (param, problem, text) = invalid(cfg.validate());
    assert_eq!(param, Param::new(Scope::Mesh, "growth_rate"));
    assert_eq!(problem, BadValue::OutOfRange { value: 2.5, range: Range::open(1.0, 2.0) });
    for part in ["mesh.growth_rate", "2.5", "(1, 2)"] {
        assert!(text.contains(part), "{text:?} lacks {part:?}");
    }
}

/// Setup: NaN and a negative element size (admissible: finite and > 0). Expected: both out of
/// range at `template.element_size`, described as "a finite number > 0".
#[test]
fn positive_numbers_refuse_nan_and_negatives() {
    for size in [f64::NAN, -1.0] {
        let cfg = TemplateConfig::new(Specimen::Tension { width: 1.0, height: 1.0 }, size);
        let (param, problem, text) = invalid(build_specimen(&cfg));
        assert_eq!(param, Param::new(Scope::Template, "element_size"));
        assert!(matches!(problem, BadValue::OutOfRange { range, .. } if range == Range::positive()), "{problem:?}");
        assert!(text.contains("a finite number > 0") && text.contains(&size.to_string()), "{text}");
    }
}

/// Setup: a notch 60 wide in a span of 50 (admissible: (0, span)). Expected: OutOfRange at
/// `template.notch_width` whose upper bound is the span, named in the message.
#[test]
fn dependent_bound_is_named() {
    let notch = Some(Notch { width: 60.0, depth: 1.0 });
    let cfg = TemplateConfig::new(Specimen::ThreePointBending { span: 50.0, height: 10.0, overhang: 0.0, notch }, 5.0);
    let (param, problem, text) = invalid(build_specimen(&cfg));
    assert_eq!(param, Param::new(Scope::Template, "notch_width"));
    assert_eq!(problem, BadValue::OutOfRange { value: 60.0, range: Range::open(0.0, 50.0).hi_is("span") });
    assert!(text.contains("span = 50"), "{text}");
}

/// Setup: 2 boundary segments per particle (admissible: 3 to 100000). Expected:
/// IntegerOutOfRange with those limits.
#[test]
fn integer_out_of_range() {
    let cfg = MeshConfig { min_boundary_segments: 2, ..MeshConfig::new(0.1) };
    let (param, problem, text) = invalid(cfg.validate());
    assert_eq!(param, Param::new(Scope::Mesh, "min_boundary_segments"));
    assert_eq!(problem, BadValue::IntegerOutOfRange { value: 2, min: 3, max: Some(100_000) });
    assert!(text.contains("an integer from 3 to 100000"), "{text}");
}

/// Setup: a horizontal ellipse of aspect 3 at fraction 0.7 in a unit cell: its long
/// semi-axis √(0.7 · 3 / π) = 0.818 exceeds the half width 0.5 (the fraction alone is inside
/// (0, 0.75)). Expected: ParticleDoesNotFit at `single.fraction` with the fraction, that
/// semi-axis with the polygon margin and the width.
#[test]
fn particle_that_does_not_fit_its_cell() {
    let (param, problem, _) = invalid(single_particle(1.0, 0.7, SingleCell::HorizontalEllipse { aspect: 3.0 }));
    assert_eq!(param, Param::new(Scope::Single, "fraction"));
    let BadValue::ParticleDoesNotFit { fraction, semi_axis, width } = problem else { panic!("{problem:?}") };
    let a = (0.7 * 3.0 / std::f64::consts::PI).sqrt();
    assert_eq!((fraction, width), (0.7, 1.0));
    assert!((semi_axis - a * (1.0 + POLYGON_MARGIN)).abs() < 1e-12, "semi-axis {semi_axis}, expected {a} × (1 + margin)");
}

/// Positive control for the band cases below: the unmodified band specimen builds, so each
/// error comes from the one value changed.
#[test]
fn band_config_builds() {
    let (mesh, report) = build_band_specimen(&band_config()).expect("the reference band specimen");
    assert_eq!(report.cells, [2, 2]);
    assert!(mesh.num_cells() > 0);
}

/// Setup: the band specimen's cell fraction 0.9 (above the single cell's 0.75). Expected:
/// the single-cell error reported under the band's key, `band.fraction`.
#[test]
fn band_cell_errors_are_under_band() {
    let cfg = BandConfig { fraction: 0.9, ..band_config() };
    let (param, problem, _) = invalid(build_band_specimen(&cfg));
    assert_eq!(param, Param::new(Scope::Band, "fraction"));
    assert_eq!(problem, BadValue::OutOfRange { value: 0.9, range: Range::open(0.0, 0.75) });
}

/// Setup: a 3-point beam (span 50, grid 5) with a band 1e-17 wide: mid-span 25 ± 5e-18
/// rounds to 25, so the band's grid lines coincide with the mid-span line and no triangle
/// centroid lies within 5e-18 of it. Expected: BandHoldsNoElement at `template.band_width`
/// with that width and the spacing 5.
#[test]
fn band_without_elements() {
    let mut cfg = TemplateConfig::new(Specimen::ThreePointBending { span: 50.0, height: 10.0, overhang: 0.0, notch: None }, 5.0);
    cfg.band_width = Some(1e-17);
    let (param, problem, _) = invalid(build_specimen(&cfg));
    assert_eq!(param, Param::new(Scope::Template, "band_width"));
    assert_eq!(problem, BadValue::BandHoldsNoElement { band_width: 1e-17, spacing: 5.0 });
}

/// Setup: cells of 3 in a band 10 wide and a beam 10 high (3 divides neither). Expected:
/// NotADivisor at `band.cell_size` with the cell size and both lengths.
#[test]
fn cell_size_that_does_not_tile_the_band() {
    let cfg = BandConfig { cell_size: 3.0, ..band_config() };
    let (param, problem, _) = invalid(build_band_specimen(&cfg));
    assert_eq!(param, Param::new(Scope::Band, "cell_size"));
    assert_eq!(problem, BadValue::NotADivisor { cell_size: 3.0, width: 10.0, height: 10.0 });
}

/// Setup: a band specimen without a band width, one with a notch (width 2, depth 1), one on
/// the Delaunay template. Expected: NoBandWidth at `template.band_width`, NotchInBand at
/// `template.notch_width` with the notch, UnstructuredBandTemplate at `template.mesh`.
#[test]
fn band_specimen_template_conflicts() {
    let mut cfg = band_config();
    cfg.template.band_width = None;
    let (param, problem, _) = invalid(build_band_specimen(&cfg));
    assert_eq!((param, problem), (Param::new(Scope::Template, "band_width"), BadValue::NoBandWidth));

    let mut cfg = band_config();
    cfg.template.specimen = Specimen::ThreePointBending { span: 50.0, height: 10.0, overhang: 0.0, notch: Some(Notch { width: 2.0, depth: 1.0 }) };
    let (param, problem, _) = invalid(build_band_specimen(&cfg));
    assert_eq!((param, problem), (Param::new(Scope::Template, "notch_width"), BadValue::NotchInBand { width: 2.0, depth: 1.0 }));

    let mut cfg = band_config();
    cfg.template.mesh = TemplateMesh::Delaunay { growth_rate: 1.3 };
    let (param, problem, _) = invalid(build_band_specimen(&cfg));
    assert_eq!((param, problem), (Param::new(Scope::Template, "mesh"), BadValue::UnstructuredBandTemplate));
}

/// Setup: a homogeneous RVE whose cracking zone names no set. Expected: NoSets at
/// `cohesive.zone_sets`.
#[test]
fn empty_cracking_zone() {
    let cfg = PrepConfig {
        source: Source::Homogeneous { width: 1.0, height: 1.0 },
        mesh: MeshConfig::new(0.25),
        cohesive: Some(CohesiveConfig { zone_sets: vec![], core: None }),
        renumber: false,
    };
    let (param, problem, _) = invalid(cfg.validate());
    assert_eq!((param, problem), (Param::new(Scope::Cohesive, "zone_sets"), BadValue::NoSets));
}

/// Setup: a generator count of 0 and a negative gap (admissible: ≥ 1, ≥ 0 without upper
/// limit). Expected: "an integer ≥ 1" and "a finite number ≥ 0" (no upper bound printed).
#[test]
fn one_sided_limits_read_as_such() {
    let mut cfg = multifrac_pre::generate::GeneratorConfig::circles(1.0, 0, 0.3, 0.0, 1);
    let (_, problem, text) = invalid(cfg.validate());
    assert_eq!(problem, BadValue::IntegerOutOfRange { value: 0, min: 1, max: None });
    assert!(text.contains("an integer ≥ 1"), "{text}");
    cfg.count = 5;
    cfg.min_gap = -0.1;
    let (param, _, text) = invalid(cfg.validate());
    assert_eq!(param, Param::new(Scope::Generate, "min_gap"));
    assert!(text.contains("a finite number ≥ 0") && !text.contains("e308"), "{text}");
}
