//! The library's modules follow the data flow, and lower layers import nothing above them, at the top level
//! and inside every folder: every path a source file names (its `use` trees, grouped, renamed and nested,
//! and the `crate::`, `super::` and `self::` paths in its code) is resolved to the module that defines the
//! item (re-exports followed to their source) and checked against the layer tables below. A reference to a
//! module of the same or a higher layer fails, naming the file and line. This is the "no import cycles"
//! check; it also keeps every source file under [`MAX_LINES`] lines.
//!
//! Policy for folders: a folder's `mod.rs` is its façade. It declares and re-exports its children, and its
//! children may use the items it defines itself; between children, the folder's layer table rules.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Top-level layers, lowest first. A module may use modules of strictly lower layers only (and itself).
const LAYERS: &[&[&str]] = &[
    // Leaves: errors, progress reporting, statistics, random numbers.
    &["error", "progress", "stats", "rng"],
    // Numerical optimization (conic programs, the trust-region solver): knows nothing of the limb.
    &["optimize"],
    // Names and types of DOF and muscles; the CSV reader; safe outputs; the non-finite guard.
    &["dof"],
    &["table", "output", "provenance", "finite"],
    // The limb's geometry: the DH chain, the OpenSim moment-arm surface.
    &["kinematics", "surface"],
    &["pose"],
    // Patients' recordings and their spectra (readers, Welch cross-spectra).
    &["recording"],
    // Tremor over time from wearable sensors (windows, spectral features).
    &["tremor"],
    // Model data.
    &["model"],
    // Propagation, then sensitivity.
    &["transfer"],
    &["propagation"],
    &["sensitivity"],
    // From recorded tremor to the muscle drive, and populations of plausible patients around a model:
    // siblings below planning (which reads inferred drive files and samples populations).
    &["inference", "cohort"],
    // The paper's analyses and planning: siblings, neither imports the other.
    &["analysis", "plan"],
    // Files and figures.
    &["report"],
    // The command line.
    &["cli"],
];

/// Layers inside each folder, lowest first, named by the folder's module path. Every child of a folder with
/// more than one child must be listed, so that a new file takes a place in the order.
const FOLDER_LAYERS: &[(&str, &[&[&str]])] = &[
    ("optimize", &[&["conic"], &["trust_region"]]),
    ("surface", &[&["compile"], &["parse"], &["uncertainty"]]),
    (
        "plan",
        &[
            // The domain: limits, kinds, budgets, settings; the scenario, then the objective over it.
            &["limits", "kind"],
            &["budget", "settings"],
            &["scenario"],
            &["objective"],
            // Device kinds (impedance devices; drive reduction, its own concept) and the objective as a conic
            // program.
            &["devices", "reduction", "program"],
            // A spec's devices, then the spec (the checked value, its TOML layer, its builder).
            &["device"],
            &["spec"],
            // The spec compiled against a model.
            &["problem"],
            // A population's random-phase objective and model through torque spectral matrices.
            &["spectral"],
            // The designers and what reads a plan.
            &["result", "flags", "impedance", "drive_design"],
            &["screen", "rank", "robust"],
            // The planner that combines the designers, and plans against published outcomes.
            &["planner", "validation"],
            // design, evaluate and a plan on a population, as the command line and the Python package run them.
            &["run"],
        ],
    ),
    (
        "plan::devices",
        &[&["site"], &["joint", "mass", "absorber", "gyroscope"]],
    ),
    ("plan::reduction", &[&["botulinum"]]),
    ("plan::drive_design", &[&["deliverable"]]),
    ("plan::spec", &[&["keys"], &["raw", "devices"], &["parse", "builder"]]),
    (
        "model",
        &[
            &["source", "validate"],
            &["anywhere", "task_postures"],
            &["patient"],
            &["load"],
            &["export"],
        ],
    ),
    (
        "inference",
        &[
            // The band fitted, as the tremor measured calls for it.
            &["band"],
            &["solver", "observation", "posture", "identify", "simulate", "sensor"],
            // A sensor's measured spectra and synthetic sensor recordings.
            &["design", "sensor_spectrum", "sensor_simulate"],
            &["profile"],
            &["fit"],
            // The fit of a sensor recording, its mounting profiled.
            &["sensor_fit"],
            // Readers and writers of a fit's results.
            &["drive_file", "warnings"],
            // A sensor recording's fit as the command line and the Python package run it.
            &["sensor_run"],
        ],
    ),
    (
        "recording",
        &[
            // Welch averaging of segments, below the spectral analysis that uses it.
            &["units", "dh", "welch", "imu"],
            &["spectrum", "imu_units"],
            // Wearable-sensor readers on the IMU chunk types, then resampling onto a uniform grid.
            &["tsdf", "resample"],
            &["read", "write"],
            // Recordings analysed as they are read: the readers' checks, then the spectra.
            &["stream"],
        ],
    ),
    (
        "analysis",
        &[&["sweep", "subjects", "stage_gains"], &["robustness"], &["claims"]],
    ),
    (
        "report",
        &[
            &["units", "table", "svg", "claims"],
            // The building blocks of the self-contained HTML pages.
            &["html"],
            &["population", "inference", "tremor"],
            // The HTML pages (plan.html) of inferred drives, then of plans and populations (which show the drive
            // a plan is inferred on).
            &["inference_html"],
            &["plan_html"],
            &["plan", "validation"],
            &["reproduce"],
            // The JSON Schemas of every JSON output, reproduce's included.
            &["schemas"],
        ],
    ),
    (
        "cli",
        &[
            &["console"],
            &["args"],
            &[
                "design",
                "gains",
                "infer",
                "model",
                "population",
                "rank",
                "reproduce",
                "robustness",
                "sensitivity",
                "simulate",
                "sweep",
                "tremor",
                "validate",
            ],
        ],
    ),
];

