//! The regular expressions the OpenAPI document gives the query-string parameters, built from the
//! server's own rules and lists (the illuminants shipped, the grid's range), so a generated
//! client or a fuzzer sees what the server accepts. They describe plain decimals (`0.25`, `380`);
//! the server's number parser also reads forms such as `2.5e-1`, which the patterns leave out.
//!
//! Only ASCII classes (`[0-9]`, never `\d`, which some engines read as any Unicode digit), and
//! every pattern anchored (`^…$`): JSON Schema patterns are otherwise unanchored.

use uplift_spectral::colour::Illuminant;
use uplift_spectral::spectrum::{LAMBDA_MAX, LAMBDA_MIN, MIN_GRID_STEP};
use utoipa::openapi::path::Parameter;
use utoipa::openapi::schema::Schema;
use utoipa::openapi::RefOr;

/// A fraction in [0, 1].
const UNIT: &str = r"0(\.[0-9]+)?|1(\.0+)?";
/// An integer 0..=255.
const BYTE: &str = "25[0-5]|2[0-4][0-9]|1[0-9][0-9]|[1-9]?[0-9]";
/// A number that is 0: `0`, `0.00`.
const ZERO: &str = r"0+(\.0+)?";
/// A number ≥ 0 that is not 0.
const NONZERO: &str = r"[0-9]*[1-9][0-9]*(\.[0-9]+)?|[0-9]+\.[0-9]*[1-9][0-9]*";
/// A number ≥ 0.
const NONNEGATIVE: &str = r"[0-9]+(\.[0-9]+)?";

/// `r,g,b` of the colour routes: three channels, each a fraction in [0, 1] (`srgb`, `linear`)
/// or an integer 0..=255 (`srgb8`). Which of the two `encoding` allows is a rule across
/// parameters, beyond one parameter's pattern (`server/contract/hooks.py` mirrors it).
pub fn colour() -> String {
    let c = format!("({UNIT}|{BYTE})");
    format!("^{c},{c},{c}$")
}

/// `r,g,b` of a radiance: three numbers ≥ 0, not all 0 (black has no chromaticity).
pub fn radiance() -> String {
    let (z, n, a) = (
        format!("({ZERO})"),
        format!("({NONZERO})"),
        format!("({NONNEGATIVE})"),
    );
    format!("^({z},{z},{n}|{z},{n},{a}|{n},{a},{a})$")
}

/// A wavelength in [`LAMBDA_MIN`, `LAMBDA_MAX`] nm (380–780, checked by a test).
const WAVELENGTH: &str = r"(3[89][0-9]|[4-6][0-9][0-9]|7[0-7][0-9])(\.[0-9]+)?|780(\.0+)?";
/// A step of at least [`MIN_GRID_STEP`] nm (0.1, checked by a test).
const STEP: &str = r"[1-9][0-9]*(\.[0-9]+)?|0?\.[1-9][0-9]*";

// The patterns above are written for these limits: a change to them fails the build here.
const _: () = assert!(LAMBDA_MIN == 380.0 && LAMBDA_MAX == 780.0 && MIN_GRID_STEP == 0.1);

/// `start:end:step` in nm: start and end within 380–780, the step at least 0.1. That start is
/// at most end is a rule across the two numbers (the hooks mirror it).
pub fn grid() -> String {
    format!("^({WAVELENGTH}):({WAVELENGTH}):({STEP})$")
}

/// Every name [`Illuminant::by_name`] takes in its canonical spelling: the shipped names, and
/// `FL1`–`FL12` for `F1`–`F12`, from the same list the server looks names up in.
pub fn illuminant_names() -> Vec<String> {
    let mut names: Vec<String> = Illuminant::names().iter().map(|n| n.to_string()).collect();
    let aliases: Vec<String> = names
        .iter()
        .filter_map(|n| n.strip_prefix('F'))
        .filter(|rest| !rest.is_empty() && rest.chars().all(|c| c.is_ascii_digit()))
        .map(|rest| format!("FL{rest}"))
        .collect();
    names.extend(aliases);
    names
}

/// One of [`illuminant_names`], as an alternation (dots escaped).
fn name_alternation() -> String {
    let names: Vec<String> = illuminant_names()
        .iter()
        .map(|n| n.replace('.', r"\."))
        .collect();
    format!("({})", names.join("|"))
}

/// One illuminant name.
pub fn illuminant() -> String {
    format!("^{}$", name_alternation())
}

/// 1 to `max` illuminant names, comma-separated (a server that counts a repeated name once
/// accepts longer lists of repeats too; the pattern states the plain form).
pub fn illuminants_up_to(max: usize) -> String {
    let n = name_alternation();
    format!("^{n}(,{n}){{0,{}}}$", max.saturating_sub(1))
}

