//! The real-airspace suite in `data/real/`: every sector loads, carries its
//! data's license, and is the kind of airspace it is there for.

use scenarios::Scenario;
use std::path::Path;

fn suite() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/real");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files.into_iter().map(|p| (p.display().to_string(), std::fs::read_to_string(&p).unwrap())).collect()
}

#[test]
fn every_suite_sector_loads_and_names_its_source_and_license() {
    let suite = suite();
    assert!(suite.len() >= 12, "{} sectors", suite.len());
    let mut crossings = 0;
    for (path, text) in &suite {
        assert!(text.contains("GNU General Public License") && text.contains("Robin A. Peel"), "{path}");
        assert!(text.contains("import-airways awy.dat --box"), "{path}");
        let s = Scenario::from_toml(text, path).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.sector.routes().len() >= 6, "{path}");
        crossings += s.sector.intersections().len();
    }
    assert!(crossings >= 12 * 6);
}

#[test]
fn the_named_suite_is_every_file_of_the_folder() {
    let mut files: Vec<String> = suite()
        .iter()
        .map(|(path, _)| Path::new(path).file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let built_in: Vec<&str> = Scenario::suite_names().collect();
    assert_eq!(built_in, files);
    for name in built_in {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("data/real/{name}.toml"));
        let from_file = Scenario::from_path(&file).unwrap();
        let s = Scenario::suite(name).unwrap();
        let (mut a, mut b) = (s.summary(), from_file.summary());
        assert_eq!(a.source, format!("suite:{name}"));
        (a.source, b.source) = (String::new(), String::new());
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{name}");
        assert_eq!(s.name, from_file.name);
    }
}

/// The sector files are GPL data (`data/real/README.md`): read at run time,
/// never compiled into a program of this repository.
#[test]
fn no_program_embeds_the_suite() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut dirs = vec![root.to_path_buf()];
    let mut embedding = Vec::new();
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_dir() && !name.starts_with('.') && name != "target" {
                dirs.push(p);
            } else if name.ends_with(".rs") {
                let text = std::fs::read_to_string(&p).unwrap();
                let embeds = text
                    .split("include_str!(")
                    .skip(1)
                    .any(|rest| rest.split(')').next().is_some_and(|arg| arg.contains("data/real")));
                if embeds {
                    embedding.push(p.display().to_string());
                }
            }
        }
    }
    assert!(embedding.is_empty(), "these embed the GPL sector files: {embedding:?}");
}