/// The most lines a source file may have.
const MAX_LINES: usize = 1000;

/// A module path: `["plan", "spec", "parse"]`; the crate root is empty.
type ModPath = Vec<String>;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module a file defines (`src/plan/spec/parse.rs` → `plan::spec::parse`, `src/plan/mod.rs` → `plan`,
/// `src/lib.rs` → the root).
fn module_of(src: &Path, file: &Path) -> ModPath {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: ModPath = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    if parts == ["lib"] || parts == ["main"] {
        parts.clear();
    }
    parts
}

/// A token of Rust source, comments and literals removed: identifiers, `::`, and single punctuation.
#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Colons,
    Punct(char),
}

/// Tokens with their line numbers. Comments, strings (raw and byte strings too) and character literals are
/// skipped, so that neither doc examples nor messages count as imports.
fn tokenize(text: &str) -> Vec<(Tok, usize)> {
    let c: Vec<char> = text.chars().collect();
    let (mut i, mut line, mut out) = (0, 1, Vec::new());
    let skip_to = |i: &mut usize, line: &mut usize, end: usize| {
        while *i < end {
            if c[*i] == '\n' {
                *line += 1;
            }
            *i += 1;
        }
    };
    while i < c.len() {
        let ch = c[i];
        let next = c.get(i + 1).copied();
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && next == Some('*') {
            let (mut depth, mut j) = (0usize, i);
            while j < c.len() {
                if c[j] == '/' && c.get(j + 1) == Some(&'*') {
                    depth += 1;
                    j += 2;
                } else if c[j] == '*' && c.get(j + 1) == Some(&'/') {
                    depth -= 1;
                    j += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    j += 1;
                }
            }
            skip_to(&mut i, &mut line, j);
        } else if ch == 'r'
            && matches!(next, Some('#') | Some('"'))
            && (next == Some('"') || c.get(i + 2) == Some(&'"') || c.get(i + 2) == Some(&'#'))
        {
            // A raw string r"…" or r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push((Tok::Ident("r".into()), line));
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= c.len() {
                    break;
                }
                if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            skip_to(&mut i, &mut line, j);
        } else if ch == '"' {
            let mut j = i + 1;
            while j < c.len() && c[j] != '"' {
                j += if c[j] == '\\' { 2 } else { 1 };
            }
            skip_to(&mut i, &mut line, j + 1);
        } else if ch == '\'' {
            // A character literal ('a', '\n', '\u{1F600}') or a lifetime ('a, 'static).
            if next == Some('\\') {
                let mut j = i + 2;
                while j < c.len() && c[j] != '\'' {
                    j += 1;
                }
                skip_to(&mut i, &mut line, j + 1);
            } else if c.get(i + 2) == Some(&'\'') {
                i += 3;
            } else {
                i += 1;
            }
        } else if ch.is_alphabetic() || ch == '_' {
            let mut j = i;
            while j < c.len() && (c[j].is_alphanumeric() || c[j] == '_') {
                j += 1;
            }
            let word: String = c[i..j].iter().collect();
            // Byte strings b"…" and byte characters b'…' are literals too.
            if word == "b" && matches!(c.get(j), Some('"') | Some('\'')) {
                i = j;
                continue;
            }
            out.push((Tok::Ident(word), line));
            i = j;
        } else if ch == ':' && next == Some(':') {
            out.push((Tok::Colons, line));
            i += 2;
        } else {
            out.push((Tok::Punct(ch), line));
            i += 1;
        }
    }
    out
}

