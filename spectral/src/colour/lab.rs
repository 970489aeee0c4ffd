//! CIELAB, ΔE76 and CIEDE2000.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A CIELAB colour.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lab {
    /// Lightness L*.
    pub l: f64,
    /// Red–green a*.
    pub a: f64,
    /// Yellow–blue b*.
    pub b: f64,
}

impl Lab {
    /// CIELAB of `xyz` relative to the white `white` (both with the same scale).
    pub fn from_xyz(xyz: DVec3, white: DVec3) -> Lab {
        const D: f64 = 6.0 / 29.0;
        let f = |t: f64| {
            if t > D * D * D {
                t.cbrt()
            } else {
                t / (3.0 * D * D) + 4.0 / 29.0
            }
        };
        let (fx, fy, fz) = (f(xyz.x / white.x), f(xyz.y / white.y), f(xyz.z / white.z));
        Lab {
            l: 116.0 * fy - 16.0,
            a: 500.0 * (fx - fy),
            b: 200.0 * (fy - fz),
        }
    }
}

impl Lab {
    /// XYZ of this colour relative to `white`: the inverse of [`Lab::from_xyz`],
    /// `t = f⁻¹(u)` with `f⁻¹(u) = u³` above `6/29` and `3 (6/29)² (u − 4/29)` below.
    pub fn to_xyz(self, white: DVec3) -> DVec3 {
        let fy = (self.l + 16.0) / 116.0;
        let (fx, fz) = (fy + self.a / 500.0, fy - self.b / 200.0);
        DVec3::new(f_inv(fx), f_inv(fy), f_inv(fz)) * white
    }

    /// The derivative of CIELAB with respect to XYZ at `xyz` (relative to `white`), one row per
    /// L*, a*, b*: `∂L/∂Y = 116 f′(Y/Yn)/Yn`, `∂a/∂X = 500 f′(X/Xn)/Xn`, … with
    /// `f′(t) = t^(−2/3)/3` above `(6/29)³` and `1/(3 (6/29)²)` below.
    pub fn jacobian(xyz: DVec3, white: DVec3) -> [DVec3; 3] {
        let d = |t: f64, n: f64| {
            let t = t / n;
            if t > LAB_DELTA.powi(3) {
                t.cbrt().powi(-2) / 3.0 / n
            } else {
                1.0 / (3.0 * LAB_DELTA * LAB_DELTA) / n
            }
        };
        let (dx, dy, dz) = (d(xyz.x, white.x), d(xyz.y, white.y), d(xyz.z, white.z));
        [
            DVec3::new(0.0, 116.0 * dy, 0.0),
            DVec3::new(500.0 * dx, -500.0 * dy, 0.0),
            DVec3::new(0.0, 200.0 * dy, -200.0 * dz),
        ]
    }
}

/// The break point `6/29` of CIELAB's cube-root curve.
const LAB_DELTA: f64 = 6.0 / 29.0;

/// The inverse of CIELAB's curve `f`.
fn f_inv(u: f64) -> f64 {
    if u > LAB_DELTA {
        u * u * u
    } else {
        3.0 * LAB_DELTA * LAB_DELTA * (u - 4.0 / 29.0)
    }
}

/// CIE 1976 colour difference ΔE*ab: the Euclidean distance in CIELAB.
pub fn delta_e76(p: Lab, q: Lab) -> f64 {
    ((p.l - q.l).powi(2) + (p.a - q.a).powi(2) + (p.b - q.b).powi(2)).sqrt()
}

/// CIEDE2000 colour difference (kL = kC = kH = 1), after Sharma, Wu and Dalal (2005).
pub fn delta_e2000(p: Lab, q: Lab) -> f64 {
    use std::f64::consts::PI;
    let deg = PI / 180.0;
    let c1 = p.a.hypot(p.b);
    let c2 = q.a.hypot(q.b);
    let cbar = 0.5 * (c1 + c2);
    let c7 = cbar.powi(7);
    let g = 0.5 * (1.0 - (c7 / (c7 + 25f64.powi(7))).sqrt());
    let a1 = (1.0 + g) * p.a;
    let a2 = (1.0 + g) * q.a;
    let c1p = a1.hypot(p.b);
    let c2p = a2.hypot(q.b);
    let hue = |b: f64, a: f64| {
        if a == 0.0 && b == 0.0 {
            0.0
        } else {
            let h = b.atan2(a);
            if h < 0.0 {
                h + 2.0 * PI
            } else {
                h
            }
        }
    };
    let h1 = hue(p.b, a1);
    let h2 = hue(q.b, a2);
    let dl = q.l - p.l;
    let dc = c2p - c1p;
    let dh = if c1p * c2p == 0.0 {
        0.0
    } else {
        let d = h2 - h1;
        if d > PI {
            d - 2.0 * PI
        } else if d < -PI {
            d + 2.0 * PI
        } else {
            d
        }
    };
    let dhh = 2.0 * (c1p * c2p).sqrt() * (dh / 2.0).sin();
    let lbar = 0.5 * (p.l + q.l);
    let cbarp = 0.5 * (c1p + c2p);
    let hbar = if c1p * c2p == 0.0 {
        h1 + h2
    } else if (h1 - h2).abs() <= PI {
        0.5 * (h1 + h2)
    } else if h1 + h2 < 2.0 * PI {
        0.5 * (h1 + h2 + 2.0 * PI)
    } else {
        0.5 * (h1 + h2 - 2.0 * PI)
    };
    let t = 1.0 - 0.17 * (hbar - 30.0 * deg).cos()
        + 0.24 * (2.0 * hbar).cos()
        + 0.32 * (3.0 * hbar + 6.0 * deg).cos()
        - 0.20 * (4.0 * hbar - 63.0 * deg).cos();
    let dtheta = 30.0 * deg * (-((hbar / deg - 275.0) / 25.0).powi(2)).exp();
    let cbarp7 = cbarp.powi(7);
    let rc = 2.0 * (cbarp7 / (cbarp7 + 25f64.powi(7))).sqrt();
    let l50 = (lbar - 50.0).powi(2);
    let sl = 1.0 + 0.015 * l50 / (20.0 + l50).sqrt();
    let sc = 1.0 + 0.045 * cbarp;
    let sh = 1.0 + 0.015 * cbarp * t;
    let rt = -(2.0 * dtheta).sin() * rc;
    let (tl, tc, th) = (dl / sl, dc / sc, dhh / sh);
    (tl * tl + tc * tc + th * th + rt * tc * th).sqrt()
}
