//! The documents cite only what the repository has: every path in
//! backticks that names a file or folder of the workspace exists.

use std::path::Path;

const TOP: [&str; 9] =
    ["docs/", "scenarios/", "airspace/", "agents/", "learning/", "eval/", "xtask/", "python/", ".ci/"];

fn documents(root: &Path) -> Vec<std::path::PathBuf> {
    let mut out = vec![root.join("README.md"), root.join("ARCHITECTURE.md")];
    let mut dirs = vec![root.join("docs")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    out
}

#[test]
fn every_cited_path_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut missing = Vec::new();
    for doc in documents(root) {
        // Reports written by a run name its own output folder; they are records, not citations.
        if doc.starts_with(root.join("docs/study/reports")) {
            continue;
        }
        let text = std::fs::read_to_string(&doc).unwrap();
        assert!(
            !text.contains("DESIGN.md"),
            "{} cites DESIGN.md, which the project does not have",
            doc.display()
        );
        for (i, quoted) in text.split('`').enumerate() {
            let path = quoted.trim_end_matches(['.', ',', ':', ')']);
            let placeholder =
                path.contains(['*', '<', '{', ' ', '$']) || path.contains("NAME") || path.contains("..");
            if i % 2 == 1 && !placeholder && TOP.iter().any(|t| path.starts_with(t)) {
                let p = path.split_once("::").map_or(path, |(file, _)| file);
                if !root.join(p).exists() {
                    missing.push(format!("{}: `{path}`", doc.strip_prefix(root).unwrap().display()));
                }
            }
        }
    }
    assert!(missing.is_empty(), "paths cited but not in the repository:\n{}", missing.join("\n"));
}

/// `docs/real-airspace.md` carries every block (table, summary line,
/// heading) `cargo xtask study tables` regenerates from the committed
/// records, each whole, in one piece and between blank lines: a figure
/// there that the records do not give, a row in another table than its
/// own, or a record the document has not caught up with, fails.
#[test]
fn real_airspace_tables_match_their_records() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["study", "tables", "--records"])
        .arg(root.join("docs/study/runs"))
        .output()
        .unwrap();
    assert!(out.status.success(), "study tables failed: {}", String::from_utf8_lossy(&out.stderr));
    let tables = String::from_utf8(out.stdout).unwrap();
    let doc = std::fs::read_to_string(root.join("docs/real-airspace.md")).unwrap();
    let blocks: Vec<&str> =
        tables.split("\n\n").map(|b| b.trim_matches('\n')).filter(|b| !b.is_empty()).collect();
    // Between blank lines: no row of another table's before or after it.
    let padded = format!("\n\n{doc}\n\n");
    let missing: Vec<&str> =
        blocks.iter().copied().filter(|b| !padded.contains(&format!("\n\n{b}\n\n"))).collect();
    assert!(tables.lines().count() > 40, "the tables came out nearly empty:\n{tables}");
    assert!(
        missing.is_empty(),
        "docs/real-airspace.md lacks these blocks of `study tables`, whole and in one piece:\n{}",
        missing.join("\n\n")
    );
    // The other way: a block of the document that opens as a generated one
    // does (a table's header, a summary line's first words) is one of them,
    // so that a table or line the records no longer give is caught too.
    let key = |b: &str| -> String {
        let first = b.lines().next().unwrap_or_default();
        if first.starts_with('|') {
            first.to_owned()
        } else {
            first.split_whitespace().take(4).collect::<Vec<_>>().join(" ")
        }
    };
    let keys: std::collections::BTreeSet<String> = blocks.iter().map(|b| key(b)).collect();
    let stale: Vec<&str> = doc
        .split("\n\n")
        .map(|b| b.trim_matches('\n'))
        .filter(|b| keys.contains(&key(b)) && !blocks.contains(b))
        .collect();
    assert!(
        stale.is_empty(),
        "docs/real-airspace.md has blocks that open as `study tables` output does but are not in it (stale):\n{}",
        stale.join("\n\n")
    );
}

/// Every item the documents name by path (`agents::LOS_REWARD_TUNED`,
/// `learning::Preset::Tuned`) is still in its crate's code: its last
/// segment is a word there, so that a rename leaves no stale name behind.
#[test]
fn every_named_item_is_in_its_crate() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let crates = [
        ("airspace", "airspace"),
        ("scenarios", "scenarios"),
        ("agents", "agents"),
        ("learning", "learning"),
        ("eval", "eval"),
        ("kernels", "learning/kernels"),
        ("xtask", "xtask"),
        ("maasa_env", "python"),
    ];
    let code: Vec<(&str, String)> = crates
        .iter()
        .map(|&(name, dir)| {
            let mut text = String::new();
            let mut dirs = vec![root.join(dir)];
            while let Some(d) = dirs.pop() {
                for e in std::fs::read_dir(&d).unwrap() {
                    let p = e.unwrap().path();
                    if p.is_dir() {
                        dirs.push(p);
                    } else if p.extension().is_some_and(|x| x == "rs" || x == "py") {
                        text.push_str(&std::fs::read_to_string(&p).unwrap());
                        text.push('\n');
                    }
                }
            }
            (name, text)
        })
        .collect();
    let is_word = |text: &str, word: &str| {
        text.match_indices(word).any(|(i, _)| {
            let ident = |c: char| c.is_alphanumeric() || c == '_';
            !text[..i].chars().next_back().is_some_and(ident)
                && !text[i + word.len()..].chars().next().is_some_and(ident)
        })
    };
    let mut stale = Vec::new();
    for doc in documents(root) {
        if doc.starts_with(root.join("docs/study/reports")) {
            continue;
        }
        let text = std::fs::read_to_string(&doc).unwrap();
        for quoted in text.split('`').skip(1).step_by(2) {
            let path = quoted.strip_suffix("()").unwrap_or(quoted);
            let Some((krate, rest)) = path.split_once("::") else { continue };
            let Some((_, code)) = code.iter().find(|(name, _)| *name == krate) else { continue };
            if !rest.chars().all(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let last = rest.rsplit("::").next().unwrap_or(rest);
            if !last.is_empty() && !is_word(code, last) {
                stale.push(format!("{}: `{quoted}`", doc.strip_prefix(root).unwrap().display()));
            }
        }
    }
    assert!(
        stale.is_empty(),
        "items named in the documents but not in their crate's code:\n{}",
        stale.join("\n")
    );
}