/// Removes items under `#[cfg(test)]` (inline test modules: their `super::*` is the file's own module).
fn without_test_items(toks: Vec<(Tok, usize)>) -> Vec<(Tok, usize)> {
    let is = |t: &Tok, s: &str| matches!(t, Tok::Ident(w) if w == s);
    let mut out = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let attr = i + 6 < toks.len()
            && toks[i].0 == Tok::Punct('#')
            && toks[i + 1].0 == Tok::Punct('[')
            && is(&toks[i + 2].0, "cfg")
            && toks[i + 3].0 == Tok::Punct('(')
            && is(&toks[i + 4].0, "test")
            && toks[i + 5].0 == Tok::Punct(')')
            && toks[i + 6].0 == Tok::Punct(']');
        if !attr {
            out.push(toks[i].clone());
            i += 1;
            continue;
        }
        // Skip the item: up to its closing brace at depth 0, or its `;`.
        let mut j = i + 7;
        let mut depth = 0i32;
        while j < toks.len() {
            match toks[j].0 {
                Tok::Punct('{') => depth += 1,
                Tok::Punct('}') => {
                    depth -= 1;
                    if depth == 0 {
                        j += 1;
                        break;
                    }
                }
                Tok::Punct(';') if depth == 0 => {
                    j += 1;
                    break;
                }
                _ => {}
            }
            j += 1;
        }
        i = j;
    }
    out
}

/// One path a file names: its segments as written, the line, and whether it is a `pub use` (a re-export).
#[derive(Debug, Clone, PartialEq)]
struct Named {
    segments: Vec<String>,
    /// The name it is known by in the file (the last segment, or its `as` rename).
    alias: String,
    line: usize,
    in_use: bool,
    reexport: bool,
}

