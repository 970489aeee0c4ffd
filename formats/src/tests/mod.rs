//! Tests of the readers, the built-in sets and merging, with the fixtures they share.

use crate::ReadReport;
use uplift_spectral::spectrum::{wavelengths, N_SAMPLES};

mod appearance;
mod art;
mod csv;
mod cxf;
mod instrument;
mod sets;

/// `name,380,385,…,780` with the standard grid.
pub(crate) fn header() -> String {
    let mut h = String::from("name");
    for l in wavelengths() {
        h.push_str(&format!(",{l}"));
    }
    h
}

pub(crate) fn row(name: &str, f: impl Fn(usize) -> f64) -> String {
    let mut r = name.to_string();
    for i in 0..N_SAMPLES {
        r.push_str(&format!(",{}", f(i)));
    }
    r
}

pub(crate) fn ramp(i: usize) -> f64 {
    0.05 + 0.9 * i as f64 / 80.0
}

pub(crate) fn art_entry_text(name: &str, max: &str, values: &[f64]) -> String {
    let data: Vec<String> = values.iter().map(|v| format!("{v:.6}")).collect();
    let mut lines = String::new();
    for chunk in data.chunks(6) {
        lines.push_str(&chunk.join(" , "));
        lines.push_str(" ,\n");
    }
    let lines = lines.trim_end().trim_end_matches(',').trim_end();
    format!(
        "Entry ID : {name}\n\
         ------------------------------------------------------------------------\n\
         Description : \"{name}\" patch of the Macbeth colour checker\n\
         Type : reflectance spectrum\n\
         Fluorescence data : no\n\
         Measurement device :\n\
         Measured by :\n\
         Measurement date :\n\
         \n\
         Sampling information\n\
         --------------------\n\
         Type : regular\n\
         Start : 380.0 nm\n\
         Increment : 5.0 nm\n\
         Maximum sample value : {max}\n\
         \n\
         ASCII sample data\n\
         -----------------\n\
         {{{lines}}}\n\n"
    )
}

pub(crate) fn cxf_doc(objects: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<cc:CxF xmlns:cc="http://colorexchangeformat.com/CxF3-core">
  <cc:FileInformation><cc:Creator>test</cc:Creator></cc:FileInformation>
  <cc:Resources>
<cc:ObjectCollection>
{objects}
</cc:ObjectCollection>
<cc:ColorSpecificationCollection>
  <cc:ColorSpecification Id="CS_M0">
    <cc:MeasurementSpec>
      <cc:MeasurementType>Spectrum_Reflectance</cc:MeasurementType>
      <cc:WavelengthRange StartWL="380" Increment="10"/>
    </cc:MeasurementSpec>
  </cc:ColorSpecification>
  <cc:ColorSpecification Id="CS_5">
    <cc:MeasurementSpec><cc:WavelengthRange StartWL="380" Increment="5"/></cc:MeasurementSpec>
  </cc:ColorSpecification>
</cc:ColorSpecificationCollection>
  </cc:Resources>
</cc:CxF>
"#
    )
}

pub(crate) fn cxf_object(name: &str, attrs: &str, values: &[f64]) -> String {
    let v: Vec<String> = values.iter().map(|x| format!("{x}")).collect();
    format!(
        r#"      <cc:Object ObjectType="Standard" Name="{name}" Id="{name}-id">
    <cc:ColorValues>
      <cc:ColorCIELab ColorSpecification="CS_M0"><cc:L>50</cc:L><cc:A>0</cc:A><cc:B>0</cc:B></cc:ColorCIELab>
      <cc:ReflectanceSpectrum {attrs}>{}</cc:ReflectanceSpectrum>
    </cc:ColorValues>
  </cc:Object>
"#,
        v.join(" ")
    )
}

/// Why entry `entry` was skipped (panics when it was not).
pub(crate) fn reason(r: &ReadReport, entry: &str) -> String {
    match r.skipped.iter().find(|s| s.entry == entry) {
        Some(s) => s.reason.clone(),
        None => panic!("{entry} was not skipped: {r:?}"),
    }
}

/// Asserts that entry `entry` was skipped for a reason containing every one of `parts`.
pub(crate) fn assert_skipped(r: &ReadReport, entry: &str, parts: &[&str]) {
    let why = reason(r, entry);
    assert!(
        parts.iter().all(|p| why.contains(p)),
        "{entry}: {why:?} lacks one of {parts:?}: {r:?}"
    );
}
