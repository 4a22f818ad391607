//! The library's layers (README, "Layers"): no module imports one of a higher layer. The
//! order is read from the README, so the list there and the code cannot drift apart.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The README's numbered list under `### Layers`: each item's backquoted names, lowest first.
fn readme_layers() -> Vec<Vec<String>> {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let section = readme.split("### Layers").nth(1).expect("README has a `### Layers` section");
    let mut layers = Vec::new();
    for line in section.lines().skip(1) {
        let line = line.trim_start();
        if line.starts_with('#') {
            break;
        }
        let Some(dot) = line.find(". ") else { continue };
        if dot == 0 || !line[..dot].chars().all(|c| c.is_ascii_digit()) {
            continue;
        }
        // the names before the first dash: "`error`, `io` — …"
        let head = line[dot + 2..].split(" — ").next().unwrap();
        let names: Vec<String> = head.split('`').skip(1).step_by(2).map(str::to_string).collect();
        assert!(!names.is_empty(), "README layer item without a module name: {line}");
        layers.push(names);
    }
    layers
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level modules a source text names through `crate::` (comments left out).
fn imports(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap();
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            if let Some(group) = rest.strip_prefix('{') {
                // `use crate::{a::b, c}`: the first name of each item (one line)
                let end = group.find('}').unwrap_or(group.len());
                for item in group[..end].split(',') {
                    let name: String = item.trim().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                    found.push(name);
                }
            } else {
                found.push(rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect());
            }
        }
    }
    found.retain(|n| !n.is_empty() && n.chars().next().unwrap().is_lowercase());
    found
}

#[test]
fn no_module_imports_a_higher_layer() {
    let layers = readme_layers();
    let rank: BTreeMap<String, usize> =
        layers.iter().enumerate().flat_map(|(i, names)| names.iter().map(move |n| (n.clone(), i))).collect();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut tops = std::collections::BTreeSet::new();
    let mut wrong = Vec::new();
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let top = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
        if top == "lib" {
            continue;
        }
        tops.insert(top.clone());
        let own = *rank.get(&top).unwrap_or_else(|| panic!("src/{top} is in no layer of the README"));
        for name in imports(&std::fs::read_to_string(file).unwrap()) {
            // re-exports at the crate root (`crate::Camera`) are items, not modules
            let Some(&theirs) = rank.get(&name) else { continue };
            if theirs > own {
                wrong.push(format!("{} imports `{name}` (layer {}) from layer {}", rel.display(), theirs + 1, own + 1));
            }
        }
    }
    for name in rank.keys() {
        assert!(tops.contains(name), "the README's layer list names `{name}`, which is no module of src/");
    }
    println!("{} layers, {} modules, {} files checked", layers.len(), rank.len(), files.len());
    assert!(wrong.is_empty(), "imports against the layer order:\n{}", wrong.join("\n"));
}

#[test]
fn the_import_scan_sees_paths_and_groups() {
    let text = "use crate::camera::Camera;\nuse crate::{rig::Side, io};\n// crate::gpu in a comment\nlet x = crate::stereo::luma(&i);";
    assert_eq!(imports(text), ["camera", "rig", "io", "stereo"]);
}