/// Parses a use tree starting at `toks[*i]`, appending every leaf path (with `self` leaves as their parent).
fn use_tree(toks: &[(Tok, usize)], i: &mut usize, prefix: &[String], out: &mut Vec<(Vec<String>, String, usize)>) {
    let mut segs = prefix.to_vec();
    loop {
        let Some((t, line)) = toks.get(*i) else { return };
        match t {
            Tok::Ident(w) => {
                segs.push(w.clone());
                *i += 1;
                match toks.get(*i).map(|t| &t.0) {
                    Some(Tok::Colons) => {
                        *i += 1;
                        continue;
                    }
                    Some(Tok::Ident(a)) if a == "as" => {
                        *i += 1;
                        let alias = match toks.get(*i).map(|t| &t.0) {
                            Some(Tok::Ident(n)) => n.clone(),
                            _ => "_".into(),
                        };
                        *i += 1;
                        let mut leaf = segs.clone();
                        if leaf.last().is_some_and(|l| l == "self") {
                            leaf.pop();
                        }
                        out.push((leaf, alias, *line));
                        return;
                    }
                    _ => {
                        let mut leaf = segs.clone();
                        if leaf.last().is_some_and(|l| l == "self") {
                            leaf.pop();
                        }
                        let alias = leaf.last().cloned().unwrap_or_default();
                        out.push((leaf, alias, *line));
                        return;
                    }
                }
            }
            Tok::Punct('*') => {
                *i += 1;
                out.push((segs.clone(), "*".into(), *line));
                return;
            }
            Tok::Punct('{') => {
                *i += 1;
                loop {
                    match toks.get(*i).map(|t| &t.0) {
                        Some(Tok::Punct('}')) => {
                            *i += 1;
                            return;
                        }
                        Some(Tok::Punct(',')) => *i += 1,
                        None => return,
                        _ => use_tree(toks, i, &segs, out),
                    }
                }
            }
            Tok::Colons => {
                // A leading `::` (an extern crate path).
                *i += 1;
            }
            _ => return,
        }
    }
}

/// Every path a file names: the leaves of its use trees, and the `crate::`/`super::`/`self::` paths of its
/// code.
fn named_paths(text: &str) -> Vec<Named> {
    let toks = without_test_items(tokenize(text));
    let is = |k: usize, s: &str| matches!(toks.get(k), Some((Tok::Ident(w), _)) if w == s);
    let mut out = Vec::new();
    let mut k = 0;
    while k < toks.len() {
        if is(k, "use") {
            // `pub use`, `pub(crate) use`: a re-export.
            let reexport =
                k >= 1 && (is(k - 1, "pub") || (k >= 4 && toks[k - 1].0 == Tok::Punct(')') && is(k - 4, "pub")));
            let mut i = k + 1;
            let mut leaves = Vec::new();
            use_tree(&toks, &mut i, &[], &mut leaves);
            for (segments, alias, line) in leaves {
                out.push(Named {
                    segments,
                    alias,
                    line,
                    in_use: true,
                    reexport,
                });
            }
            k = i;
            continue;
        }
        let rooted = is(k, "crate") || is(k, "super") || is(k, "self");
        let after_colons = k >= 1 && toks[k - 1].0 == Tok::Colons;
        if rooted && !after_colons && matches!(toks.get(k + 1), Some((Tok::Colons, _))) {
            let line = toks[k].1;
            let mut segments = Vec::new();
            let mut i = k;
            while let Some((Tok::Ident(w), _)) = toks.get(i) {
                segments.push(w.clone());
                if matches!(toks.get(i + 1), Some((Tok::Colons, _))) {
                    i += 2;
                } else {
                    i += 1;
                    break;
                }
            }
            let alias = segments.last().cloned().unwrap_or_default();
            out.push(Named {
                segments,
                alias,
                line,
                in_use: false,
                reexport: false,
            });
            k = i;
            continue;
        }
        k += 1;
    }
    out
}

/// The crate's modules and their re-exports.
struct Crate {
    modules: BTreeSet<ModPath>,
    /// Per module: a re-exported name → the path it stands for (absolute).
    reexports: BTreeMap<ModPath, BTreeMap<String, ModPath>>,
}

impl Crate {
    /// The absolute path of a named path in `module`, or None for paths outside the crate (std, dependencies).
    fn absolute(&self, module: &ModPath, segments: &[String], in_use: bool) -> Option<ModPath> {
        let (mut base, mut rest): (ModPath, &[String]) = match segments.first().map(String::as_str) {
            Some("crate") => (Vec::new(), &segments[1..]),
            Some("self") => (module.clone(), &segments[1..]),
            Some("super") => (module[..module.len().saturating_sub(1)].to_vec(), &segments[1..]),
            // In a use tree, a first segment naming a child module is relative to this module.
            Some(first) if in_use => {
                let mut child = module.clone();
                child.push(first.to_string());
                if self.modules.contains(&child) {
                    (module.clone(), segments)
                } else {
                    return None;
                }
            }
            _ => return None,
        };
        while rest.first().is_some_and(|s| s == "super") {
            base.pop();
            rest = &rest[1..];
        }
        base.extend(rest.iter().cloned());
        Some(base)
    }

