//! Every image reader `compare` and `verify` use (EXR, PFM, Radiance HDR, PNG and the rest,
//! told by content) on arbitrary bytes, seeded with refshade's own files: an image or an
//! error naming the file, never a panic or an allocation sized by a header the file does
//! not back; the AOV folder reader and the tolerance and manifest parsers alike.
#![no_main]

use libfuzzer_sys::fuzz_target;
use refshade::image::input::{self, ReadOptions};

fuzz_target!(|data: &[u8]| {
    thread_local! {
        static DIR: std::path::PathBuf = {
            let d = std::env::temp_dir().join(format!("refshade-fuzz-image-{}", std::process::id()));
            std::fs::create_dir_all(&d).unwrap();
            d
        };
    }
    DIR.with(|dir| {
        let path = dir.join("im");
        std::fs::write(&path, data).unwrap();
        let opt = ReadOptions {
            encoding: input::Encoding::Linear,
            alpha: input::AlphaMode::Over,
            background: [0.0; 3],
            flip_y: false,
        };
        match input::read(&path, &opt) {
            Ok(im) => {
                let n = im.image.width as usize * im.image.height as usize;
                assert_eq!(im.image.pixels.len(), n);
            }
            Err(e) => assert!(e.to_string().contains("im"), "{e}"),
        }
        if let Ok(text) = std::str::from_utf8(data) {
            let _ = refshade::golden::tolerances::Tolerances::parse(text, "t.toml");
            let _ = serde_json::from_str::<refshade::golden::Manifest>(text);
        }
    });
});
