//! X-Rite CxF3 reader (`quick-xml`): `Object`s carrying a `ReflectanceSpectrum`.

use crate::entry::Reading;
use crate::entry::{
    at, conclude, detect_percent, entry_label, parse_number_with_unit, parse_values, regular_grid,
    skipped, source_text, Item, RawEntry,
};
use crate::report::{ConstraintError, ReadReport, ReadResult};
use quick_xml::events::{BytesStart, Event};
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
    e: &BytesStart,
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
    read_cxf_with(text, source, Reading::default())
}

/// [`read_cxf`] with a choice of what to do with spectra short of 380–780 nm.
pub(crate) fn read_cxf_with(text: &str, source: &str, how: Reading) -> ReadResult {
    let text = source_text(text, source)?;
    let mut report = ReadReport::new(source);
    let doc = walk(text, source)?;
    if let Some(r) = doc.root.as_deref().filter(|r| *r != "CxF") {
        report.note(format!(
            "root element is <{r}>, not <CxF>; read its Object elements anyway"
        ));
    }
    if doc.stray_spectra > 0 {
        report.note(format!(
            "ignored {} ReflectanceSpectrum element(s) outside any Object",
            doc.stray_spectra
        ));
    }
    if doc.objects.is_empty() {
        return Err(ConstraintError::NoEntries {
            file: source.to_string(),
            skipped: 0,
            detail: ": no CxF3 <Object> element found".to_string(),
        });
    }
    let mut items: Vec<Item> = Vec::new();
    let mut default_increment = 0usize;
    for o in &doc.objects {
        object_items(o, &doc.ranges, &mut items, &mut default_increment);
    }
    if default_increment > 0 {
        report.note(format!(
            "no Increment given for {default_increment} spectr{}; assumed 10 nm (the CxF3 default)",
            if default_increment == 1 { "um" } else { "a" }
        ));
    }
    detect_percent(&mut items, &mut report);
    conclude(items, source, how, report)
}

/// `(StartWL, Increment)` of a `ColorSpecification`'s `WavelengthRange`, as written.
type Range = (Option<String>, Option<String>);

/// What the walk over the XML collected, and the state it keeps while walking.
#[derive(Default)]
struct CxfDoc {
    /// The first element's local name.
    root: Option<String>,
    /// Local names of the open elements, innermost last.
    stack: Vec<String>,
    /// `Object`s not yet closed, innermost last.
    open_objects: Vec<CxfObject>,
    /// Closed `Object`s in document order of their ends.
    objects: Vec<CxfObject>,
    /// The open `ReflectanceSpectrum` of an object.
    spectrum: Option<CxfSpectrum>,
    /// `Id` of the open `ColorSpecification`.
    color_spec: Option<String>,
    /// `ColorSpecification` Id → its `WavelengthRange`.
    ranges: HashMap<String, Range>,
    /// `ReflectanceSpectrum` elements outside any `Object`.
    stray_spectra: usize,
}