    /// The module that defines what `path` names: its longest module prefix, re-exports followed.
    fn defining_module(&self, mut path: ModPath) -> ModPath {
        for _ in 0..16 {
            let k = (0..=path.len())
                .rev()
                .find(|&k| self.modules.contains(&path[..k]))
                .unwrap_or(0);
            let module = path[..k].to_vec();
            let Some(name) = path.get(k) else { return module };
            match self.reexports.get(&module).and_then(|r| r.get(name)) {
                Some(target) if *target != path[..=k] => {
                    let mut next = target.clone();
                    next.extend(path[k + 1..].iter().cloned());
                    path = next;
                }
                _ => return module,
            }
        }
        path
    }
}

fn layer_in(layers: &[&[&str]], name: &str) -> Option<usize> {
    layers.iter().position(|l| l.contains(&name))
}

fn folder_layers(folder: &ModPath) -> Option<&'static [&'static [&'static str]]> {
    let key = folder.join("::");
    if folder.is_empty() {
        return Some(LAYERS);
    }
    FOLDER_LAYERS.iter().find(|(f, _)| *f == key).map(|(_, l)| *l)
}

/// An import edge between two siblings of a folder: (folder, from, to, file, line).
type Edge = (ModPath, String, String, PathBuf, usize);

fn edges(src: &Path) -> (Vec<Edge>, Crate) {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.sort();
    let modules: BTreeSet<ModPath> = files.iter().map(|f| module_of(src, f)).collect();
    let texts: Vec<(PathBuf, ModPath, Vec<Named>)> = files
        .iter()
        .map(|f| {
            (
                f.clone(),
                module_of(src, f),
                named_paths(&std::fs::read_to_string(f).unwrap()),
            )
        })
        .collect();
    let mut krate = Crate {
        modules,
        reexports: BTreeMap::new(),
    };
    for (_, module, named) in &texts {
        for n in named.iter().filter(|n| n.reexport && n.alias != "*") {
            if let Some(abs) = krate.absolute(module, &n.segments, true) {
                krate
                    .reexports
                    .entry(module.clone())
                    .or_default()
                    .insert(n.alias.clone(), abs);
            }
        }
    }
    let mut out = Vec::new();
    for (file, module, named) in &texts {
        for n in named {
            let Some(abs) = krate.absolute(module, &n.segments, n.in_use) else {
                continue;
            };
            let target = krate.defining_module(abs);
            let c = module.iter().zip(&target).take_while(|(a, b)| a == b).count();
            // An ancestor's own items, or a façade's children: not an edge between siblings.
            if c == module.len() || c == target.len() {
                continue;
            }
            out.push((
                module[..c].to_vec(),
                module[c].clone(),
                target[c].clone(),
                file.clone(),
                n.line,
            ));
        }
    }
    (out, krate)
}

