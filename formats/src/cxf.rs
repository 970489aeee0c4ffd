//! X-Rite CxF3 reader (`quick-xml`): `Object`s carrying a `ReflectanceSpectrum`.

use crate::entry::{
    at, conclude, detect_percent, entry_label, parse_number_with_unit, parse_values, regular_grid,
    skipped, strip_bom, Item, RawEntry,
};
use crate::report::{ConstraintError, ReadReport, ReadResult};
use std::collections::HashMap;

/// A `ReflectanceSpectrum` as written, before its wavelength range is resolved.
struct CxfSpectrum {
    line: usize,
    color_spec: Option<String>,
    start: Option<String>,
    increment: Option<String>,
    name: Option<String>,
    text: String,
}

/// An `Object` as written.
struct CxfObject {
    name: Option<String>,
    id: Option<String>,
    line: usize,
    spectra: Vec<CxfSpectrum>,
    /// Other colour values (Lab, sRGB, …) and transmittance/emissive spectra, which are not read.
    other_values: usize,
}

/// 1-based line of a byte offset.
fn line_at(text: &str, pos: u64) -> usize {
    let end = usize::try_from(pos).unwrap_or(usize::MAX).min(text.len());
    1 + text
        .as_bytes()
        .get(..end)
        .map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count())
}

/// The attributes of a tag by local name (entities resolved).
fn xml_attributes(
    e: &quick_xml::events::BytesStart,
    malformed: &dyn Fn(String) -> ConstraintError,
) -> Result<HashMap<String, String>, ConstraintError> {
    let mut out = HashMap::new();
    for a in e.attributes() {
        let a = a.map_err(|err| malformed(format!("XML attribute: {err}")))?;
        let key = String::from_utf8_lossy(a.key.local_name().as_ref()).into_owned();
        let value = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|err| malformed(format!("XML attribute {key}: {err}")))?;
        out.insert(key, value.trim().to_string());
    }
    Ok(out)
}

