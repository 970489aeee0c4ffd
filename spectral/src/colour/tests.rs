//! Tests of the colorimetry.

use super::*;
use crate::spectrum::N_SAMPLES;
use glam::DVec3;

#[test]
fn white_maps_to_rgb_one_in_every_gamut() {
    for g in Gamut::ALL {
        let s = RgbSpace::new(g);
        let rgb = s.rgb(&[1.0; N_SAMPLES]);
        assert!(
            (rgb - DVec3::ONE).abs().max_element() < 1e-12,
            "{g:?}: {rgb}"
        );
    }
}

#[test]
fn perfect_white_has_y_one_under_every_illuminant() {
    for ill in Illuminant::all() {
        let c = Colorimeter::new(&ill);
        assert!((c.white().y - 1.0).abs() < 1e-12, "{}", ill.name);
        let lab = c.lab(&[1.0; N_SAMPLES]);
        assert!((lab.l - 100.0).abs() < 1e-9 && lab.a.abs() < 1e-9 && lab.b.abs() < 1e-9);
    }
}

#[test]
fn illuminant_names_accept_fl_spelling() {
    assert_eq!(Illuminant::by_name("FL11").unwrap().name, "F11");
    assert_eq!(Illuminant::by_name("fl2").unwrap().name, "F2");
    assert_eq!(Illuminant::by_name("led_b1").unwrap().name, "LED-B1");
    assert_eq!(Illuminant::by_name("F3.12").unwrap().name, "F3.12");
    assert!(Illuminant::by_name("F13").is_err());
    assert!(Illuminant::all().len() >= 40);
}

#[test]
fn srgb_curve_round_trips() {
    for i in 0..=1000 {
        let c = i as f64 / 1000.0;
        assert!((srgb_decode(srgb_encode(c)) - c).abs() < 1e-12);
    }
    assert!((srgb_encode(1.0) - 1.0).abs() < 1e-12);
}

#[test]
fn srgb_matrix_close_to_the_standard_one() {
    // IEC 61966-2-1 XYZ→RGB first row; ours differs by the spectral-white adaptation only.
    let s = RgbSpace::new(Gamut::Srgb);
    let m = s.xyz_to_rgb;
    assert!((m.x_axis.x - 3.2406).abs() < 5e-3, "{m}");
    assert!((m.y_axis.x - -1.5372).abs() < 5e-3);
}

#[test]
fn lab_to_xyz_inverts_from_xyz_on_both_branches() {
    let white = Colorimeter::new(&Illuminant::by_name("F11").unwrap()).white();
    // A bright colour (cube-root branch) and a very dark one (linear branch, Y/Yn < 0.0089).
    for xyz in [DVec3::new(0.3, 0.4, 0.2), DVec3::new(0.002, 0.001, 0.004)] {
        let back = Lab::from_xyz(xyz, white).to_xyz(white);
        assert!((back - xyz).abs().max_element() < 1e-12, "{xyz} -> {back}");
    }
}

#[test]
fn lab_jacobian_matches_finite_differences() {
    let white = Colorimeter::new(&Illuminant::d65()).white();
    for xyz in [DVec3::new(0.3, 0.4, 0.2), DVec3::new(0.002, 0.001, 0.004)] {
        let j = Lab::jacobian(xyz, white);
        let h = 1e-7;
        for axis in 0..3 {
            let mut step = DVec3::ZERO;
            step[axis] = h;
            let (p, m) = (
                Lab::from_xyz(xyz + step, white),
                Lab::from_xyz(xyz - step, white),
            );
            let fd = [
                (p.l - m.l) / (2.0 * h),
                (p.a - m.a) / (2.0 * h),
                (p.b - m.b) / (2.0 * h),
            ];
            for row in 0..3 {
                let rel = (fd[row] - j[row][axis]).abs() / (1.0 + fd[row].abs());
                assert!(
                    rel < 1e-5,
                    "row {row} axis {axis}: {} vs {}",
                    j[row][axis],
                    fd[row]
                );
            }
        }
    }
}
