//! Figures draw their text with the shipped font, without any system font library.

use eval::plots::{line_chart, Series};

#[test]
fn a_chart_title_is_drawn_in_pixels() {
    let dir = std::env::temp_dir().join(format!("eval-plots-{}", std::process::id()));
    let stem = dir.join("titled");
    let series = [Series { name: "one", points: vec![(0.0, 1.0), (1.0, 2.0)] }];
    line_chart(&stem, "A title in DejaVu Sans", "episode", "score", &series).unwrap();
    let blank = dir.join("blank");
    line_chart(&blank, "", "episode", "score", &series).unwrap();
    let dark = |path: std::path::PathBuf| {
        let img = image::open(path).unwrap().to_rgb8();
        // The caption band at the top of the figure.
        img.enumerate_pixels().filter(|(_, y, p)| *y < 40 && p.0.iter().all(|&c| c < 128)).count()
    };
    let (titled, untitled) = (dark(stem.with_extension("png")), dark(blank.with_extension("png")));
    assert!(titled > 100 + untitled, "title pixels: {titled} with a title, {untitled} without");
    let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    assert!(svg.contains("A title in DejaVu Sans"));
    std::fs::remove_dir_all(dir).ok();
}