/// Walks the XML events into a [`CxfDoc`]; broken XML is [`ConstraintError::Malformed`].
fn walk(text: &str, source: &str) -> Result<CxfDoc, ConstraintError> {
    let mut reader = quick_xml::Reader::from_str(text);
    reader.config_mut().trim_text(true);
    let mut doc = CxfDoc::default();
    loop {
        let event = reader.read_event();
        let line = line_at(text, reader.buffer_position());
        let malformed = |detail: String| ConstraintError::Malformed {
            file: source.to_string(),
            line,
            detail,
        };
        let event = event.map_err(|err| ConstraintError::Malformed {
            file: source.to_string(),
            line: line_at(text, reader.error_position()),
            detail: format!("XML: {err}"),
        })?;
        match event {
            Event::Start(t) => {
                let name = doc.open(&t, line, &malformed)?;
                doc.stack.push(name);
            }
            Event::Empty(t) => {
                let name = doc.open(&t, line, &malformed)?;
                doc.close(&name);
            }
            Event::End(_) => {
                if let Some(name) = doc.stack.pop() {
                    doc.close(&name);
                }
            }
            Event::Text(t) => doc.append_text(t.decode(), "XML text", &malformed)?,
            Event::CData(t) => doc.append_text(t.decode(), "XML CDATA", &malformed)?,
            Event::GeneralRef(r) => {
                if let Some(s) = doc.spectrum.as_mut() {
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
                if let Some(open) = doc.stack.last() {
                    return Err(malformed(format!("unexpected end of file inside <{open}>")));
                }
                return Ok(doc);
            }
            _ => {}
        }
    }
}

impl CxfDoc {
    /// Bookkeeping when an element opens (at `line`); returns its local name.
    fn open(
        &mut self,
        t: &BytesStart,
        line: usize,
        malformed: &dyn Fn(String) -> ConstraintError,
    ) -> Result<String, ConstraintError> {
        let name = String::from_utf8_lossy(t.local_name().as_ref()).into_owned();
        if self.root.is_none() {
            self.root = Some(name.clone());
        }
        let parent = self.stack.last().map(String::as_str);
        match name.as_str() {
            "Object" => {
                let a = xml_attributes(t, malformed)?;
                self.open_objects.push(CxfObject {
                    name: a.get("Name").cloned(),
                    id: a.get("Id").cloned(),
                    line,
                    spectra: Vec::new(),
                    other_values: 0,
                });
            }
            "ReflectanceSpectrum" if !self.open_objects.is_empty() => {
                let mut a = xml_attributes(t, malformed)?;
                self.spectrum = Some(CxfSpectrum {
                    line,
                    color_spec: a.remove("ColorSpecification"),
                    start: a.remove("StartWL"),
                    increment: a.remove("Increment"),
                    name: a.remove("Name"),
                    text: String::new(),
                });
            }
            "ReflectanceSpectrum" => self.stray_spectra += 1,
            "ColorSpecification" => {
                self.color_spec = xml_attributes(t, malformed)?.remove("Id");
            }
            "WavelengthRange" => {
                if let Some(id) = &self.color_spec {
                    let mut a = xml_attributes(t, malformed)?;
                    self.ranges
                        .insert(id.clone(), (a.remove("StartWL"), a.remove("Increment")));
                }
            }
            _ if parent == Some("ColorValues") => {
                if let Some(o) = self.open_objects.last_mut() {
                    o.other_values += 1;
                }
            }
            _ => {}
        }
        Ok(name)
    }

    /// Bookkeeping when an element closes.
    fn close(&mut self, name: &str) {
        match name {
            "ReflectanceSpectrum" => {
                if let (Some(s), Some(o)) = (self.spectrum.take(), self.open_objects.last_mut()) {
                    o.spectra.push(s);
                }
            }
            "Object" => {
                if let Some(o) = self.open_objects.pop() {
                    self.objects.push(o);
                }
            }
            "ColorSpecification" => self.color_spec = None,
            _ => {}
        }
    }

    /// Appends decoded character data (and a space) to the open spectrum's text; outside a
    /// spectrum it is ignored, undecodable text inside one is malformed.
    fn append_text<E: std::fmt::Display>(
        &mut self,
        decoded: Result<std::borrow::Cow<'_, str>, E>,
        what: &str,
        malformed: &dyn Fn(String) -> ConstraintError,
    ) -> Result<(), ConstraintError> {
        if let Some(s) = self.spectrum.as_mut() {
            let decoded = decoded.map_err(|err| malformed(format!("{what}: {err}")))?;
            s.text.push_str(&decoded);
            s.text.push(' ');
        }
        Ok(())
    }
}

/// The entries of one object: one per spectrum, or why it gives none. Counts the spectra that
/// fall back to the default increment.
fn object_items(
    o: &CxfObject,
    ranges: &HashMap<String, Range>,
    items: &mut Vec<Item>,
    default_increment: &mut usize,
) {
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
        return;
    }
    if base.is_empty() {
        items.push(skipped(
            format!("line {}", o.line),
            format!("Object without Name or Id{}", at(o.line)),
        ));
        return;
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
        let range = s.color_spec.as_ref().and_then(|id| ranges.get(id));
        items.push(
            spectrum_entry(s, name.clone(), range, default_increment).map_err(|reason| {
                crate::report::Skipped {
                    entry: name,
                    reason: format!("{reason}{}", at(s.line)),
                }
            }),
        );
    }
}

/// One spectrum's numbers at its wavelengths (its own `StartWL`/`Increment`, else its
/// `ColorSpecification`'s range, else a 10 nm increment), or why it cannot be used.
fn spectrum_entry(
    s: &CxfSpectrum,
    name: String,
    range: Option<&Range>,
    default_increment: &mut usize,
) -> Result<RawEntry, String> {
    let start_text = s.start.clone().or_else(|| range.and_then(|r| r.0.clone()));
    let start_text = start_text.ok_or_else(|| {
        "no StartWL (on the spectrum or its ColorSpecification's WavelengthRange)".to_string()
    })?;
    let start = parse_number_with_unit(&start_text)
        .ok_or_else(|| format!("invalid StartWL {start_text:?}"))?;
    let step = match s
        .increment
        .clone()
        .or_else(|| range.and_then(|r| r.1.clone()))
    {
        Some(t) => match parse_number_with_unit(&t) {
            Some(v) if v > 0.0 => v,
            _ => return Err(format!("invalid Increment {t:?}")),
        },
        None => {
            *default_increment += 1;
            10.0
        }
    };
    let tokens: Vec<&str> = s.text.split_whitespace().collect();
    if tokens.is_empty() {
        return Err("no sample values".to_string());
    }
    let lambdas = regular_grid(start, step, tokens.len());
    let values = parse_values(&tokens, &lambdas, false)?;
    Ok(RawEntry {
        name,
        line: s.line,
        lambdas,
        values,
        scale: 1.0,
    })
}
