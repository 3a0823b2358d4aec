//! The wire layout is written down outside the Rust twice, for readers in other languages:
//! docs/WIRE.md's tables and the ctypes mirrors of the Python example. These tests hold both
//! to the structs (through `wire::layout`, which reads them), so neither can drift.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use contract::gains::{GainField, GainRefusal, RefusalReason};
use wire::layout::{payload_layouts, PayloadLayout};
use wire::{Event, EventKind, GainSample, Role, StateSample, EVENT_TEXT_LEN};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(path: &str) -> String {
    std::fs::read_to_string(repo().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

const WIRE_MD: &str = "docs/WIRE.md";
const PYTHON: &str = "controller/examples/python/sc_controller.py";

/// `ControllerReady` as `CONTROLLER_READY`: how the Python example names a variant.
fn screaming(variant: &str) -> String {
    let mut out = String::new();
    for (i, c) in variant.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_uppercase());
    }
    out
}

/// A variant's name from its `Debug` text (`BelowHalfPeriod { h_s: 0.0 }`: `BelowHalfPeriod`).
fn variant_name(debug: impl std::fmt::Debug) -> String {
    let text = format!("{debug:?}");
    text.split(|c: char| !c.is_alphanumeric())
        .next()
        .unwrap()
        .to_string()
}

/// Every field's offset, type and size as docs/WIRE.md lists them, then the block as a whole.
#[test]
fn docs_wire_quotes_the_table() {
    let wire = read(WIRE_MD);
    let start = wire
        .find("<!-- layout table")
        .expect("docs/WIRE.md has no layout table");
    let block = &wire[start..];
    let block = &block[block.find("-->").unwrap() + 3..];
    let block = &block[..block
        .find("<!-- end of layout table -->")
        .expect("the layout table has no end marker")];

    /// One payload as quoted: its header line and its rows (field, offset, type).
    struct Quoted {
        header: String,
        rows: Vec<(String, usize, String)>,
    }
    let mut quoted: BTreeMap<String, Quoted> = BTreeMap::new();
    let mut current = None;
    for line in block.lines() {
        if let Some(header) = line.strip_prefix('`') {
            let rust = header.split('`').next().unwrap().to_string();
            let header = line.to_string();
            let rows = Vec::new();
            quoted.insert(rust.clone(), Quoted { header, rows });
            current = Some(rust);
        } else if let Some(row) = line.strip_prefix("| ") {
            let cells: Vec<&str> = row.split(" | ").map(str::trim).collect();
            let Ok(offset) = cells[0].parse::<usize>() else {
                continue; // the header row
            };
            let rows = &mut quoted.get_mut(current.as_ref().unwrap()).unwrap().rows;
            rows.push((
                cells[1].trim_matches('`').to_string(),
                offset,
                cells[2].to_string(),
            ));
        }
    }

    let layouts = payload_layouts();
    let names: Vec<&str> = layouts.iter().map(|p| p.rust).collect();
    let documented: Vec<&str> = quoted.keys().map(String::as_str).collect();
    let mut sorted = names.clone();
    sorted.sort_unstable();
    assert_eq!(documented, sorted, "docs/WIRE.md documents other payloads");
    for p in &layouts {
        let Quoted { header, rows } = &quoted[p.rust];
        let expected = format!(
            "`{}` — type name `{}`, {} bytes, alignment {}",
            p.rust, p.type_name, p.size, p.align
        );
        assert_eq!(header, &expected, "docs/WIRE.md: {}'s header", p.rust);
        let fields: Vec<&str> = p.fields.iter().map(|f| f.name).collect();
        let listed: Vec<&str> = rows.iter().map(|(name, _, _)| name.as_str()).collect();
        assert_eq!(listed, fields, "docs/WIRE.md: {}'s fields", p.rust);
        for (f, (_, offset, type_text)) in p.fields.iter().zip(rows) {
            assert_eq!(
                (*offset, type_text.as_str()),
                (f.offset, f.type_text().as_str()),
                "docs/WIRE.md: {}::{} (offset, type)",
                p.rust,
                f.name
            );
            assert_eq!(element_size(f.element) * f.count, f.size, "{}", f.name);
        }
    }

    let table = wire::layout::layout_markdown();
    assert_eq!(
        block.trim(),
        table.trim(),
        "docs/WIRE.md does not quote the layout table; paste this:\n{table}"
    );
}

/// The padding note under the table names the bytes each struct pads.
#[test]
fn docs_wire_names_the_padding() {
    let wire = read(WIRE_MD);
    for p in payload_layouts() {
        let last = p.fields.last().unwrap();
        let end = last.offset + last.size;
        if end < p.size {
            let note = format!("(`{}`: {end}-{})", p.rust, p.size - 1);
            assert!(wire.contains(&note), "docs/WIRE.md lacks {note}");
        }
    }
}

