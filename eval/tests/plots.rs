//! Figures draw their text with the shipped font, without any system font library.

use eval::plots::{line_chart, Series};

#[test]
fn a_chart_title_is_drawn_in_pixels() {
    let series = [Series { name: "one", points: vec![(0.0, 1.0), (1.0, 2.0)] }];
    let titled = line_chart("A title in DejaVu Sans", "episode", "score", &series).unwrap();
    let blank = line_chart("", "episode", "score", &series).unwrap();
    let dark = |png: &[u8]| {
        let img = image::load_from_memory_with_format(png, image::ImageFormat::Png).unwrap().to_rgb8();
        // The caption band at the top of the figure.
        img.enumerate_pixels().filter(|(_, y, p)| *y < 40 && p.0.iter().all(|&c| c < 128)).count()
    };
    let (dark_titled, dark_blank) = (dark(&titled.png), dark(&blank.png));
    assert!(dark_titled > 100 + dark_blank, "title pixels: {dark_titled} with a title, {dark_blank} without");
    assert!(titled.svg.contains("A title in DejaVu Sans"));
}