#[test]
fn lower_layers_import_nothing_above_them() {
    let src = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/src"));
    let (edges, krate) = edges(&src);
    let mut violations = Vec::new();
    // Every child of every folder (the crate root included) has a layer.
    let mut children: BTreeMap<ModPath, BTreeSet<String>> = BTreeMap::new();
    for m in krate.modules.iter().filter(|m| !m.is_empty()) {
        children
            .entry(m[..m.len() - 1].to_vec())
            .or_default()
            .insert(m[m.len() - 1].clone());
    }
    for (folder, kids) in &children {
        let name = if folder.is_empty() {
            "the crate root".to_string()
        } else {
            folder.join("::")
        };
        match folder_layers(folder) {
            Some(layers) => {
                for k in kids.iter().filter(|k| layer_in(layers, k).is_none()) {
                    violations.push(format!("module `{k}` of {name} is in no layer of this test"));
                }
            }
            None if kids.len() > 1 => violations.push(format!("folder {name} has no layer table in this test")),
            None => {}
        }
    }
    let mut shown = BTreeSet::new();
    for (folder, from, to, file, line) in &edges {
        let Some(layers) = folder_layers(folder) else { continue };
        let (Some(a), Some(b)) = (layer_in(layers, from), layer_in(layers, to)) else {
            continue;
        };
        let place = if folder.is_empty() {
            String::new()
        } else {
            format!(" in {}", folder.join("::"))
        };
        shown.insert(format!(
            "{}{from} -> {to}",
            if folder.is_empty() {
                String::new()
            } else {
                format!("{}: ", folder.join("::"))
            }
        ));
        if b >= a {
            violations.push(format!(
                "{}:{line}: `{from}` (layer {a}{place}) uses `{to}` (layer {b}): a lower layer imports a higher one or a sibling",
                file.display()
            ));
        }
    }
    println!("{} module dependencies:", shown.len());
    for e in &shown {
        println!("  {e}");
    }
    assert!(violations.is_empty(), "{}", violations.join("\n"));
}

#[test]
fn no_source_file_is_over_the_line_limit() {
    let src = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/src"));
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let n = std::fs::read_to_string(f).unwrap().lines().count();
            (n > MAX_LINES).then(|| format!("{}: {n} lines", f.display()))
        })
        .collect();
    assert!(
        long.is_empty(),
        "over {MAX_LINES} lines (split by concept):\n{}",
        long.join("\n")
    );
}

/// The parser sees what the old literal `crate::name` match missed: grouped and renamed imports, nested
/// groups, `super::` and `self::` paths, and paths in code; and it does not see comments or strings.
#[test]
fn the_import_parser_sees_grouped_renamed_and_relative_paths() {
    let text = r##"
        use crate::{plan as _, report::{self, svg::Figure}};
        use super::super::scenario::Drive;
        pub use spec::Spec;
        // use crate::cli;
        /// ```
        /// use crate::analysis;
        /// ```
        fn f() { let s = "crate::cohort"; let r = r#"crate::model"#; let c = '"'; crate::cli::run(); self::x::y(); }
        #[cfg(test)]
        mod tests { use super::*; use crate::inference; }
    "##;
    let found: Vec<(Vec<String>, bool)> = named_paths(text)
        .into_iter()
        .map(|n| (n.segments, n.reexport))
        .collect();
    let path = |s: &str| s.split("::").map(String::from).collect::<Vec<_>>();
    assert_eq!(
        found,
        vec![
            (path("crate::plan"), false),
            (path("crate::report"), false),
            (path("crate::report::svg::Figure"), false),
            (path("super::super::scenario::Drive"), false),
            (path("spec::Spec"), true),
            (path("crate::cli::run"), false),
            (path("self::x::y"), false),
        ]
    );
    // Resolution: `super::super` from plan::spec::parse is plan; a re-export is followed to its source.
    let modules: BTreeSet<ModPath> = [
        vec![],
        path("plan"),
        path("plan::spec"),
        path("plan::spec::parse"),
        path("plan::scenario"),
    ]
    .into_iter()
    .collect();
    let mut reexports = BTreeMap::new();
    reexports.insert(
        path("plan"),
        BTreeMap::from([("Spec".to_string(), path("plan::spec::Spec"))]),
    );
    let krate = Crate { modules, reexports };
    let here = path("plan::spec::parse");
    let abs = krate
        .absolute(&here, &path("super::super::scenario::Drive"), true)
        .unwrap();
    assert_eq!(krate.defining_module(abs), path("plan::scenario"));
    let abs = krate.absolute(&here, &path("crate::plan::Spec"), false).unwrap();
    assert_eq!(krate.defining_module(abs), path("plan::spec"));
}