/// The event table's kinds are named as their codes name them, and a refusal's field codes
/// are the gains' own.
#[test]
fn docs_wire_names_the_event_codes() {
    let wire = read(WIRE_MD);
    let section = &wire[wire.find("\n## Events").unwrap() + 1..];
    let section = &section[..section[1..].find("\n## ").unwrap() + 1];
    let mut rows = 0;
    for line in section.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let (Some(code), Some(name)) = (
            cells.get(1).and_then(|c| c.parse::<u32>().ok()),
            cells.get(2).and_then(|c| c.strip_prefix('`')),
        ) else {
            continue;
        };
        let kind = EventKind::try_from(code)
            .unwrap_or_else(|_| panic!("docs/WIRE.md: {code} is no event kind"));
        assert_eq!(
            name.trim_end_matches('`'),
            format!("{kind:?}"),
            "kind {code}"
        );
        rows += 1;
    }
    assert!(rows >= 8, "only {rows} event rows read");
    let fields: Vec<String> = GainField::ALL
        .iter()
        .map(|f| format!("{} {}", u32::from(*f), f.name()))
        .collect();
    let fields = format!("field ({})", fields.join(", "));
    assert!(section.contains(&fields), "docs/WIRE.md lacks {fields}");
}

/// Every repository path docs/WIRE.md and the Python example point to exists.
#[test]
fn paths_in_the_copies_exist() {
    for file in [WIRE_MD, PYTHON] {
        let text = read(file);
        let words = text.split(|c: char| c.is_whitespace() || "`()[],;:".contains(c));
        for word in words {
            let path = word.trim_end_matches('.');
            let is_path = path.contains('/')
                && !path.starts_with('/')
                && [".rs", ".py", ".sh", ".json", ".md"]
                    .iter()
                    .any(|e| path.ends_with(e));
            // A link is relative to the file, a path in the text to the repository.
            let base = if path.starts_with("../") {
                repo().join(file).parent().unwrap().to_path_buf()
            } else {
                repo()
            };
            if is_path {
                assert!(base.join(path).exists(), "{file}: {path} does not exist");
            }
        }
    }
}

fn element_size(element: &str) -> usize {
    match element {
        "u8" => 1,
        "u32" | "i32" => 4,
        "u64" | "i64" | "f64" => 8,
        other => panic!("element {other}"),
    }
}

/// A ctypes structure as the Python source declares it.
#[derive(Debug, Default)]
struct Mirror {
    type_name: String,
    /// (field, element as Rust names it, count)
    fields: Vec<(String, String, usize)>,
}

/// The Python example's top-level and class-level `NAME = value` and `A, B = 1, 2` lines.
fn python_constants(source: &str) -> BTreeMap<String, String> {
    let mut constants = BTreeMap::new();
    for line in source.lines() {
        let Some((names, values)) = line.trim().split_once(" = ") else {
            continue;
        };
        let names: Vec<&str> = names.split(", ").collect();
        if !names
            .iter()
            .all(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_uppercase() || c == '_'))
        {
            continue;
        }
        let values: Vec<&str> = if names.len() == 1 {
            vec![values]
        } else {
            values.split(", ").collect()
        };
        for (name, value) in names.iter().zip(values) {
            constants.insert(name.to_string(), value.trim().to_string());
        }
    }
    constants
}

/// A constant's integer value: a literal, `a << b` or `(a) - b`.
fn python_int(expr: &str) -> u128 {
    let expr = expr.trim();
    if let Some((a, b)) = expr.rsplit_once(" - ") {
        return python_int(a) - python_int(b);
    }
    if let Some(inner) = expr.strip_prefix('(').and_then(|e| e.strip_suffix(')')) {
        return python_int(inner);
    }
    if let Some((a, b)) = expr.split_once(" << ") {
        return python_int(a) << python_int(b);
    }
    expr.replace('_', "")
        .parse()
        .unwrap_or_else(|_| panic!("{expr}"))
}

/// The `ctypes.Structure` classes of the Python example: their `_fields_` and `type_name()`.
fn python_mirrors(source: &str) -> BTreeMap<String, Mirror> {
    let constants = python_constants(source);
    // `c_u64, ... = (ctypes.c_uint64, ...)`: the example's short names of the ctypes types.
    let ctypes_to_rust = [
        ("c_uint64", "u64"),
        ("c_int64", "i64"),
        ("c_uint32", "u32"),
        ("c_int32", "i32"),
        ("c_double", "f64"),
        ("c_uint8", "u8"),
    ];
    let aliases_at = source.find("c_u64, ").expect("the ctypes aliases");
    let aliases = &source[aliases_at..];
    let aliases = &aliases[..aliases.find(")\n").unwrap()];
    let (short, long) = aliases.split_once(" = (").unwrap();
    let long = long
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.trim_start_matches("ctypes."));
    let mut element_of = BTreeMap::new();
    for (short, long) in short.split(", ").zip(long) {
        let rust = ctypes_to_rust
            .iter()
            .find(|(c, _)| *c == long)
            .unwrap_or_else(|| panic!("ctypes.{long}"))
            .1;
        element_of.insert(short.to_string(), rust);
    }

    let mut mirrors = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in source.lines() {
        if let Some(class) = line.strip_prefix("class ") {
            current = class
                .strip_suffix("(ctypes.Structure):")
                .map(str::to_string);
            if let Some(name) = &current {
                mirrors.insert(name.clone(), Mirror::default());
            }
            continue;
        }
        if !line.starts_with(' ') && !line.is_empty() {
            current = None;
        }
        let Some(mirror) = current.as_ref().and_then(|c| mirrors.get_mut(c)) else {
            continue;
        };
        let line = line.trim();
        if let Some(field) = line.strip_prefix("(\"") {
            let (name, ty) = field.split_once("\", ").unwrap();
            let ty = ty.trim_end_matches("),");
            let (element, count) = match ty.split_once(" * ") {
                Some((element, n)) => {
                    let n = constants.get(n).map_or(n, String::as_str);
                    (element, n.parse().unwrap())
                }
                None => (ty, 1),
            };
            let element = element_of
                .get(element)
                .unwrap_or_else(|| panic!("{name}: type {element}"));
            mirror
                .fields
                .push((name.to_string(), element.to_string(), count));
        } else if let Some(name) = line.strip_prefix("return \"") {
            mirror.type_name = name.trim_end_matches('"').to_string();
        }
    }
    mirrors
}