/// Reads the reflectance spectra of a CxF3 file (X-Rite Color Exchange Format 3).
///
/// Every `Object` (its `Name`, else `Id`) with a `ReflectanceSpectrum` child gives one entry; an
/// object with several spectra (M0/M1/M2 conditions) gives one per spectrum, named
/// `<name> [<ColorSpecification>]`. The start wavelength is the spectrum's `StartWL`, else the
/// `StartWL` of its `ColorSpecification`'s `MeasurementSpec/WavelengthRange`; the increment is the
/// spectrum's `Increment`, else the `WavelengthRange`'s, else 10 nm (noted). Values are
/// whitespace separated, in fraction or percent (detected as for CSV). Objects without a
/// reflectance spectrum are reported as skipped. Element names are matched without namespace prefix.
pub fn read_cxf(text: &str, source: &str) -> ReadResult {
    use quick_xml::events::Event;
    let text = strip_bom(text);
    if text.trim().is_empty() {
        return Err(ConstraintError::Empty {
            file: source.to_string(),
        });
    }
    let mut report = ReadReport::new(source);
    let mut reader = quick_xml::Reader::from_str(text);
    reader.config_mut().trim_text(true);

    let mut stack: Vec<String> = Vec::new();
    let mut root: Option<String> = None;
    let mut open_objects: Vec<CxfObject> = Vec::new();
    let mut objects: Vec<CxfObject> = Vec::new();
    let mut spectrum: Option<CxfSpectrum> = None;
    let mut color_spec: Option<String> = None;
    // ColorSpecification Id → (StartWL, Increment) of its WavelengthRange.
    let mut ranges: HashMap<String, (Option<String>, Option<String>)> = HashMap::new();
    let mut stray_spectra = 0usize;

    loop {
        let event = reader.read_event();
        let line = line_at(text, reader.buffer_position());
        let malformed = |detail: String| ConstraintError::Malformed {
            file: source.to_string(),
            line,
            detail,
        };
        let event = match event {
            Ok(e) => e,
            Err(err) => {
                return Err(ConstraintError::Malformed {
                    file: source.to_string(),
                    line: line_at(text, reader.error_position()),
                    detail: format!("XML: {err}"),
                })
            }
        };
        let (tag, empty) = match &event {
            Event::Start(t) => (Some(t), false),
            Event::Empty(t) => (Some(t), true),
            _ => (None, false),
        };
        if let Some(t) = tag {
            let name = String::from_utf8_lossy(t.local_name().as_ref()).into_owned();
            if root.is_none() {
                root = Some(name.clone());
            }
            let parent = stack.last().map(String::as_str);
            match name.as_str() {
                "Object" => {
                    let a = xml_attributes(t, &malformed)?;
                    open_objects.push(CxfObject {
                        name: a.get("Name").cloned(),
                        id: a.get("Id").cloned(),
                        line,
                        spectra: Vec::new(),
                        other_values: 0,
                    });
                }
                "ReflectanceSpectrum" if !open_objects.is_empty() => {
                    let mut a = xml_attributes(t, &malformed)?;
                    spectrum = Some(CxfSpectrum {
                        line,
                        color_spec: a.remove("ColorSpecification"),
                        start: a.remove("StartWL"),
                        increment: a.remove("Increment"),
                        name: a.remove("Name"),
                        text: String::new(),
                    });
                }
                "ReflectanceSpectrum" => stray_spectra += 1,
                "ColorSpecification" => {
                    color_spec = xml_attributes(t, &malformed)?.remove("Id");
                }
                "WavelengthRange" => {
                    if let Some(id) = &color_spec {
                        let mut a = xml_attributes(t, &malformed)?;
                        ranges.insert(id.clone(), (a.remove("StartWL"), a.remove("Increment")));
                    }
                }
                _ if parent == Some("ColorValues") => {
                    if let Some(o) = open_objects.last_mut() {
                        o.other_values += 1;
                    }
                }
                _ => {}
            }
            if empty {
                close_cxf_element(
                    &name,
                    &mut open_objects,
                    &mut objects,
                    &mut spectrum,
                    &mut color_spec,
                );
            } else {
                stack.push(name);
            }
            continue;
        }
        match event {
            Event::End(_) => {
                if let Some(name) = stack.pop() {
                    close_cxf_element(
                        &name,
                        &mut open_objects,
                        &mut objects,
                        &mut spectrum,
                        &mut color_spec,
                    );
                }
            }
            Event::Text(t) => {
                if let Some(s) = spectrum.as_mut() {
                    let decoded = t
                        .decode()
                        .map_err(|err| malformed(format!("XML text: {err}")))?;
                    s.text.push_str(&decoded);
                    s.text.push(' ');
                }
            }
            Event::CData(t) => {
                if let Some(s) = spectrum.as_mut() {
                    let decoded = t
                        .decode()
                        .map_err(|err| malformed(format!("XML CDATA: {err}")))?;
                    s.text.push_str(&decoded);
                    s.text.push(' ');
                }
            }
            Event::GeneralRef(r) => {
                if let Some(s) = spectrum.as_mut() {
                    let name = r
                        .decode()
                        .map_err(|err| malformed(format!("XML reference: {err}")))?
                        .into_owned();
                    match r.resolve_char_ref() {
                        Ok(Some(c)) => s.text.push(c),
                        _ => match quick_xml::escape::resolve_predefined_entity(&name) {
                            Some(v) => s.text.push_str(v),
                            None => {
                                s.text.push('&');
                                s.text.push_str(&name);
                                s.text.push(';');
                            }
                        },
                    }
                }
            }
            Event::Eof => {
                if let Some(open) = stack.last() {
                    return Err(malformed(format!("unexpected end of file inside <{open}>")));
                }
                break;
            }
            _ => {}
        }
    }
    if let Some(r) = root.as_deref().filter(|r| *r != "CxF") {
        report.note(format!(
            "root element is <{r}>, not <CxF>; read its Object elements anyway"
        ));
    }
    if stray_spectra > 0 {
        report.note(format!(
            "ignored {stray_spectra} ReflectanceSpectrum element(s) outside any Object"
        ));
    }
    if objects.is_empty() {
        return Err(ConstraintError::NoEntries {
            file: source.to_string(),
            skipped: 0,
            detail: ": no CxF3 <Object> element found".to_string(),
        });
    }

    let mut items: Vec<Item> = Vec::new();
    let mut default_increment = 0usize;
    for o in &objects {
        let base = match (&o.name, &o.id) {
            (Some(n), _) if !n.is_empty() => n.clone(),
            (_, Some(id)) if !id.is_empty() => format!("Object {id}"),
            _ => String::new(),
        };
        if o.spectra.is_empty() {
            let why = if o.other_values > 0 {
                "no ReflectanceSpectrum (only other colour values)"
            } else {
                "no ReflectanceSpectrum"
            };
            items.push(skipped(
                entry_label(&base, o.line),
                format!("{why}{}", at(o.line)),
            ));
            continue;
        }
        if base.is_empty() {
            items.push(skipped(
                format!("line {}", o.line),
                format!("Object without Name or Id{}", at(o.line)),
            ));
            continue;
        }
        let several = o.spectra.len() > 1;
        for (k, s) in o.spectra.iter().enumerate() {
            let name = if several {
                let tag = s
                    .color_spec
                    .clone()
                    .or_else(|| s.name.clone())
                    .unwrap_or_else(|| format!("{}", k + 1));
                format!("{base} [{tag}]")
            } else {
                base.clone()
            };
            let l = at(s.line);
            let range = s.color_spec.as_ref().and_then(|id| ranges.get(id));
            let start_text = s.start.clone().or_else(|| range.and_then(|r| r.0.clone()));
            let Some(start_text) = start_text else {
                items.push(skipped(name, format!("no StartWL (on the spectrum or its ColorSpecification's WavelengthRange){l}")));
                continue;
            };
            let Some(start) = parse_number_with_unit(&start_text) else {
                items.push(skipped(name, format!("invalid StartWL {start_text:?}{l}")));
                continue;
            };
            let step = match s
                .increment
                .clone()
                .or_else(|| range.and_then(|r| r.1.clone()))
            {
                Some(t) => match parse_number_with_unit(&t) {
                    Some(v) if v > 0.0 => v,
                    _ => {
                        items.push(skipped(name, format!("invalid Increment {t:?}{l}")));
                        continue;
                    }
                },
                None => {
                    default_increment += 1;
                    10.0
                }
            };
            let tokens: Vec<&str> = s.text.split_whitespace().collect();
            if tokens.is_empty() {
                items.push(skipped(name, format!("no sample values{l}")));
                continue;
            }
            let lambdas = regular_grid(start, step, tokens.len());
            match parse_values(&tokens, &lambdas, false) {
                Ok(values) => items.push(Ok(RawEntry {
                    name,
                    line: s.line,
                    lambdas,
                    values,
                    scale: 1.0,
                })),
                Err(e) => items.push(skipped(name, format!("{e}{l}"))),
            }
        }
    }
    if default_increment > 0 {
        report.note(format!(
            "no Increment given for {default_increment} spectr{}; assumed 10 nm (the CxF3 default)",
            if default_increment == 1 { "um" } else { "a" }
        ));
    }
    detect_percent(&mut items, &mut report);
    conclude(items, source, report)
}

/// Bookkeeping when a CxF element closes.
fn close_cxf_element(
    name: &str,
    open_objects: &mut Vec<CxfObject>,
    objects: &mut Vec<CxfObject>,
    spectrum: &mut Option<CxfSpectrum>,
    color_spec: &mut Option<String>,
) {
    match name {
        "ReflectanceSpectrum" => {
            if let (Some(s), Some(o)) = (spectrum.take(), open_objects.last_mut()) {
                o.spectra.push(s);
            }
        }
        "Object" => {
            if let Some(o) = open_objects.pop() {
                objects.push(o);
            }
        }
        "ColorSpecification" => *color_spec = None,
        _ => {}
    }
}
