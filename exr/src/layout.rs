//! The names of the Fichet–Pacanowski–Wilkie layout ("An OpenEXR Layout for Spectral Images",
//! JCGT 10(3), 2021): band channels and the layout's version attribute.

/// Prefix of a reflective, non-polarised band in the layout.
pub const REFLECTIVE_PREFIX: &str = "T";

/// Prefix of an emissive band in the layout: the first Stokes component, `S0`.
pub const EMISSIVE_PREFIX: &str = "S0";

/// Value of the `emissiveUnits` header attribute of an emissive image: radiance.
pub const EMISSIVE_UNITS: &str = "W.m^-2.sr^-1";

/// Value of the `spectralLayoutVersion` header attribute.
pub const LAYOUT_VERSION: &str = "1.0";

/// Channel name of the reflective band at `lambda` nm: `T.550,000000nm` (six decimals, a comma
/// as the decimal separator, as the layout and its reference implementation name them).
pub fn band_channel_name(lambda: f64) -> String {
    let number = format!("{lambda:.6}").replace('.', ",");
    format!("{REFLECTIVE_PREFIX}.{number}nm")
}

/// Channel name of the emissive band at `lambda` nm: `S0.550,000000nm`.
pub fn emissive_channel_name(lambda: f64) -> String {
    let number = format!("{lambda:.6}").replace('.', ",");
    format!("{EMISSIVE_PREFIX}.{number}nm")
}

/// Wavelength in nm of an emissive band channel (`S0.550,000000nm`), or `None` for others.
pub fn parse_emissive_channel(name: &str) -> Option<f64> {
    parse_wavelength(name.strip_prefix("S0.")?)
}

/// Wavelength in nm of a reflective band channel (`T.550,000000nm`; also `M00.550,000000nm`, the
/// first Mueller-matrix element, as this project wrote it before), or `None` for other channels.
pub fn parse_band_channel(name: &str) -> Option<f64> {
    let rest = name
        .strip_prefix("T.")
        .or_else(|| name.strip_prefix("M00."))?;
    parse_wavelength(rest)
}

/// `550,000000nm` (or `550.5nm`) → 550.0.
fn parse_wavelength(rest: &str) -> Option<f64> {
    let number = rest.strip_suffix("nm")?;
    if number.is_empty()
        || !number
            .chars()
            .all(|c| c.is_ascii_digit() || c == ',' || c == '.')
    {
        return None;
    }
    let v: f64 = number.replace(',', ".").parse().ok()?;
    v.is_finite().then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_names_follow_the_layout() {
        assert_eq!(band_channel_name(550.0), "T.550,000000nm");
        assert_eq!(band_channel_name(382.5), "T.382,500000nm");
        assert_eq!(parse_band_channel("T.550,000000nm"), Some(550.0));
        assert_eq!(parse_band_channel("M00.550,000000nm"), Some(550.0));
        assert_eq!(parse_band_channel("T.382,5nm"), Some(382.5));
        assert_eq!(parse_band_channel("S0.550,000000nm"), None);
        assert_eq!(parse_band_channel("R"), None);
        assert_eq!(emissive_channel_name(550.0), "S0.550,000000nm");
        assert_eq!(parse_emissive_channel("S0.382,500000nm"), Some(382.5));
        assert_eq!(parse_emissive_channel("T.550,000000nm"), None);
        assert_eq!(parse_band_channel("M00.nm"), None);
        assert_eq!(parse_band_channel("M00.5e2nm"), None);
    }
}
