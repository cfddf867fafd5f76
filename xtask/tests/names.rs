//! Every settings enum's flag name is its file name: `strum` (flags,
//! reports) and `serde` (config and checkpoint files) derive both from the
//! variant with one rule, kebab-case; this checks they agree and parse back.

use strum::VariantArray;

fn agree<T>()
where
    T: VariantArray + serde::Serialize + std::str::FromStr + PartialEq + std::fmt::Debug + Copy,
    &'static str: From<T>,
{
    for &v in T::VARIANTS {
        let name: &'static str = v.into();
        assert_eq!(serde_json::to_string(&v).unwrap(), format!("\"{name}\""), "{v:?}");
        assert_eq!(name.parse::<T>().ok(), Some(v), "{name}");
    }
}

#[test]
fn flag_names_are_file_names_and_parse_back() {
    agree::<agents::IntruderRule>();
    agree::<airspace::LosDetection>();
    agree::<learning::Attention>();
    agree::<learning::Framework>();
    agree::<learning::Preset>();
    agree::<learning::Precision>();
    for t in agents::Controller::all() {
        let name = t.to_string();
        assert_eq!(serde_json::to_string(&t).unwrap(), format!("\"{name}\""), "{t:?}");
        assert_eq!(name.parse(), Ok(t), "{name}");
    }
    assert_eq!(learning::Framework::D2mavA.name(), "d2mav-a");
    assert_eq!(airspace::LosDetection::IntrudersAtSteps.name(), "intruders-at-steps");
    assert!("Paper".parse::<agents::IntruderRule>().is_err());
    // The tuned preset's old name still reads, from flags and files.
    assert_eq!(learning::Preset::Tuned.name(), "tuned");
    assert_eq!("ours".parse(), Ok(learning::Preset::Tuned));
    assert_eq!(serde_json::from_str::<learning::Preset>("\"ours\"").unwrap(), learning::Preset::Tuned);
}

#[test]
fn family_names_are_the_command_lines() {
    let names: Vec<&str> = scenarios::generate::Family::VARIANTS.iter().map(|f| f.name()).collect();
    assert_eq!(names, ["shared-fix", "shallow-merge", "parallel", "entry-crossing"]);
}