/// Illuminant names, comma-separated, or empty (none).
pub fn illuminant_list() -> String {
    let n = name_alternation();
    format!("^({n}(,{n})*)?$")
}

/// A job's outputs: `exr`, `previews`, `heatmap`, comma-separated, at least one.
pub fn outputs() -> String {
    let o = "(exr|previews|heatmap)";
    format!("^{o}(,{o})*$")
}

/// Sets the `pattern` of the string parameter `name`; false when there is no such parameter.
pub fn set_pattern(params: &mut [Parameter], name: &str, pattern: String) -> bool {
    let mut found = false;
    for p in params.iter_mut().filter(|p| p.name == name) {
        if let Some(RefOr::T(Schema::Object(o))) = p.schema.as_mut() {
            o.pattern = Some(pattern.clone());
            found = true;
        }
    }
    found
}

/// `documented!(Doc for Query { "rgb" => colour, … })`: `Doc`'s parameters are `Query`'s (names,
/// descriptions, examples, required) with these patterns added. Handlers name `Doc` in
/// `params(…)`; every pattern must find its parameter (a debug assertion and the unit tests).
macro_rules! documented {
    ($(#[$doc:meta])* $name:ident for $query:ty { $($param:literal => $pattern:path),* $(,)? }) => {
        $(#[$doc])*
        pub struct $name;

        impl utoipa::IntoParams for $name {
            fn into_params(
                parameter_in_provider: impl Fn() -> Option<utoipa::openapi::path::ParameterIn>,
            ) -> Vec<utoipa::openapi::path::Parameter> {
                let mut params = <$query as utoipa::IntoParams>::into_params(parameter_in_provider);
                $(
                    let found = $crate::patterns::set_pattern(&mut params, $param, $pattern());
                    debug_assert!(found, "no string parameter {}", $param);
                )*
                params
            }
        }
    };
}

pub(crate) use documented;

#[cfg(test)]
mod tests {
    use super::*;
    use regex::Regex;

    fn re(p: &str) -> Regex {
        Regex::new(p).unwrap_or_else(|e| panic!("{p}: {e}"))
    }

    #[test]
    fn colours_take_fractions_and_bytes_only() {
        let r = re(&colour());
        for ok in [
            "0,0,0",
            "0.2,0.4,0.6",
            "1,1.0,0.999",
            "255,128,0",
            "51,102,153",
        ] {
            assert!(r.is_match(ok), "{ok}");
        }
        for bad in [
            "", "0,0", "0,0,0,0", "1.5,0,0", "256,0,0", "-1,0,0", "a,b,c", " 0,0,0x",
        ] {
            assert!(!r.is_match(bad), "{bad}");
        }
    }

    #[test]
    fn radiances_are_non_negative_and_not_black() {
        let r = re(&radiance());
        for ok in [
            "1,1,1",
            "0,0,2",
            "0,0.5,0",
            "20000,15000,9000",
            "0.0,0.00,0.01",
        ] {
            assert!(r.is_match(ok), "{ok}");
        }
        for bad in ["0,0,0", "0.0,0,0.00", "-1,1,1", "1,1", ""] {
            assert!(!r.is_match(bad), "{bad}");
        }
    }

    #[test]
    fn grids_lie_in_the_server_range() {
        let r = re(&grid());
        for ok in [
            "380:780:5",
            "400:700:10",
            "380:780:0.1",
            "779.5:780:0.25",
            "380.0:780.0:.5",
        ] {
            assert!(r.is_match(ok), "{ok}");
        }
        for bad in [
            "379.9:780:5",
            "380:780.1:5",
            "380:780:0.09",
            "380:780:0",
            "380:780",
            "800:780:5",
        ] {
            assert!(!r.is_match(bad), "{bad}");
        }
    }

    #[test]
    fn every_listed_name_is_one_the_server_knows() {
        let names = illuminant_names();
        assert!(names.iter().any(|n| n == "FL11") && names.iter().any(|n| n == "F3.1"));
        let one = re(&illuminant());
        for n in &names {
            assert!(Illuminant::by_name(n).is_ok(), "{n}");
            assert!(one.is_match(n), "{n}");
        }
        assert!(!one.is_match("F3x1") && !one.is_match("D66") && !one.is_match(""));
        let list = re(&illuminants_up_to(8));
        assert!(list.is_match("D65,F11,LED-B3,A"));
        assert!(list.is_match(&["A"; 8].join(",")) && !list.is_match(&["A"; 9].join(",")));
        assert!(!list.is_match("") && !list.is_match("D65,"));
        let any = re(&illuminant_list());
        assert!(any.is_match("") && any.is_match("D65,FL11,A") && !any.is_match("D65,,A"));
        assert!(re(&outputs()).is_match("exr,previews,heatmap") && !re(&outputs()).is_match(""));
    }
}