/// Offsets as ctypes (C) places the fields: each at the next multiple of its element's size.
fn c_offsets(fields: &[(String, String, usize)]) -> (Vec<usize>, usize, usize) {
    let (mut end, mut align) = (0usize, 1);
    let mut offsets = Vec::new();
    for (_, element, count) in fields {
        let size = element_size(element);
        end = end.next_multiple_of(size);
        offsets.push(end);
        end += size * count;
        align = align.max(size);
    }
    (offsets, end.next_multiple_of(align), align)
}

/// The ctypes structs have the Rust structs' type names, fields, types, offsets and sizes.
#[test]
fn the_python_mirrors_are_the_structs() {
    let mirrors = python_mirrors(&read(PYTHON));
    let layouts: Vec<PayloadLayout> = payload_layouts();
    let mirrored: Vec<&str> = mirrors.keys().map(String::as_str).collect();
    let mut rust: Vec<&str> = layouts.iter().map(|p| p.rust).collect();
    rust.sort_unstable();
    assert_eq!(mirrored, rust, "{PYTHON}: the ctypes structs");
    for p in &layouts {
        let mirror = &mirrors[p.rust];
        assert_eq!(mirror.type_name, p.type_name, "{PYTHON}: {}", p.rust);
        let (offsets, size, align) = c_offsets(&mirror.fields);
        assert_eq!((size, align), (p.size, p.align), "{PYTHON}: {}", p.rust);
        let names: Vec<&str> = mirror.fields.iter().map(|(n, _, _)| n.as_str()).collect();
        let fields: Vec<&str> = p.fields.iter().map(|f| f.name).collect();
        assert_eq!(names, fields, "{PYTHON}: {}'s fields", p.rust);
        for ((f, (_, element, count)), offset) in p.fields.iter().zip(&mirror.fields).zip(offsets) {
            assert_eq!(
                (offset, element.as_str(), *count),
                (f.offset, f.element, f.count),
                "{PYTHON}: {}.{} (offset, element, count)",
                p.rust,
                f.name
            );
        }
    }
}

/// The codes the Python example sends and reads are the Rust enums' and constants'.
#[test]
fn the_python_codes_are_the_enums() {
    let constants = python_constants(&read(PYTHON));
    let code = |name: &str| {
        python_int(
            constants
                .get(name)
                .unwrap_or_else(|| panic!("{PYTHON}: no {name}")),
        )
    };
    let mut kinds = 0;
    for kind in EventKind::ALL {
        if let Some(value) = constants.get(&screaming(&format!("{kind:?}"))) {
            assert_eq!(python_int(value), u32::from(kind).into(), "{kind:?}");
            kinds += 1;
        }
    }
    assert!(kinds >= 6, "only {kinds} event kinds found in {PYTHON}");
    for role in Role::ALL {
        if let Some(value) = constants.get(&format!("ROLE_{}", screaming(&format!("{role:?}")))) {
            assert_eq!(python_int(value), u32::from(role).into(), "{role:?}");
        }
    }
    assert_eq!(code("ROLE_CONTROLLER"), Role::Controller as u128);
    for reason in [
        RefusalReason::NotFinite,
        RefusalReason::NotPositive,
        RefusalReason::BelowHalfPeriod { h_s: 0.001 },
    ] {
        let refusal = GainRefusal {
            field: GainField::K1,
            value: 1.0,
            reason,
        };
        let raw = Event::GainSetRefused { id: 1, refusal }.to_raw();
        let name = screaming(&variant_name(reason));
        assert_eq!(code(&name) as f64, raw.values[1], "{name}");
    }
    assert_eq!(code("EVENT_TEXT_LEN"), EVENT_TEXT_LEN as u128);
    assert_eq!(code("FLAG_FINAL"), StateSample::FLAG_FINAL.into());
    assert_eq!(code("NOT_FROM_STATE"), GainSample::NOT_FROM_STATE.into());
}
