//! Image files: loading, typed errors naming the file, the seeded split, and `write_png`.

use std::fs;
use std::path::{Path, PathBuf};

use aec_render::{DeadLeavesParams, ImageFileError, ImageLoader, SplitSizes, write_png};

/// A fresh scratch folder under the system temp dir (removed at the end of each test).
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("aec-render-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&p);
        fs::create_dir_all(&p).unwrap();
        Self(p)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn gradient(w: usize, h: usize) -> Vec<f32> {
    (0..w * h)
        .map(|i| (i % w) as f32 / (w - 1) as f32)
        .collect()
}

fn write_jpeg(path: &Path, w: u32, h: u32) {
    let img = image::GrayImage::from_fn(w, h, |x, y| image::Luma([((x + y) % 256) as u8]));
    img.save_with_format(path, image::ImageFormat::Jpeg)
        .unwrap();
}

#[test]
fn png_and_jpeg_load_as_cropped_rescaled_gray_textures() {
    let dir = Scratch::new("load");
    let png = dir.0.join("wide.png");
    // 120 x 80 horizontal ramp: the centre crop is columns 20..100.
    write_png(&png, 120, 80, &gradient(120, 80), Some((0.0, 1.0))).unwrap();
    let t = ImageLoader::new(80).unwrap().load(&png).unwrap();
    assert_eq!((t.width(), t.height()), (80, 80));
    let first = t.pixels()[0];
    let last = t.pixels()[79];
    assert!((first - 20.0 / 119.0).abs() < 0.01, "{first}");
    assert!((last - 99.0 / 119.0).abs() < 0.01, "{last}");
    // Rescaled (down and up) with values kept in [0, 1].
    let t = ImageLoader::new(50).unwrap().load(&png).unwrap();
    assert_eq!(t.width(), 50);
    let jpg = dir.0.join("b.JPG");
    write_jpeg(&jpg, 64, 96);
    let t = ImageLoader::new(64).unwrap().load(&jpg).unwrap();
    assert_eq!((t.width(), t.height()), (64, 64));
}

#[test]
fn file_errors_are_typed_and_name_the_file() {
    let dir = Scratch::new("errors");
    let loader = ImageLoader::new(64).unwrap();
    let missing = dir.0.join("missing.png");
    let e = loader.load(&missing).unwrap_err();
    assert!(matches!(e, ImageFileError::Unreadable { .. }));
    assert!(e.to_string().contains("missing.png"));

    let bmp = dir.0.join("fake.png");
    fs::write(&bmp, b"BM\x36\x00\x00\x00\x00\x00\x00\x00\x36\x00\x00\x00").unwrap();
    let e = loader.load(&bmp).unwrap_err();
    assert!(matches!(e, ImageFileError::UnsupportedFormat { .. }), "{e}");
    assert!(e.to_string().contains("fake.png"));

    let text = dir.0.join("notes.png");
    fs::write(&text, b"not an image at all").unwrap();
    assert!(matches!(
        loader.load(&text).unwrap_err(),
        ImageFileError::UnsupportedFormat { .. }
    ));

    let broken = dir.0.join("broken.png");
    let mut bytes = b"\x89PNG\r\n\x1a\n".to_vec();
    bytes.extend_from_slice(&[0u8; 20]);
    fs::write(&broken, bytes).unwrap();
    let e = loader.load(&broken).unwrap_err();
    assert!(matches!(e, ImageFileError::Decode { .. }), "{e}");
    assert!(e.to_string().contains("broken.png"));

    let small = dir.0.join("small.png");
    write_png(&small, 40, 20, &gradient(40, 20), None).unwrap();
    let e = loader.load(&small).unwrap_err();
    assert!(
        matches!(
            e,
            ImageFileError::TooSmall {
                width: 40,
                height: 20,
                min_side: 32,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("small.png"));

    let empty = Scratch::new("empty");
    fs::write(empty.0.join("README.md"), "no images").unwrap();
    assert!(matches!(
        loader.list_folder(&empty.0).unwrap_err(),
        ImageFileError::EmptyFolder { .. }
    ));
    assert!(matches!(
        loader.list_folder(&small).unwrap_err(),
        ImageFileError::NotAFolder { .. }
    ));
    assert!(matches!(
        ImageLoader::new(0),
        Err(ImageFileError::Params { .. })
    ));
}

#[test]
fn folder_split_is_sorted_seeded_and_disjoint() {
    let dir = Scratch::new("split");
    for i in 0..10 {
        let px: Vec<f32> = vec![i as f32 / 10.0; 32 * 32];
        write_png(
            &dir.0.join(format!("img{i:02}.png")),
            32,
            32,
            &px,
            Some((0.0, 1.0)),
        )
        .unwrap();
    }
    fs::write(dir.0.join("ignored.txt"), "x").unwrap();
    let loader = ImageLoader::new(32).unwrap();
    let names = |s: &aec_render::TextureSplit| {
        (
            s.train.iter().map(|t| t.name.clone()).collect::<Vec<_>>(),
            s.test.iter().map(|t| t.name.clone()).collect::<Vec<_>>(),
        )
    };
    let a = loader
        .load_split(&dir.0, SplitSizes::Counts { train: 6, test: 3 }, 1)
        .unwrap();
    let b = loader
        .load_split(&dir.0, SplitSizes::Counts { train: 6, test: 3 }, 1)
        .unwrap();
    let c = loader
        .load_split(&dir.0, SplitSizes::Counts { train: 6, test: 3 }, 2)
        .unwrap();
    let (train, test) = names(&a);
    assert_eq!(names(&a), names(&b), "same seed, same split");
    assert_ne!(names(&a), names(&c), "other seed, other split");
    assert_eq!((train.len(), test.len()), (6, 3));
    assert!(train.windows(2).all(|w| w[0] < w[1]) && test.windows(2).all(|w| w[0] < w[1]));
    assert!(train.iter().all(|n| !test.contains(n)));
    // The texture is the file's content.
    let t = &a.train[0];
    let i: usize = t.name[3..5].parse().unwrap();
    assert!((t.texture.pixels()[0] - i as f32 / 10.0).abs() < 0.003);
    let f = loader
        .load_split(
            &dir.0,
            SplitSizes::Fraction {
                train_fraction: 0.7,
            },
            3,
        )
        .unwrap();
    assert_eq!((f.train.len(), f.test.len()), (7, 3));
    assert!(matches!(
        loader.load_split(&dir.0, SplitSizes::Counts { train: 8, test: 3 }, 1),
        Err(ImageFileError::NotEnoughImages {
            available: 10,
            requested: 11,
            ..
        })
    ));
    assert!(matches!(
        loader.load_split(
            &dir.0,
            SplitSizes::Fraction {
                train_fraction: 1.5
            },
            1
        ),
        Err(ImageFileError::Params { .. })
    ));
}

#[test]
fn procedural_split_is_disjoint_and_deterministic() {
    let g = DeadLeavesParams::man_made()
        .size(32)
        .seed(100)
        .check()
        .unwrap();
    let s = g.split(3, 2);
    assert_eq!(s.train.len(), 3);
    assert_eq!(s.test[0].name, "dead-leaves-103");
    assert_eq!(s.test[0].texture.pixels(), g.generate_seeded(103).pixels());
}

#[test]
fn write_png_maps_the_range_to_8_bits() {
    let dir = Scratch::new("write");
    let p = dir.0.join("out.png");
    write_png(&p, 3, 1, &[-1.0, 0.0, 1.0], None).unwrap();
    let img = image::open(&p).unwrap().to_luma8();
    assert_eq!(img.into_raw(), vec![0, 128, 255]);
    write_png(&p, 2, 1, &[0.25, 2.0], Some((0.0, 0.5))).unwrap();
    assert_eq!(
        image::open(&p).unwrap().to_luma8().into_raw(),
        vec![128, 255]
    );
    assert!(matches!(
        write_png(&p, 2, 2, &[0.0; 3], None),
        Err(ImageFileError::BadPixels { .. })
    ));
    assert!(matches!(
        write_png(&p, 1, 1, &[0.0], Some((1.0, 1.0))),
        Err(ImageFileError::BadPixels { .. })
    ));
}

#[test]
fn kodak_folder_loads_and_splits() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/kodak-gray");
    if !dir.is_dir() {
        eprintln!("skipping: {} not found", dir.display());
        return;
    }
    let loader = ImageLoader::new(600).unwrap();
    assert_eq!(loader.list_folder(&dir).unwrap().len(), 24);
    let s = loader
        .load_split(&dir, SplitSizes::Counts { train: 3, test: 2 }, 7)
        .unwrap();
    assert_eq!((s.train.len(), s.test.len()), (3, 2));
    assert_eq!(s.train[0].texture.width(), 600);
}
